"""The numerical guards, each against the case it guards (see the docstrings of the modules).

* controller: ``u_z + g <= 0`` (thrust floor), the ``arcsin`` argument of
  ``phi_d``, finite rotor speeds for any finite input, refusal of non-finite
  estimates (NFTSM fallback);
* allocation: ``w^2 < 0`` never reaches ``sqrt`` in 'limited' mode, ``sign(v) sqrt|v|`` in 'signed' mode;
* GPEBO: ``Delta -> 0`` and overflow in the update law, overflow in the
  regressor (``A > 0``) and in one run of a batch.
"""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest
from hypothesis import example, given, settings
from hypothesis import strategies as st

from quad_gpebo_control.control.allocation import allocate, signed_sqrt
from quad_gpebo_control.control.cnftsm import Cnftsm, desired_attitude
from quad_gpebo_control.observers import Estimate, Gpebo, RestartingGpebo
from quad_gpebo_control.observers.gpebo import adaptation_step
from quad_gpebo_control.params import GpeboParams, default_config_path, load_scenario
from quad_gpebo_control.model import RigidBody, mixer

SCENARIO = load_scenario(default_config_path())
BODY = RigidBody.from_params(SCENARIO.controller.model)
G = BODY.gravity
FLOOR = SCENARIO.controller.thrust_floor
ZERO = Estimate(velocity=[0.0] * 6, disturbance=[0.0] * 6)


def controller(mode: str = "signed", trajectory: str = "helix") -> Cnftsm:
    params = dataclasses.replace(SCENARIO.controller,
                                 actuator=dataclasses.replace(SCENARIO.controller.actuator, mode=mode),
                                 trajectory=dataclasses.replace(SCENARIO.controller.trajectory, kind=trajectory))
    return Cnftsm(params, BODY)


# ---------------------------------------------------------------- desired attitude

@pytest.mark.parametrize("uz", [-G, -G - 1e-12, -2 * G, -1e6, -1e300])
def test_downward_thrust_demands_are_floored(uz):
    """u_z + g <= 0: theta_d, phi_d stay finite and inside (-pi/2, pi/2), U1 >= m * thrust_floor."""
    for ux, uy, psi in [(0.0, 0.0, 0.0), (3.0, -2.0, 0.7), (-1e3, 1e3, -2.0)]:
        norm, phi, theta = desired_attitude(ux, uy, uz, psi, G, FLOOR)
        assert norm >= FLOOR and math.isfinite(norm)
        assert abs(theta) < math.pi / 2 and abs(phi) <= math.pi / 2
        # what the floor means physically: the commanded thrust, norm * R(phi, theta, psi) e3 (Z-Y-X),
        # is the demand with its vertical part raised to the floor, (u_x, u_y, thrust_floor)
        body_z = (math.cos(phi) * math.sin(theta) * math.cos(psi) + math.sin(phi) * math.sin(psi),
                  math.cos(phi) * math.sin(theta) * math.sin(psi) - math.sin(phi) * math.cos(psi),
                  math.cos(phi) * math.cos(theta))
        scale = max(abs(ux), abs(uy), FLOOR)
        assert [norm * c for c in body_z] == pytest.approx([ux, uy, FLOOR], rel=1e-12, abs=1e-12 * scale)


def test_the_controller_never_commands_downward_thrust():
    """The vehicle 50 m above its hover point: the position loop asks for u_z << -g."""
    out = controller(trajectory="hover").update(0.0, [0.0, 0.0, 52.0, 0.0, 0.0, 0.0], ZERO)
    assert out.u[0] == pytest.approx(BODY.mass * FLOOR)  # u_x = u_y = 0 here: U1 = m * floor
    assert out.reference[3:5] == [0.0, 0.0]  # level: no tilt from the floored thrust
    assert all(math.isfinite(v) for v in out.omega + out.reference)


def test_the_arcsin_argument_is_clipped():
    """A case where rounding puts (u_x s_psi - u_y c_psi) / |u| just above 1."""
    ux, uy, psi = 796962741.1628925, -695768116.9819827, 0.8530862061374389
    raw = (ux * math.sin(psi) - uy * math.cos(psi)) / math.sqrt(ux * ux + uy * uy + FLOOR * FLOOR)
    assert raw > 1.0  # math.asin(raw) would raise ValueError
    _, phi, theta = desired_attitude(ux, uy, -G, psi, G, FLOOR)
    assert phi == math.pi / 2 and math.isfinite(theta)
    _, phi_b, _ = desired_attitude(np.array([ux, -ux]), np.array([uy, -uy]), np.array([-G, -G]), psi, G, FLOOR)
    assert np.array_equal(phi_b, [math.pi / 2, -math.pi / 2])  # arrays: no NaN


# ---------------------------------------------------------------- finite in, finite out

finite = st.floats(-1e300, 1e300, allow_nan=False) | st.floats(-10.0, 10.0)


