"""Vehicles through the nodes: ``-p`` beats a params file's node section, the rotor numbering on the topic,
the controller's fail-safe counters equal to the offline count, the same numbers as offline.
"""

from __future__ import annotations

import dataclasses
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_sim.offline.experiment import actuator_metrics, metrics_of
from quad_sim.launch.supervisor import launch
from quad_gpebo_control.params import default_config_path, load_scenario, one_params_file, vehicle_path
from quad_gpebo_control.ros import codec
from quad_sim.offline.simulation import simulate

REPO = Path(__file__).resolve().parents[2]
PAPER = default_config_path()


def _observer_ready_line(ros_env, *ros_args: str, timeout: float = 60.0) -> str:
    """Start an observer node, return its ``ready:`` line (or its output if it ended first), stop it."""
    argv = [sys.executable, "-m", "quad_gpebo_control.ros.observer_node", "--ros-args", *ros_args]
    proc = subprocess.Popen(argv, env=ros_env.env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)
    lines = []
    try:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            if not line:
                break
            lines.append(line)
            if "ready:" in line:
                return line
        return "".join(lines)
    finally:
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        proc.communicate(timeout=20)


@pytest.mark.integration
def test_a_p_override_beats_a_node_section_of_the_params_file(ros_env):
    """paper.yaml sets ``kind: gpebo`` in its ``/**/observer`` section; ``-p kind:=eso`` wins (rcl alone would
    keep gpebo: it applies -p as a ``/**`` entry, before the node's own sections)."""
    line = _observer_ready_line(ros_env, "--params-file", str(PAPER), "-p", "kind:=eso", "-r", "__ns:=/quad")
    assert "ready: kind eso" in line, line
    line = _observer_ready_line(ros_env, "--params-file", str(PAPER), "-r", "__ns:=/quad")
    assert "ready: kind gpebo" in line, line


