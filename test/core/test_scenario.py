"""Scenario pieces: parameters, disturbance profiles, trajectories and metrics."""

import numpy as np
import pytest

from quad_gpebo_control.errors import ConfigError
from quad_sim.offline.metrics import convergence_time, smoothness_metrics, step_statistics, tracking_metrics
from quad_gpebo_control.params import (ControllerParams, GpeboParams, TrajectoryParams, build, default_config_path,
                                       load_scenario, parameter_specs)
from quad_gpebo_control.control.trajectories import make_trajectory
from quad_gpebo_control.profiles import parse_piece
from quad_sim.disturbances import external_disturbance


def test_paper_config_holds_every_number_of_the_paper():
    s = load_scenario(default_config_path())
    m = s.plant.model
    assert (m.mass, m.gravity, m.inertia, m.arm_length, m.k_t, m.k_c, m.c_t, m.c_m) == (
        2.0, 9.8, (1.25, 1.25, 2.5), 0.35, 0.035, 0.011, 1.105e-5, 1.779e-7)
    pos, att = s.controller.position, s.controller.attitude
    assert (pos.alpha, pos.beta, pos.m, pos.n, pos.p, pos.q, pos.k1, pos.k2) == (
        (1.0,) * 3, (1.0,) * 3, (7,) * 3, (5,) * 3, (15,) * 3, (13,) * 3, (1.0,) * 3, (0.8,) * 3)
    assert (att.alpha, att.beta, att.m, att.n, att.p, att.q, att.k1, att.k2) == (
        (13.0,) * 3, (15.0,) * 3, (9,) * 3, (5,) * 3, (5,) * 3, (3,) * 3, (40.0, 40.0, 30.0), (3.0,) * 3)
    g = s.observer.gpebo
    assert g.lam == 500.0 and g.a2 == (250.0,) * 6 and g.b2 == (2000.0,) * 6
    assert all(0.4 <= v <= 0.48 for v in g.gamma) and all(7e4 <= v <= 3e5 for v in g.a1)
    assert all(4.5 <= v <= 11 for v in g.b1) and 0 < g.rho < 1
    assert s.controller.boundary_layer == 0.2


def test_every_parameter_has_a_description():
    for cls in (ControllerParams, GpeboParams):
        for spec in parameter_specs(cls):
            assert spec.doc, spec.name


def test_build_names_the_parameter_and_the_allowed_values():
    with pytest.raises(ConfigError, match=r"parameter 'model.mass'.*allowed: a number, in \(0, inf\)"):
        build(ControllerParams, {"model.mass": -1.0})
    with pytest.raises(ConfigError, match="parameter 'position.kk1': unknown"):
        build(ControllerParams, {"position.kk1": 1.0})


def test_paper_disturbance_profile():
    d = external_disturbance(load_scenario(default_config_path()).plant.disturbance)
    assert d(5.0) == [0.0] * 6
    assert d(15.0) == [3.0, 3.0, 3.0, 2.0, 2.0, 2.0]
    assert d(25.0)[0] == pytest.approx(3 - 0.2 * 25) and d(25.0)[3] == pytest.approx(2 + 2 * np.sin(25.0))
    assert d(35.0)[0] == pytest.approx(3 + 3 * np.sin(35.0)) and d(35.0)[3] == -2.0
    assert d(45.0) == [0.0] * 6
    times = np.array([5.0, 15.0, 25.0, 35.0, 45.0])
    assert np.allclose(d.sample(times), [d(t) for t in times])


@pytest.mark.parametrize("text", ["", "cubic 1", "constant", "ramp 1 x", "sine 1 2", "constant nan"])
def test_bad_pieces_are_refused(text):
    with pytest.raises(ConfigError, match="pieces"):
        parse_piece(text)


STEP_TIME = 2.0  # inside the sampled [0, 4] s, so the step trajectory's jump is exercised


@pytest.mark.parametrize("kind", ["helix", "hover", "step", "figure_eight"])
def test_trajectory_derivatives_are_consistent(kind):
    traj = make_trajectory(TrajectoryParams(kind=kind, step_time=STEP_TIME))
    t = np.linspace(0.0, 4.0, 4001)
    r = traj(t)
    # np.gradient is a central difference: away from a jump (the step's, at STEP_TIME) it must agree
    smooth = np.ones_like(t, dtype=bool)
    smooth[:5] = smooth[-5:] = False
    if kind == "step":
        smooth &= np.abs(t - STEP_TIME) > 5e-3
    assert np.allclose(np.gradient(r.position, t, axis=0)[smooth], r.velocity[smooth], atol=1e-5)
    assert np.allclose(np.gradient(r.velocity, t, axis=0)[smooth], r.acceleration[smooth], atol=1e-5)
    assert np.allclose(np.gradient(r.yaw, t)[smooth], r.yaw_rate[smooth], atol=1e-5)
    one = traj(1.5)
    assert np.allclose(one.position, traj(np.array([1.5])).position[0])


