"""Fidelity (docs/fidelity.md): the continuous-time reference loop, the command filter's start and discretisation,
and the sampled loop's convergence to the continuous one."""

import dataclasses
import math

import numpy as np
import pytest

from quad_gpebo_control.control.command_filter import CommandFilter, filter_map
from quad_sim.offline.continuous import simulate_continuous
from quad_gpebo_control.control.cnftsm import Cnftsm
from quad_sim.offline.experiment import metrics_of, scenario_for, simulate_loop, with_loop
from quad_gpebo_control.observers import Estimate
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.simulation import simulate
from quad_gpebo_control.model import RigidBody

SCENARIO = load_scenario(default_config_path())


def _with(scenario, *, start=None, scheme=None, rate=None, substeps=None, initial_state=None):
    cf = scenario.controller.command_filter
    cf = dataclasses.replace(cf, start=start or cf.start, scheme=scheme or cf.scheme)
    ctrl = dataclasses.replace(scenario.controller, command_filter=cf)
    plant, obs = scenario.plant, scenario.observer
    if rate is not None:
        plant = dataclasses.replace(plant, control_rate=rate)
        obs = dataclasses.replace(obs, control_rate=rate)
        ctrl = dataclasses.replace(ctrl, control_rate=rate)
    if substeps is not None:
        plant = dataclasses.replace(plant, integration_substeps=substeps)
    if initial_state is not None:
        plant = dataclasses.replace(plant, initial_state=tuple(initial_state))
    return dataclasses.replace(scenario, plant=plant, observer=obs, controller=ctrl)


@pytest.mark.parametrize("scheme", ["gpebo", "eso", "nftsm"])
def test_continuous_loop_halving_the_step_changes_every_ise_by_less_than_one_percent(scheme):
    """12 s: the initial transient and the disturbance switch at 10 s."""
    ise = [metrics_of(simulate_continuous(scenario_for(_with(SCENARIO, substeps=n), scheme), 12.0))["ISE"]
           for n in (1, 2)]
    for axis in "xyz":
        assert ise[1][axis] == pytest.approx(ise[0][axis], rel=0.01), axis


def test_continuous_loop_is_what_loop_continuous_runs_and_sees_no_truth():
    """`loop: continuous` dispatches to the continuous loop; the controller gets estimates, not the truth:
    after the disturbance step at 10 s the estimate lags the true disturbance (and the position error grows)."""
    sc = with_loop(scenario_for(SCENARIO, "gpebo"), "continuous")
    log = simulate_loop(sc, 10.5)
    direct = simulate_continuous(scenario_for(SCENARIO, "gpebo"), 10.5)
    np.testing.assert_array_equal(log.state, direct.state)
    after = (log.t >= 10.0) & (log.t < 10.05)
    lag = np.abs(log.disturbance_hat[after, 0, :3] - log.disturbance[after, 0, :3]).max(axis=0)
    assert np.all(lag > 0.5)  # 3 m/s^2 step, estimated within tens of ms, not at once
    assert np.all(np.isfinite(log.state))


@pytest.mark.parametrize("start", ["attitude", "command"])
def test_sampled_loop_at_a_high_rate_approaches_the_continuous_loop(start):
    """ARGPEBO, first 2 s (the transient, where sampling matters most). The 4 kHz sampled loop is within
    10 % of the continuous loop on every ISE and IAE, and at most half as far from it as the 1 kHz loop
    (measured: Y ISE -41 % at 1 kHz, -9.6 % at 4 kHz, -3.3 % at 8 kHz with the 'attitude' start)."""
    cont = metrics_of(simulate_continuous(scenario_for(_with(SCENARIO, start=start), "gpebo"), 2.0))
    fast = metrics_of(simulate(scenario_for(_with(SCENARIO, start=start, rate=4000.0), "gpebo"), 2.0))
    slow = metrics_of(simulate(scenario_for(_with(SCENARIO, start=start), "gpebo"), 2.0))
    for metric in ("ISE", "IAE"):
        for axis in "xyz":
            c, f, s = cont[metric][axis], fast[metric][axis], slow[metric][axis]
            assert f == pytest.approx(c, rel=0.10), (metric, axis, f, c)
            assert abs(f - c) <= 0.5 * abs(s - c) + 0.005 * c, (metric, axis, f, s, c)


