"""``observer.rotor_speeds: measured`` through the nodes: the plant publishes ``rotor_speeds/measured`` at the
pose's stamp, the observer pairs pose k with measured k, and a lockstep run equals the offline stepped loop."""

from __future__ import annotations

import dataclasses

import pytest

from quad_sim.offline.experiment import metrics_of, scenario_for
from quad_sim.launch.via_nodes import run_via_nodes
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_gpebo_control.params.rosfile import one_params_file
from quad_gpebo_control.params.vehicles import vehicle_path
from quad_sim.offline.stepped import simulate_stepped

pytestmark = pytest.mark.integration

MEASURED = """
/**/plant:
  ros__parameters:
    initial_state: [1.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
/**/observer:
  ros__parameters:
    rotor_speeds: measured
    model: {motor_time_constant: 0.02}   # not the plant's 0.005: 'modelled' would fly otherwise
"""


def _config(tmp_path, backend: str):
    extra = tmp_path / "measured.yaml"
    text = MEASURED if backend == "numba" else MEASURED.replace(
        "    initial_state:", "    backend: rotorpy\n    rotorpy: {integrator: rk4}\n    initial_state:")
    extra.write_text(text)
    return one_params_file([default_config_path(), vehicle_path("hummingbird"), extra], tmp_path)


@pytest.mark.parametrize("fused", [False, True], ids=["separate", "fused"])
def test_the_nodes_feed_the_observer_the_measured_speeds_as_the_offline_loop(ros_env, tmp_path, fused):
    config = _config(tmp_path, "numba")
    sc = scenario_for(load_scenario(config), "eso")
    assert sc.observer.rotor_speeds == "measured" and sc.plant.model.motor_time_constant == 0.005
    offline = metrics_of(simulate_stepped(sc, 0.8))
    modelled = metrics_of(simulate_stepped(dataclasses.replace(
        sc, observer=dataclasses.replace(sc.observer, rotor_speeds="modelled")), 0.8))
    assert modelled["ISE"] != offline["ISE"]  # the test tells the two apart
    out = run_via_nodes(config, ["eso"], duration=0.8, domain_id=ros_env.domain_id, timeout=240, fused=fused)
    nodes = out["schemes"]["eso"]
    for metric in ("ISE", "IAE"):  # (RMSE and peak are taken after 5 s)
        assert nodes[metric] == offline[metric], metric
    assert out["runs"]["eso"]["steps"] == 800


def test_rotorpy_through_the_nodes_with_measured_speeds_equals_the_offline_loop(ros_env, tmp_path):
    pytest.importorskip("rotorpy", reason="the optional RotorPy extra is not installed (make rotorpy)")
    config = _config(tmp_path, "rotorpy")
    sc = scenario_for(load_scenario(config), "gpebo")
    assert sc.plant.backend == "rotorpy"
    offline = metrics_of(simulate_stepped(sc, 0.5))
    nodes = run_via_nodes(config, ["gpebo"], duration=0.5, domain_id=ros_env.domain_id, timeout=240)
    for metric in ("ISE", "IAE"):
        assert nodes["schemes"]["gpebo"][metric] == offline[metric], metric
