"""CNFTSM: the sign of the law, reaching the surface, and the paper's closed loop."""

import dataclasses

import numpy as np
import pytest

from quad_gpebo_control.control.cnftsm import SlidingModeLoop
from quad_sim.offline.metrics import tracking_metrics
from quad_gpebo_control.numerics import even_power, odd_power, sat
from quad_gpebo_control.params import ControllerParams, load_scenario, default_config_path
from quad_sim.offline.simulation import simulate

SCENARIO = load_scenario(default_config_path())


@pytest.mark.parametrize("loop", ["position", "attitude"])
def test_law_gives_the_reaching_law_with_exact_estimates(loop):
    """With x2_hat = x2, eta_hat = eta, the law yields S' = -F(e') (k1 S + k2 sat(S, d))."""
    gains = getattr(ControllerParams(), loop)
    law = SlidingModeLoop(gains, 0.2)
    rng = np.random.default_rng(1)
    for _ in range(200):
        e, edot, x2, eta, ref_acc, drag = rng.normal(size=6) * [1.0, 1.0, 1.0, 3.0, 1.0, 0.01]
        b, s = law.law(0, e, edot, ref_acc, drag, x2, eta)
        eddot = drag * x2 + b + eta - ref_acc  # the channel with the law applied
        mn, pq = gains.m[0] / gains.n[0], gains.p[0] / gains.q[0]
        f = pq / gains.beta[0] * even_power(edot, pq - 1)  # F(e') >= 0
        sdot = edot * (1 + mn / gains.alpha[0] * even_power(e, mn - 1)) + f * eddot
        assert sdot == pytest.approx(-f * (gains.k1[0] * s + gains.k2[0] * sat(s, 0.2)), rel=1e-9, abs=1e-9)
        assert s == pytest.approx(e + odd_power(e, mn) / gains.alpha[0] + odd_power(edot, pq) / gains.beta[0])
        if abs(s) > 0.2 and edot != 0:
            assert s * sdot < 0


def test_attitude_surfaces_are_reached_along_the_closed_loop():
    """From a tilted, yawed start: S S' < 0 wherever |S| > d, on the attitude channels.

    The command filter starts at the command (level), so the run starts with an attitude error to reach
    from (with the default 'attitude' start the roll and pitch errors would start at zero)."""
    plant = dataclasses.replace(SCENARIO.plant, initial_state=(0, 0, 2, 0.5, -0.4, 0.3) + (0.0,) * 6)
    controller = dataclasses.replace(SCENARIO.controller,
                                     trajectory=dataclasses.replace(SCENARIO.controller.trajectory, kind="hover"),
                                     command_filter=dataclasses.replace(SCENARIO.controller.command_filter,
                                                                        start="command"))
    log = simulate(dataclasses.replace(SCENARIO, plant=plant, controller=controller), duration=3.0)
    s = log.surface[:, 0, 3:]
    sdot = np.gradient(s, log.t, axis=0)
    outside = np.abs(s) > 0.2
    assert outside.sum() > 100  # the test does exercise the reaching phase
    assert np.all((s * sdot)[outside] < 0)


def test_paper_scenario_stays_bounded_and_tracks_within_half_a_metre():
    log = simulate(SCENARIO, duration=50.0)
    assert np.all(np.isfinite(log.state))
    late = np.abs(log.position_error[log.t >= 5.0, 0])
    assert late.max() < 0.5
    assert np.abs(log.state[:, 0, 3:5]).max() < 1.5  # roll and pitch stay inside +-pi/2


def test_halving_the_integration_step_changes_every_ise_by_less_than_one_percent():
    results = []
    for substeps in (1, 2):
        plant = dataclasses.replace(SCENARIO.plant, integration_substeps=substeps)
        log = simulate(dataclasses.replace(SCENARIO, plant=plant), duration=50.0)
        results.append(tracking_metrics(log.t, log.position_error[:, 0])["ISE"])
    for axis in "xyz":
        assert results[1][axis] == pytest.approx(results[0][axis], rel=0.01)


def test_batched_closed_loop_equals_one_run():
    one = simulate(SCENARIO, duration=1.0)
    three = simulate(SCENARIO, duration=1.0, batch=3)
    for i in range(3):  # bit for bit: every run of a batch is the single run's code (on any CPU)
        for name in one.SERIES:
            np.testing.assert_array_equal(getattr(three.run(i), name), getattr(one, name), err_msg=name)