@pytest.mark.parametrize("scheme", ["zoh", "foh", "implicit"])
def test_command_filter_step_response_is_exact(scheme):
    """Constant command from rest: phi_d = c (1 - (1 + w t) e^{-w t}) (zeta = 1), for every scheme."""
    w, h, c = 100.0, 1e-3, 0.3
    f = CommandFilter(w, 1.0, h, start="attitude", scheme=scheme)
    for k in range(60):
        (v,), (r,), (a,) = f.update((c,), (0.0,))
        t = k * h
        assert v == pytest.approx(c * (1 - (1 + w * t) * math.exp(-w * t)), abs=1e-12)
        assert r == pytest.approx(c * w * w * t * math.exp(-w * t), abs=1e-10)
        assert a == pytest.approx(c * w * w * (1 - w * t) * math.exp(-w * t), abs=1e-8)


def test_zoh_filter_is_causal_and_the_map_is_linear():
    """zoh: the value and rate at t_k do not depend on the command computed at t_k (Gamma1 = 0);
    implicit and foh do. Every scheme is the fixed linear map of filter_map."""
    phi, g0, g1 = filter_map(100.0, 1.0, 1e-3, "zoh")
    assert np.all(g1 == 0.0) and np.all(g0 != 0.0)
    for scheme, causal in (("zoh", True), ("foh", False), ("implicit", False)):
        outs = []
        for last in (0.1, 0.5):
            f = CommandFilter(100.0, 1.0, 1e-3, start="attitude", scheme=scheme)
            for c in (0.2, 0.3, last):
                v, r, a = f.update((c,), (0.0,))
            outs.append((v[0], r[0], a[0]))
        assert (outs[0][:2] == outs[1][:2]) == causal, scheme
        assert outs[0][2] != outs[1][2]  # the acceleration uses c_k in every scheme
    phi, g0, g1 = filter_map(100.0, 1.0, 1e-3, "foh")
    f = CommandFilter(100.0, 1.0, 1e-3, start="command", scheme="foh")
    f.update((0.2,))
    (v,), (r,), _ = f.update((0.7,))
    s = phi @ np.array([0.2, 0.0]) + g0 * 0.2 + g1 * 0.7
    assert (v, r) == pytest.approx(tuple(s), abs=1e-15)


@pytest.mark.parametrize("start", ["attitude", "command"])
def test_command_filter_starts_where_the_parameter_says(start):
    """First reference: the measured roll/pitch ('attitude') or the first command ('command'); rate zero.
    The controller (as the node builds it) and the continuous loop both honour it."""
    tilted = (0.0, 0.0, 0.0, 0.05, -0.03) + (0.0,) * 7
    sc = _with(SCENARIO, start=start, initial_state=tilted)
    y = list(tilted[:6])
    # the controller, as the controller node builds it
    ctrl = Cnftsm(sc.controller, RigidBody.from_params(sc.controller.model))
    out = ctrl.update(0.0, y, Estimate(velocity=[0.0] * 6, disturbance=[0.0] * 6))
    probe = Cnftsm(_with(sc, start="command").controller, RigidBody.from_params(sc.controller.model))
    command = probe.update(0.0, y, Estimate(velocity=[0.0] * 6, disturbance=[0.0] * 6)).reference[3:5]
    assert abs(command[0] - 0.05) > 0.05 and abs(command[1] + 0.03) > 0.05  # the two starts differ
    expected = [0.05, -0.03] if start == "attitude" else command
    assert out.reference[3:5] == pytest.approx(expected, abs=1e-15)
    assert out.reference_rate[3:5] == [0.0, 0.0]
    # both loops' first logged reference
    for log in (simulate(sc, 0.005), simulate_continuous(sc, 0.005)):
        assert log.reference[0, 0, 3:5] == pytest.approx(expected, abs=1e-12)
        assert np.all(log.reference_rate[0, 0, 3:5] == 0.0)


def test_defaults_command_start_and_zoh_the_paper_scenario_attitude_start():
    from quad_gpebo_control.params import ControllerParams, PlantParams

    cf = ControllerParams().command_filter
    assert (cf.start, cf.scheme) == ("command", "zoh")
    assert PlantParams().loop == "sampled" and SCENARIO.plant.loop == "sampled"
    assert SCENARIO.controller.command_filter.start == "attitude"