def test_step_trajectory_jumps_by_step_at_step_time():
    p = TrajectoryParams(kind="step", step_time=STEP_TIME, step=(1.0, -2.0, 0.5))
    traj = make_trajectory(p)
    center = np.asarray(p.center)
    t = np.array([0.0, STEP_TIME - 1e-3, STEP_TIME, STEP_TIME + 1e-3, 4.0])
    r = traj(t)
    expected = center + np.outer([0, 0, 1, 1, 1], [1.0, -2.0, 0.5])
    assert np.array_equal(r.position, expected)
    assert not r.velocity.any() and not r.acceleration.any() and not r.yaw.any() and not r.yaw_rate.any()
    for ti, pi in zip(t, expected, strict=True):  # the float path (the controller's) agrees
        one = traj(float(ti))
        assert one.position == tuple(pi) and one.velocity == (0.0,) * 3 and one.yaw == 0.0


def test_paper_helix():
    r = make_trajectory(TrajectoryParams())(2.0)
    assert np.allclose(r.position, [np.cos(1.0), np.sin(1.0), 2.2])
    assert r.yaw == pytest.approx(np.pi / 3 * np.sin(1.0))


def test_metrics_of_a_known_error():
    t = np.arange(0, 10, 0.001)
    e = np.stack([np.ones_like(t), 2 * np.ones_like(t), np.where(t < 5, 1.0, 0.0)], axis=1)
    m = tracking_metrics(t, e, settle=5.0)
    assert m["ISE"] == pytest.approx({"x": 10.0, "y": 40.0, "z": 5.0}, rel=1e-9)
    assert m["IAE"] == pytest.approx({"x": 10.0, "y": 20.0, "z": 5.0}, rel=1e-9)
    assert m["RMSE"] == pytest.approx({"x": 1.0, "y": 2.0, "z": 0.0})
    assert m["peak"]["z"] == 0.0


def test_step_statistics_of_known_signals():
    """A ramp never flips, a period-2 alternation always does; mean step and total variation as computed by hand."""
    h = 0.001
    t = np.arange(0, 2, h)
    ramp = 3.0 * t
    alternation = np.where(np.arange(len(t)) % 2 == 0, 1.0, -1.0)
    still = np.full_like(t, 7.0)
    s = step_statistics(t, np.stack([ramp, alternation, still], axis=1), start=1.0)
    assert s["mean_abs_step"] == pytest.approx([3.0 * h, 2.0, 0.0], rel=1e-9, abs=1e-15)
    assert s["tv_rate"] == pytest.approx([3.0, 2.0 / h, 0.0], rel=1e-6, abs=1e-12)
    assert s["sign_flips"].tolist() == [0.0, 1.0, 0.0]
    assert s["mean_abs"] == pytest.approx([3.0 * 1.4995, 1.0, 7.0], rel=1e-6)
    bad = step_statistics(t, np.stack([ramp, np.where(t > 1.5, np.nan, 0.0)], axis=1), start=1.0)
    assert np.isfinite(bad["mean_abs_step"][0]) and np.isnan(bad["mean_abs_step"][1])
    assert np.isnan(step_statistics(t, ramp[:, None], start=1.9995)["sign_flips"][0])  # < 3 samples


def test_smoothness_mixes_the_rotor_speeds_and_integrates_the_effort():
    """Hover speeds give U = (m g, 0, 0, 0): effort m^2 g^2 per second of the window; a torque alternation flips."""
    from quad_gpebo_control.model import RigidBody
    from quad_gpebo_control.params import ModelParams

    body = RigidBody.from_params(ModelParams())
    t = np.arange(0, 10, 0.001)
    w = np.full((len(t), 4), body.hover_speed())
    w[::2, :2] += 1.0  # rotors 1, 2 up and 3, 4 down every other step: U4 alternates
    w[::2, 2:] -= 1.0
    m = smoothness_metrics(t, w, body, settle=5.0)
    assert m["U"]["mean_abs"]["U1"] == pytest.approx(body.mass * body.gravity, rel=1e-4)
    assert m["U"]["sign_flips"]["U4"] == 1.0 and m["U"]["sign_flips"]["U2"] == 0.0
    assert m["omega"]["mean_abs_step"]["w1"] == pytest.approx(1.0)
    assert m["effort"] == pytest.approx(5.0 * (body.mass * body.gravity) ** 2, rel=1e-3)


def test_convergence_time():
    t = np.arange(0, 10, 0.01)
    err = np.where((t > 2) & (t < 2.5), 1.0, 0.0)
    assert convergence_time(t, err, [2.0], tolerance=0.1, horizon=3.0) == [pytest.approx(0.5, abs=0.011)]