@settings(max_examples=150, deadline=None)
@given(y=st.lists(finite, min_size=6, max_size=6), velocity=st.lists(finite, min_size=6, max_size=6),
       disturbance=st.lists(finite, min_size=6, max_size=6), t=st.floats(0.0, 1e6),
       mode=st.sampled_from(["signed", "limited"]))
# found by hypothesis: a filter started at a huge measured attitude feeds w_n^2 (c - v) ~ 5e302 forward
@example(y=[0.0, 0.0, 0.0, 0.0, 5.562062559264004e298, 0.0], velocity=[0.0] * 6, disturbance=[0.0] * 6, t=0.0,
         mode="signed")
def test_finite_inputs_give_finite_rotor_speeds(y, velocity, disturbance, t, mode):
    ctrl = controller(mode)
    for k in range(3):  # a few steps: the command filter carries state
        out = ctrl.update(t + k * 1e-3, y, Estimate(velocity=velocity, disturbance=disturbance))
        assert all(math.isfinite(w) for w in out.omega), out
        assert all(math.isfinite(v) for v in out.u + out.reference + out.reference_rate)
        assert out.fallback is None
        if mode == "limited":
            assert all(0.0 <= w <= SCENARIO.controller.actuator.rotor_speed_max for w in out.omega)


def test_non_finite_estimates_fall_back_to_the_nftsm_law_per_channel():
    """NaN velocity on x and inf disturbance on phi: those terms are refused, the rest is used."""
    y0, y1 = [0.9, 0.1, 1.9, 0.01, -0.02, 0.03], [0.9005, 0.1002, 1.9001, 0.0101, -0.0202, 0.0301]
    velocity, disturbance = [0.5, 0.2, 0.1, 0.01, -0.02, 0.01], [0.3, -0.2, 0.1, 0.5, 0.4, -0.3]
    bad_v, bad_d = list(velocity), list(disturbance)
    bad_v[0], bad_d[3] = math.nan, math.inf
    refused, reference = controller(), controller()
    for ctrl in (refused, reference):
        ctrl.update(0.0, y0, Estimate(velocity, disturbance))
    out = refused.update(1e-3, y1, Estimate(bad_v, bad_d))
    assert out.fallback == [True, False, False, True, False, False]
    # the same as giving the backward difference of the pose and no disturbance compensation
    by_hand_v, by_hand_d = list(velocity), list(disturbance)
    by_hand_v[0], by_hand_d[3] = (y1[0] - y0[0]) / 1e-3, 0.0
    expected = reference.update(1e-3, y1, Estimate(by_hand_v, by_hand_d))
    assert out.omega == pytest.approx(expected.omega, rel=1e-12)
    assert all(math.isfinite(w) for w in out.omega)


def test_the_fallback_is_per_run_in_a_batch():
    y = [np.array([0.9, 0.9]), np.array([0.1, 0.1]), np.array([1.9, 1.9])] + [np.zeros(2)] * 3
    velocity = [np.array([0.5, math.nan])] + [np.zeros(2)] * 5
    disturbance = [np.array([0.3, 0.3])] + [np.zeros(2)] * 5
    out = controller().update(0.0, y, Estimate(velocity, disturbance))
    single = controller().update(0.0, [0.9, 0.1, 1.9, 0.0, 0.0, 0.0],
                                 Estimate([0.5] + [0.0] * 5, [0.3] + [0.0] * 5))
    assert np.all(np.isfinite(np.array(out.omega)))
    assert [w[0] for w in out.omega] == pytest.approx(single.omega, rel=1e-12)  # the clean run is untouched
    assert list(out.fallback[0]) == [False, True]


# ---------------------------------------------------------------- allocation

# demands far outside the rotor box (paper model, rotor_speed_max 1000 rad/s): negative squares, squares beyond
# 1000^2; the allocation (control/allocation.py, tested in test_allocation.py) keeps every rotor in range, so
# no negative square reaches the square root
LIMITED = [
    [0.0, 300.0, 0.0, 0.0],  # roll torque alone: -U2 rows negative
    [19.6, 0.0, -200.0, 50.0],
    [-5.0, 0.0, 0.0, 0.0],  # negative thrust: every square negative
    [19.6, 1.0, 1.0, 1.0],  # 1 N m of yaw is 1.4e6 (rad/s)^2 per rotor
    [19.6, 0.0, 0.0, 0.35],  # hover +- 4.9e5 (rad/s)^2 of yaw
    [19.6, 0.002, -0.001, 0.0005],  # near hover (666 rad/s): every rotor in range
]


@pytest.mark.parametrize("u", LIMITED)
def test_limited_mode_keeps_every_rotor_in_its_range(u):
    w = allocate(u, BODY, "limited", 1000.0)
    assert all(math.isfinite(v) and 0.0 <= v <= 1000.0 for v in w)
    wb = allocate([np.array([v, v]) for v in u], BODY, "limited", 1000.0)
    assert [b[0] for b in wb] == w and [b[1] for b in wb] == w  # a batch: the same bits


