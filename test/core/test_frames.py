"""The attitude convention (quad_gpebo_control.frames): analytic checks, and the compiled loop's copy bit for bit."""

from __future__ import annotations

import math
import random

import numpy as np
import pytest

from quad_gpebo_control import frames
from quad_gpebo_control.kernels import core

RNG = random.Random(20261215)


def _angles(n=100, max_pitch=math.radians(80.0)):
    return [(RNG.uniform(-math.pi, math.pi), RNG.uniform(-max_pitch, max_pitch), RNG.uniform(-math.pi, math.pi))
            for _ in range(n)]


def _elementary(phi, theta, psi):
    c, s = math.cos, math.sin
    rx = np.array([[1, 0, 0], [0, c(phi), -s(phi)], [0, s(phi), c(phi)]])
    ry = np.array([[c(theta), 0, s(theta)], [0, 1, 0], [-s(theta), 0, c(theta)]])
    rz = np.array([[c(psi), -s(psi), 0], [s(psi), c(psi), 0], [0, 0, 1]])
    return rz @ ry @ rx


def _quaternion_matrix(x, y, z, w):
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


@pytest.mark.parametrize("angles", _angles(20))
def test_rotation_is_rz_ry_rx_and_the_quaternion_and_thrust_direction_agree(angles):
    r = _elementary(*angles)
    np.testing.assert_allclose(np.array(frames.rotation_matrix(*angles)), r, atol=1e-14)
    q = frames.euler_to_quaternion(*angles)
    assert math.fsum(v * v for v in q) == pytest.approx(1.0, abs=1e-15)
    np.testing.assert_allclose(_quaternion_matrix(*q), r, atol=1e-14)
    np.testing.assert_allclose(frames.thrust_direction(angles), r[:, 2], atol=1e-14)
    np.testing.assert_allclose(frames.quaternion_to_euler(*q), angles, atol=1e-12)


def test_thrust_direction_of_a_batch_is_each_run_bit_for_bit():
    angles = np.array(_angles(7)).T
    batch = frames.thrust_direction(tuple(angles))
    for i in range(angles.shape[1]):
        assert tuple(float(b[i]) for b in batch) == frames.thrust_direction(tuple(float(a) for a in angles[:, i]))


@pytest.mark.parametrize("angles", _angles(10))
def test_twist_transforms_are_r_transpose_and_body_rates_and_invert_each_other(angles):
    velocity = [RNG.uniform(-3, 3) for _ in range(6)]
    r = np.array(frames.rotation_matrix(*angles))
    twist = frames.body_twist(angles, velocity)
    np.testing.assert_allclose(twist[:3], r.T @ velocity[:3], atol=1e-13)
    assert twist[3:] == frames.euler_rates_to_body(angles, velocity[3:])
    # the body rates are the angular velocity of R: R^T R' by central differences
    h = 1e-6
    rates = np.array(velocity[3:])
    r0 = np.array(frames.rotation_matrix(*(np.array(angles) - h * rates)))
    r1 = np.array(frames.rotation_matrix(*(np.array(angles) + h * rates)))
    omega = r.T @ (r1 - r0) / (2 * h)
    assert twist[3:] == pytest.approx((omega[2, 1], omega[0, 2], omega[1, 0]), abs=1e-7)
    back = frames.world_velocity(angles, twist)
    assert back == pytest.approx(velocity, abs=1e-12)
    assert back[3:] == frames.body_rates_to_euler(angles, twist[3:])
    assert frames.body_to_world(frames.attitude_trig(*angles), twist[:3]) == back[:3]


def test_unwrap_picks_the_nearest_turn():
    assert frames.unwrap(0.1, None) == 0.1
    assert frames.unwrap(-math.pi + 0.1, math.pi - 0.05) == pytest.approx(math.pi + 0.1)
    assert frames.unwrap(math.pi - 0.1, -math.pi + 0.05 - 4 * math.pi) == pytest.approx(-math.pi - 0.1 - 4 * math.pi)
    assert frames.unwrap(0.3, 0.2) == 0.3


def test_the_compiled_loop_repeats_the_convention_bit_for_bit():
    """kernels.core writes these formulas again (numba): same evaluation order, same bits."""
    rt, tr, out = np.zeros(3), np.zeros(6), np.zeros(6)
    for angles in _angles(200, max_pitch=math.radians(89.0)):
        core.quaternion_round_trip(*angles, rt)
        assert tuple(rt) == frames.quaternion_to_euler(*frames.euler_to_quaternion(*angles))
        velocity = np.array([RNG.uniform(-5, 5) for _ in range(6)])
        core.attitude_trig(*angles, tr, 0)
        assert tuple(tr) == frames.attitude_trig(*angles)
        core.body_twist(tr, 0, velocity, out)
        assert tuple(out) == frames.body_twist(angles, velocity.tolist())
        core.core_velocity(np.array([0.0, 0.0, 0.0, *angles]), velocity, out)
        assert tuple(out) == frames.world_velocity(angles, velocity.tolist())
        previous = RNG.uniform(-20.0, 20.0)
        assert core.unwrap(angles[2], previous) == frames.unwrap(angles[2], previous)


@pytest.mark.parametrize("angles", _angles(10, max_pitch=math.radians(60.0)))
def test_euler_accelerations_are_the_derivative_of_the_euler_rates(angles):
    """Along the attitude moving at its own Euler rates, with body rates pqr0 + pqr_dot t: central differences."""
    pqr0, pqr_dot, h = (0.4, -0.7, 0.9), (1.5, -2.0, 0.7), 1e-6
    rates = frames.body_rates_to_euler(angles, pqr0)

    def euler_rates(t):
        return np.array(frames.body_rates_to_euler([a + r * t for a, r in zip(angles, rates)],
                                                   [w + wd * t for w, wd in zip(pqr0, pqr_dot)]))

    numeric = (euler_rates(h) - euler_rates(-h)) / (2 * h)
    np.testing.assert_allclose(frames.euler_accelerations(angles, pqr0, pqr_dot), numeric, rtol=1e-6, atol=1e-6)
