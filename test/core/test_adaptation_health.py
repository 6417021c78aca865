"""ARGPEBO adaptation health: gamma Delta^2 below ``gpebo.health_threshold`` is counted and reported.

Analytic counter cases; the compiled stage's rates equal the readable observers' (plain and restarting);
on the Hummingbird (A = -0.447 1/s) without restarts adaptation dies about 15 s after the start
(gamma Delta^2 falls like exp(4 A t) from ~1e12 1/s: ln(1e11) / 1.79 = 14 s), and the vehicle file's
restarts keep it alive.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quad_gpebo_control.errors import ConfigError
from quad_sim.offline.experiment import adaptation_health, scenario_for, simulate_loop
from quad_gpebo_control.kernels.stages import ObserverStage
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.observers import make_observer
from quad_gpebo_control.observers.gpebo import HEALTH_THRESHOLD, AdaptationHealth, adaptation_rate
from quad_gpebo_control.params import GpeboParams, default_config_path, load_scenario, vehicle_path

SCENARIO = load_scenario(default_config_path())


def test_a_channel_is_counted_only_after_it_reached_the_threshold():
    h = AdaptationHealth(10.0)
    rising = [[0.0] * 6, [5.0] * 6, [20.0] * 6]
    assert [h.update(r) for r in rising] == [[], [], []]
    assert h.steps_below == [0] * 6 and h.reached == [True] * 6
    assert h.update([20.0, 9.0, 20.0, 20.0, math.nan, 20.0]) == [1, 4]  # NaN (overflow) counts as below
    assert h.update([20.0, 8.0, 20.0, 20.0, math.nan, 20.0]) == []  # warned once per episode
    assert h.update([20.0] * 6) == []
    assert h.update([20.0, 1.0, 20.0, 20.0, 20.0, 20.0]) == [1]  # a new episode
    assert h.steps_below == [0, 3, 0, 0, 2, 0]
    report = h.report()
    assert report["steps_any_below"] == 3 and report["first_below_step"] == 3
    assert report["lowest_rate"] == 1.0 and report["threshold"] == 10.0


@pytest.mark.parametrize("bad", [0.0, -1.0, math.nan])
def test_a_threshold_that_is_not_positive_is_refused(bad, tmp_path):
    with pytest.raises(ValueError, match="health_threshold"):
        AdaptationHealth(bad)
    f = tmp_path / "bad.yaml"
    f.write_text(f"/**/observer:\n  ros__parameters:\n    gpebo:\n      health_threshold: {bad}\n")
    with pytest.raises(ConfigError, match="health_threshold"):
        load_scenario([default_config_path(), f])


def test_the_schema_default_is_the_documented_threshold():
    assert GpeboParams().health_threshold == HEALTH_THRESHOLD == 10.0


@pytest.mark.parametrize("restart_period", [0.0, 0.05])
def test_the_compiled_stage_reports_the_readable_observers_rates(restart_period):
    params = dataclasses.replace(SCENARIO.observer.gpebo, restart_period=restart_period, handover=0.01)
    op = dataclasses.replace(SCENARIO.observer, gpebo=params)
    body = RigidBody.from_params(op.model)
    readable = make_observer(op, body.drag)
    stage = ObserverStage(make_observer(op, body.drag), body)
    rng = np.random.default_rng(0)
    y = [1.0, 0.0, 2.0, 0.0, 0.0, 0.0]
    readable.reset(y)
    stage.step(y, None)
    w = [float(body.hover_speed())] * 4
    for _ in range(150):
        y = [v + 1e-4 * rng.standard_normal() for v in y]
        stage.step(y, w)
        # Delta depends on time only (observers/gpebo.py): the readable observer needs no real inputs
        readable.update(y, [0.0] * 6, [0.0] * 6)
        rates = stage.adaptation_rates().tolist()
        assert rates == readable.adaptation_rates
    assert rates == [adaptation_rate(g, d) for g, d in zip(params.gamma, readable.delta_det)]
    assert min(rates) > HEALTH_THRESHOLD


def _hummingbird(*extra):
    return scenario_for(load_scenario([default_config_path(), vehicle_path("hummingbird"), *extra]), "gpebo")


def test_adaptation_dies_on_the_hummingbird_without_restarts_and_is_reported(tmp_path):
    off = tmp_path / "no_restarts.yaml"
    off.write_text("/**/observer:\n  ros__parameters:\n    gpebo:\n      restart_period: 0.0\n")
    sc = _hummingbird(off)
    health = adaptation_health(sc, simulate_loop(sc, 17.0))
    assert 14.0 < health["first_below"] < 16.0  # ln(1e11) / (4 * 0.447) after the start
    assert health["steps_below"][:3] == [health["steps_any_below"]] * 3 and health["steps_below"][3:] == [0] * 3
    assert 0.05 < health["fraction_below"] < 0.2


def test_the_vehicle_files_restarts_keep_the_hummingbird_adapting():
    sc = _hummingbird()
    assert sc.observer.gpebo.restart_period > 0.0  # 'auto' resolved
    health = adaptation_health(sc, simulate_loop(sc, 17.0))
    assert health["first_below"] is None and health["steps_any_below"] == 0 and all(health["reached"])
