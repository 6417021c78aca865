"""Evaluation from a bag alone equals evaluation of the same run in memory."""

import dataclasses

import numpy as np
import pytest

from quad_sim.bag.evaluate import evaluate_bags, load_run, reestimate
from quad_sim.bag.export import write_run
from quad_sim.offline.experiment import metrics_of
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.simulation import simulate

SCENARIO = load_scenario(default_config_path())


@pytest.fixture(scope="module")
def run_and_bag(tmp_path_factory):
    log = simulate(SCENARIO, duration=6.0)  # RMSE and peak are taken after 5 s
    bag = write_run(log, tmp_path_factory.mktemp("bags") / "gpebo-test", SCENARIO.plant.control_rate)
    return log, bag


def test_metrics_from_the_bag_equal_the_live_metrics(run_and_bag):
    log, bag = run_and_bag
    live = metrics_of(dataclasses.replace(log, t=log.t[:-1], state=log.state[:-1], reference=log.reference[:-1],
                                          omega=log.omega[:-1]))
    from_bag = evaluate_bags([bag])["schemes"]["gpebo"]
    for metric in ("ISE", "IAE", "RMSE", "peak"):
        for axis in "xyz":
            assert from_bag[metric][axis] == pytest.approx(live[metric][axis], rel=1e-9)


def _numbers(doc, path=""):
    if isinstance(doc, dict):
        for k, v in doc.items():
            yield from _numbers(v, f"{path}.{k}")
    else:
        yield path, doc


def test_smoothness_from_the_bag_equals_the_live_smoothness(run_and_bag):
    """Every smoothness figure (per rotor, per U_i, effort) of the bag's rotor speeds is the live run's to 1e-9."""
    log, bag = run_and_bag
    live = metrics_of(dataclasses.replace(log, t=log.t[:-1], state=log.state[:-1], reference=log.reference[:-1],
                                          omega=log.omega[:-1]))["smoothness"]
    from_bag = evaluate_bags([bag])["schemes"]["gpebo"]["smoothness"]
    live_numbers, bag_numbers = dict(_numbers(live)), dict(_numbers(from_bag))
    assert live_numbers.keys() == bag_numbers.keys() and len(live_numbers) == 4 * 4 * 2 + 1
    for key, value in live_numbers.items():
        assert np.isfinite(value), key
        assert bag_numbers[key] == pytest.approx(value, rel=1e-9, abs=1e-15), key
    assert min(live["omega"]["mean_abs_step"].values()) > 0.0 and 0.0 <= live["U"]["sign_flips"]["U2"] <= 1.0


def test_bag_run_log_reproduces_the_series(run_and_bag):
    log, bag = run_and_bag
    back = load_run(bag)  # the last step is read as the plant's final state and left out
    n = len(log.t) - 1
    assert np.allclose(back.t, log.t[:n], atol=1e-12)
    assert np.allclose(back.state, log.state[:n], rtol=1e-9, atol=1e-12)  # via quaternions and body twists
    assert np.allclose(back.velocity_hat, log.velocity_hat[:n], rtol=1e-9, atol=1e-12)
    assert np.array_equal(back.disturbance_hat, log.disturbance_hat[:n])
    assert np.array_equal(back.omega, log.omega[:n])


def test_reestimating_with_the_same_observer_reproduces_the_estimates(run_and_bag):
    log, bag = run_and_bag
    again, errors = reestimate(bag, SCENARIO)
    n = len(again.t)
    assert np.allclose(again.velocity_hat, log.velocity_hat[:n], rtol=1e-6, atol=1e-9)
    assert np.allclose(again.disturbance_hat, log.disturbance_hat[:n], rtol=1e-6, atol=1e-6)
    assert set(errors["velocity_rms"]) == {"x", "y", "z", "phi", "theta", "psi"}


def test_reestimating_with_another_observer_scores_it(run_and_bag):
    """The ESO over the recorded inputs: its estimates, not the recorded (GPEBO) ones, and its scores."""
    from quad_gpebo_control.model import RigidBody
    from quad_gpebo_control.observers import make_observer
    from quad_gpebo_control.kernels.stages import ObserverStage

    log, bag = run_and_bag
    eso = SCENARIO.with_observer("eso")
    again, errors = reestimate(bag, eso)
    n = len(again.t)
    # the ESO stepped here directly over the run's measured poses and held rotor speeds
    nominal = RigidBody.from_params(eso.observer.model)
    stage = ObserverStage(make_observer(eso.observer, nominal.drag), nominal)
    expected, omega_prev = [], None
    for k in range(n):
        est = stage.step(list(log.state[k, 0, :6]), omega_prev)
        expected.append(list(est.velocity))
        omega_prev = list(log.omega[k, 0])
    assert np.allclose(again.velocity_hat[:, 0], expected, rtol=1e-6, atol=1e-6)
    # and they are not the recorded GPEBO estimates (the requested observer was used)
    assert np.abs(again.velocity_hat[:n, 0] - log.velocity_hat[:n, 0]).max() > 1e-4  # measured: 8e-4
    # the scores are the RMS errors of these estimates against the recorded truth (after 5 s)
    assert all(np.isfinite(v) for v in errors["velocity_rms"].values())
    from quad_sim.bag.evaluate import observer_errors

    assert errors == observer_errors(again)  # scored on these estimates
    _, gpebo_errors = reestimate(bag, SCENARIO)
    assert errors["velocity_rms"] != gpebo_errors["velocity_rms"]


def test_rotor_speed_metrics_and_adaptation_health_from_the_bag_equal_the_live_ones(run_and_bag):
    """What ``experiment --via-nodes`` adds from each bag (rotor speed range and limits, the ARGPEBO's
    adaptation health replayed from the bag's poses) is what the offline run reports."""
    from quad_sim.offline.experiment import adaptation_health, rotor_speed_metrics

    log, bag = run_and_bag
    live_log = dataclasses.replace(log, t=log.t[:-1], state=log.state[:-1], reference=log.reference[:-1],
                                   omega=log.omega[:-1])
    from_bag = load_run(bag)
    assert rotor_speed_metrics(from_bag, SCENARIO) == rotor_speed_metrics(live_log, SCENARIO)
    live, recorded = adaptation_health(SCENARIO, live_log), adaptation_health(SCENARIO, from_bag)
    assert recorded is not None and recorded == live
