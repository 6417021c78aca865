"""RotorPy behind the plant node: a lockstep run through the nodes gives the offline stepped loop's numbers."""

from __future__ import annotations

import pytest

from quad_sim.offline.experiment import metrics_of, scenario_for
from quad_sim.launch.via_nodes import run_via_nodes
from quad_gpebo_control.params import load_scenario
from quad_sim.offline.stepped import simulate_stepped

HUMMINGBIRD = """
/**:
  ros__parameters:
    model: {mass: 0.5, gravity: 9.81, inertia: [3.65e-3, 3.68e-3, 7.03e-3], arm_length: 0.17, k_t: 0.2233,
            k_c: 0.0, c_t: 5.57e-6, c_m: 1.36e-7, motor_time_constant: 0.005}
    actuator: {mode: limited, rotor_speed_max: 1500.0}
/**/plant:
  ros__parameters:
    initial_state: [1.0, 0.0, 2.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
    backend: rotorpy
    rotorpy: {c_d: [0.005, 0.005, 0.01], k_d: 1.19e-4, k_z: 2.32e-4, k_h: 3.39e-3, integrator: rk4}
/**/controller:
  ros__parameters:
    command_filter: {start: command}
"""


@pytest.mark.integration
def test_rotorpy_through_the_nodes_equals_the_offline_stepped_loop(ros_env, tmp_path):
    pytest.importorskip("rotorpy", reason="the optional RotorPy extra is not installed (make rotorpy)")
    config = tmp_path / "hummingbird.yaml"
    config.write_text(HUMMINGBIRD)
    offline = metrics_of(simulate_stepped(scenario_for(load_scenario(config), "gpebo"), 0.6))
    nodes = run_via_nodes(config, ["gpebo"], duration=0.6, domain_id=ros_env.domain_id, timeout=240)["schemes"]["gpebo"]
    for metric in ("ISE", "IAE"):  # (RMSE and peak are taken after 5 s)
        assert nodes[metric] == offline[metric], metric