@pytest.mark.parametrize("v, expected", [(-4.0, -2.0), (-1e-300, -1e-150), (0.0, 0.0), (1e-300, 1e-150),
                                         (2.25, 1.5), (1e300, 1e150), (-1e300, -1e150)])
def test_signed_sqrt_is_sign_times_sqrt_abs(v, expected):
    w = signed_sqrt(v)
    assert w == pytest.approx(expected, rel=1e-15)
    assert w * abs(w) == pytest.approx(v, rel=1e-15)  # thrust C_T w|w| = C_T v
    assert signed_sqrt(np.array([v]))[0] == pytest.approx(w, rel=1e-15)


def test_signed_mode_realises_any_demand_exactly():
    for u in ([19.6, 300.0, -200.0, 50.0], [-5.0, 0.0, 0.0, 1.0], [0.0, 0.0, 0.0, 0.0]):
        assert mixer(allocate(u, BODY, "signed"), BODY) == pytest.approx(u, rel=1e-9, abs=1e-9)


# ---------------------------------------------------------------- GPEBO update law

H = 1e-3


@settings(max_examples=200, deadline=None)
@given(det=st.floats(allow_nan=True, allow_infinity=True), gamma=st.floats(1e-3, 1e3))
@example(det=0.0, gamma=0.44)
@example(det=-1e-200, gamma=0.44)
@example(det=math.inf, gamma=0.44)
@example(det=math.nan, gamma=0.44)
def test_adaptation_step_is_always_a_finite_contraction(det, gamma):
    g, gain = adaptation_step(gamma, det, H)
    assert 0.0 <= g <= 1.0 and math.isfinite(gain)
    if not math.isfinite(det) or det == 0.0:
        assert (g, gain) == (0.0, 0.0)  # nothing adapts
    elif abs(det) < 1e-100:
        assert gain == pytest.approx(gamma * det * H, rel=1e-9)  # the Delta -> 0 limit, no division


def test_adaptation_step_is_continuous_across_the_small_delta_switch():
    below, above = adaptation_step(0.44, 0.999e-150, H), adaptation_step(0.44, 1.001e-150, H)
    assert below[1] == pytest.approx(above[1], rel=3e-3)


@pytest.mark.parametrize("det", [1e8, -1e8, 1e200])
def test_adaptation_step_is_eta_hat_equals_y_over_delta_for_a_large_delta(det):
    """gamma Delta^2 h ~ 4e12 (1e8) or overflowing (1e200): g = 1, so eta_hat = Y / Delta at once."""
    g, gain = adaptation_step(0.44, det, H)
    assert g == 1.0 and gain == 1.0 / det


# ---------------------------------------------------------------- GPEBO overflow

def run_channel(observer, steps, y_of_k, b=0.0):
    est = observer.reset(y_of_k(0))
    out = [est]
    for k in range(1, steps):
        out.append(observer.update(y_of_k(k), [b] * 6, [b] * 6))
    return out


def test_an_unstable_channel_overflows_without_nan_estimates():
    """A = +100 1/s: Delta ~ chi^4 overflows at ~1.8 s, chi = e^{100 t} itself at ~7.1 s; estimates stay finite."""
    obs = Gpebo([100.0] * 6, GpeboParams(), H)
    ests = run_channel(obs, 8000, lambda k: [math.sin(k * H)] * 6)
    assert obs.overflowed == [True] * 6 and not math.isfinite(obs.regressors[0].z[0])  # the case is exercised
    for est in ests:
        assert all(math.isfinite(v) for v in est.velocity + est.disturbance)
    assert ests[-1] == ests[-500]  # frozen: the last finite estimate is held


def test_an_extreme_run_in_a_batch_does_not_poison_the_others():
    def y_batch(k):
        return [np.array([math.sin(k * H), math.sin(k * H) + (1e300 if k > 300 else 0.0)])] * 6

    batch = Gpebo([-0.0175] * 6, GpeboParams(), H)
    single = Gpebo([-0.0175] * 6, GpeboParams(), H)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # numpy reports the overflow it meets
        ests = run_channel(batch, 800, y_batch)
    ref = run_channel(single, 800, lambda k: [math.sin(k * H)] * 6)
    for est, r in zip(ests, ref):
        assert np.all(np.isfinite(np.array(est.velocity + est.disturbance)))
        assert est.disturbance[0][0] == pytest.approx(r.disturbance[0], rel=1e-12, abs=1e-12)
        assert est.velocity[0][0] == pytest.approx(r.velocity[0], rel=1e-12, abs=1e-12)


def test_a_restart_recovers_an_overflowed_channel():
    """Restarts every second: an A = +100 1/s channel is never older than ~1 s, so it never overflows."""
    params = GpeboParams(restart_period=1.0, handover=0.2)
    obs = RestartingGpebo([100.0] * 6, params, H)
    ests = run_channel(obs, 8000, lambda k: [math.sin(k * H)] * 6)
    assert obs.restarts == 7 and not any(obs.overflowed)
    assert all(math.isfinite(v) for est in ests for v in est.velocity + est.disturbance)