@pytest.mark.integration
def test_layered_params_files_reach_a_node_and_bad_layers_are_refused(ros_env, tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("/**:\n  ros__parameters: {rotors: {order: [1, 1, 2, 3]}}\n")
    out = _observer_ready_line(ros_env, "--params-file", str(PAPER), "--params-file", str(vehicle_path("crazyflie")),
                               "--params-file", str(bad), "-r", "__ns:=/quad")
    assert "error: parameter 'rotors.order': got [1, 1, 2, 3]; allowed: a permutation of 1, 2, 3, 4" in out, out


def test_the_rotor_order_maps_core_rotors_to_the_topic():
    px4 = codec.rotor_speeds_codec([4, 3, 2, 1])
    core = [1.0, 2.0, 3.0, 4.0]  # the paper's rotors 1..4
    data = px4.encode(7, 1000, core)
    k, topic = codec.ROTOR_SPEEDS.decode(data, 1000)  # what a bridge reads: rotor_1 = PX4 motor 1 = core 4
    assert (k, topic) == (7, [4.0, 3.0, 2.0, 1.0])
    assert px4.decode(data, 1000) == (7, core)
    assert codec.rotor_speeds_codec((1, 2, 3, 4)) is codec.ROTOR_SPEEDS  # the paper's numbering: no reorder
    with pytest.raises(ValueError, match="not a permutation"):
        codec.RotorOrder([1, 2, 2, 4])


@pytest.mark.integration
def test_a_vehicle_through_the_nodes_equals_offline_and_counts_its_saturated_steps(ros_env, tmp_path):
    """X500 (PX4 numbering [4, 3, 2, 1] on the topic), lockstep, 2 s: the plant's metrics equal the offline
    run's, and the controller's saturated_steps is the offline count of steps whose demand is beyond the
    rotor limits (145 while it climbs to the helix: thrust/weight 1.69)."""
    files = [PAPER, vehicle_path("x500")]
    scenario = load_scenario(files)
    duration = 2.0
    trace = tmp_path / "trace.npz"
    result = launch(one_params_file(files, tmp_path), "gpebo", domain_id=ros_env.domain_id, duration=duration,
                    trace_path=trace, quiet=True)
    assert result.returncode == 0, result.summary
    controller = result.reports["controller"]
    offline = simulate(dataclasses.replace(scenario, observer=dataclasses.replace(scenario.observer, kind="gpebo")),
                       duration)
    expected = actuator_metrics(offline, scenario, after=0.0)
    steps = len(offline.t)
    assert controller["counts"]["saturated_steps"] == round(expected["saturated_fraction"] * steps) > 0
    assert controller["saturated_per_rotor"] == [round(f * steps) for f in expected["saturated_fraction_per_rotor"]]
    assert controller["counts"]["clamped"] == 0  # the allocation keeps every speed in [0, w_max]
    from quad_sim.launch.via_nodes import _metrics_from_trace

    nodes, ref = _metrics_from_trace(trace), metrics_of(offline)
    for metric in ("ISE", "IAE"):
        assert nodes[metric] == ref[metric]


@pytest.mark.integration
def test_a_limited_controller_never_publishes_below_rotor_speed_min(ros_env, tmp_path):
    """X500 with rotor_speed_min 600 rad/s (its ARGPEBO commands go down to ~526 in the first 2 s): every speed
    the plant received is in [600, 1000]: the allocation keeps them there (nothing left to clamp) and the
    controller counted the saturated steps."""
    floor = tmp_path / "floor.yaml"
    floor.write_text("/**:\n  ros__parameters: {actuator: {rotor_speed_min: 600.0}}\n")
    files = [PAPER, vehicle_path("x500"), floor]
    trace = tmp_path / "trace.npz"
    result = launch(one_params_file(files, tmp_path), "gpebo", domain_id=ros_env.domain_id, duration=2.0,
                    trace_path=trace, quiet=True)
    assert result.returncode == 0, result.summary
    import numpy as np

    omega = np.load(trace)["omega"]
    assert len(omega) >= 1999 and omega.min() >= 600.0 and omega.max() <= 1000.0
    counts = result.reports["controller"]["counts"]
    assert counts["clamped"] == 0 and counts["saturated_steps"] > 0


@pytest.mark.integration
def test_the_observer_node_warns_and_counts_when_adaptation_dies(ros_env, tmp_path):
    """Hummingbird without restarts, health_threshold 1e11 1/s: gamma Delta^2 of x, y, z peaks near 1e12 1/s
    and falls below 1e11 about 2.2 s after the start (the 10 1/s default: 15 s); the observer node counts
    the steps (``adaptation_lost_steps``) as the offline replay does, and reports the record."""
    extra = tmp_path / "health.yaml"
    extra.write_text("/**/observer:\n  ros__parameters:\n    gpebo: {restart_period: 0.0, health_threshold: 1.0e+11}\n")
    files = [PAPER, vehicle_path("hummingbird"), extra]
    result = launch(one_params_file(files, tmp_path), "gpebo", domain_id=ros_env.domain_id, duration=3.0,
                    quiet=True)
    assert result.returncode == 0, result.summary
    report = result.reports["observer"]
    from quad_sim.offline.experiment import adaptation_health, scenario_for

    sc = scenario_for(load_scenario(files), "gpebo")
    offline = adaptation_health(sc, simulate(sc, 3.0))
    assert 2.0 < offline["first_below"] < 2.5
    assert offline["steps_any_below"] > 400
    # the same steps, up to the last pose or two that the launch may stop before or after
    assert abs(report["counts"]["adaptation_lost_steps"] - offline["steps_any_below"]) <= 2
    assert report["adaptation_health"]["steps_below"][3:] == [0, 0, 0]
    for node, ref in zip(report["adaptation_health"]["steps_below"][:3], offline["steps_below"][:3]):
        assert abs(node - ref) <= 2
