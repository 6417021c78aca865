"""The saturation-aware allocation (control/allocation.py), against analytic cases.

A demand inside the rotor box is allocated exactly (the inverse mixer's bits); one outside keeps the
collective thrust and the roll/pitch torques and gives up yaw first; roll/pitch beyond the box keep their
ratio; every speed lies in ``[w_min, w_max]``; ``signed`` is the paper's signed square root; the compiled
function (the kernels' and the continuous loop's) equals the readable one bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numba import njit

from quad_gpebo_control.control.allocation import (allocate, desaturated_squares, rotor_speeds,
                                                   squared_speed_demands)
from quad_gpebo_control.kernels import equations  # noqa: F401  (registers the shared equations with numba)
from quad_gpebo_control.model import RigidBody, mixer
from quad_gpebo_control.numerics import signed_sqrt
from quad_gpebo_control.params import ModelParams

BODY = RigidBody.from_params(ModelParams())  # the paper's model: hover 666 rad/s
W_MIN, W_MAX = 200.0, 1000.0
LOW2, HIGH2 = W_MIN ** 2, W_MAX ** 2
HOVER = BODY.mass * BODY.gravity


def squares(u):
    return desaturated_squares(*u, BODY.arm_length, BODY.c_t, BODY.c_m, LOW2, HIGH2)


def achieved(u):
    return mixer(allocate(u, BODY, "limited", W_MAX, W_MIN), BODY)


def in_box(w2) -> bool:
    return all(LOW2 <= v <= HIGH2 for v in w2)


def demands(u):
    return squared_speed_demands(*u, BODY.arm_length, BODY.c_t, BODY.c_m)


def random_demands(n: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    return [[rng.uniform(-5.0, 60.0), rng.uniform(-4.0, 4.0), rng.uniform(-4.0, 4.0), rng.uniform(-0.6, 0.6)]
            for _ in range(n)]


def test_a_demand_inside_the_box_is_allocated_exactly():
    inside = [u for u in random_demands(4000) if in_box(demands(u))]
    assert len(inside) > 100
    for u in inside:
        assert squares(u) == demands(u)  # the same bits as the inverse mixer


def test_a_feasible_demand_whose_thrust_and_roll_pitch_alone_are_not_is_still_exact():
    """Normalised squares (units of (rad/s)^2): T = 8e5, roll/pitch part (0, 0, 4e5, -4e5), yaw 2e5 on rotors
    3, 4 (-): c = T + a = (8, 8, 12, 4) e5 has rotor 3 beyond 1e6 without yaw, (10, 10, 10, 2) e5 with it."""
    t, a3, y = 8e5, 4e5, 2e5
    lct = BODY.arm_length * BODY.c_t
    s = math.sqrt(2.0) / 4.0
    # a3 = s (v1 + v2), a1 = s (v2 - v1) = 0: v1 = v2 = a3 / (2 s)
    u = [4.0 * t * BODY.c_t, a3 / (2 * s) * lct, a3 / (2 * s) * lct, 4.0 * y * BODY.c_m]
    assert demands(u) == pytest.approx([1e6, 1e6, 1e6, 2e5], rel=1e-12)
    assert in_box([v * (1 - 1e-12) for v in demands(u)])
    np.testing.assert_allclose(squares(u), demands(u), rtol=1e-12)
    assert achieved(u) == pytest.approx(u, rel=1e-9)


@pytest.mark.parametrize("yaw", [0.35, -0.35, 1.0, -1.0, 10.0])
def test_a_yaw_only_excess_gives_up_yaw_only(yaw):
    u = [HOVER, 0.3, -0.2, yaw]
    assert not in_box(demands(u)) and in_box(demands([HOVER, 0.3, -0.2, 0.0]))
    got = achieved(u)
    assert got[:3] == pytest.approx(u[:3], rel=1e-9, abs=1e-12)  # thrust and roll/pitch kept
    assert 0.0 < got[3] / yaw < 1.0  # yaw reduced, same sign
    w = allocate(u, BODY, "limited", W_MAX, W_MIN)
    # as much yaw as fits: a rotor that yaw pushes is at its limit
    assert any(math.isclose(v, lim, rel_tol=1e-9) for v in w for lim in (W_MIN, W_MAX))


def test_thrust_beyond_the_box_keeps_roll_and_pitch():
    u = [60.0, 0.4, -0.3, 0.0]  # 4 C_T w_max^2 = 44.2 N at most
    got = achieved(u)
    # the most loaded rotor at w_max: a_max = sqrt2/4 (|U2| + |U3|) / (l C_T) (all four sign pairs are rows)
    a_max = math.sqrt(2.0) / 4.0 * (abs(u[1]) + abs(u[2])) / (BODY.arm_length * BODY.c_t)
    assert got[0] == pytest.approx(4.0 * BODY.c_t * (W_MAX ** 2 - a_max), rel=1e-12)
    assert got[1:3] == pytest.approx(u[1:3], rel=1e-9)  # roll/pitch (and their ratio) kept
    assert got[3] == pytest.approx(0.0, abs=1e-12)
    w = allocate(u, BODY, "limited", W_MAX, W_MIN)
    assert max(w) == pytest.approx(W_MAX, rel=1e-12)  # the collective as high as roll/pitch allow


def test_thrust_below_the_box_keeps_roll_and_pitch():
    u = [1.0, 0.1, 0.05, 0.0]  # 4 C_T w_min^2 = 1.77 N at least
    got = achieved(u)
    assert got[0] > u[0] and got[1:3] == pytest.approx(u[1:3], rel=1e-9)
    assert min(allocate(u, BODY, "limited", W_MAX, W_MIN)) == pytest.approx(W_MIN, rel=1e-12)


@pytest.mark.parametrize("roll, pitch", [(20.0, 5.0), (-8.0, 30.0), (50.0, -50.0), (0.0, -40.0)])
def test_roll_pitch_beyond_the_box_keep_their_ratio_and_give_up_yaw(roll, pitch):
    u = [HOVER, roll, pitch, 0.2]
    got = achieved(u)
    assert abs(got[1]) < abs(roll) or abs(got[2]) < abs(pitch)
    scale = [g / d for g, d in zip(got[1:3], (roll, pitch)) if d != 0.0]
    assert 0.0 < scale[0] < 1.0 and scale == pytest.approx([scale[0]] * len(scale), rel=1e-9)
    assert got[3] == pytest.approx(0.0, abs=1e-9)  # no room left for yaw: two rotors at each limit
    w = sorted(allocate(u, BODY, "limited", W_MAX, W_MIN))
    assert w[0] == pytest.approx(W_MIN, rel=1e-9) and w[-1] == pytest.approx(W_MAX, rel=1e-9)


def test_every_speed_is_in_the_box_and_a_batch_gives_the_same_bits():
    us = random_demands(2000, seed=1) + [[1e9, -1e9, 1e9, -1e9], [0.0, 0.0, 0.0, 0.0], [-1e3, 0.0, 0.0, 5.0]]
    batch = rotor_speeds(*[np.array(c) for c in zip(*us)], BODY.arm_length, BODY.c_t, BODY.c_m, True, LOW2, HIGH2)
    for j, u in enumerate(us):
        w = rotor_speeds(*u, BODY.arm_length, BODY.c_t, BODY.c_m, True, LOW2, HIGH2)
        assert all(W_MIN <= v <= W_MAX for v in w), u
        assert tuple(float(b[j]) for b in batch) == w


def test_the_allocation_never_loses_what_fits():
    """Against brute force over the yaw kept: where thrust and roll/pitch fit, the yaw is the largest fraction
    of the demand that fits (a grid of 2001 fractions never beats it)."""
    fractions = np.linspace(0.0, 1.0, 2001)
    checked = 0
    for u in random_demands(600, seed=2):
        if not in_box(demands([u[0], u[1], u[2], 0.0])):
            continue
        fits = [f for f in fractions if in_box(demands([u[0], u[1], u[2], f * u[3]]))]
        got = achieved(u)
        assert got[:3] == pytest.approx(u[:3], rel=1e-9, abs=1e-12)
        assert abs(got[3]) >= fits[-1] * abs(u[3]) * (1 - 1e-9) - 1e-12
        checked += 1
    assert checked > 50


def test_signed_mode_is_the_signed_square_root_of_the_inverse_mixer():
    for u in random_demands(200, seed=3):
        assert allocate(u, BODY, "signed") == [signed_sqrt(v) for v in demands(u)]


def test_bad_limits_are_refused_naming_them():
    with pytest.raises(ValueError, match="rotor_speed_min"):
        allocate([HOVER, 0.0, 0.0, 0.0], BODY, "limited", 100.0, 100.0)
    with pytest.raises(ValueError, match="rotor_speed_max"):
        allocate([HOVER, 0.0, 0.0, 0.0], BODY, "limited")  # no finite maximum


@njit(cache=False, error_model="numpy")
def _compiled(u1, u2, u3, u4, arm_length, c_t, c_m, limited, low2, high2):
    return rotor_speeds(u1, u2, u3, u4, arm_length, c_t, c_m, limited, low2, high2)


@pytest.mark.parametrize("limited", [True, False])
def test_the_compiled_allocation_equals_the_readable_one_bit_for_bit(limited):
    """The kernels and the continuous loop compile :func:`rotor_speeds` (kernels/equations.py); this is it."""
    for u in random_demands(3000, seed=4) + [[44.2, 0.0, 0.0, 0.0], [0.0, 0.0, 0.0, 0.0]]:
        args = (*u, BODY.arm_length, BODY.c_t, BODY.c_m, limited, LOW2, HIGH2)
        assert _compiled(*args) == rotor_speeds(*args)
