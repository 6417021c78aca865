"""The loop inputs' QoS (quad_gpebo_control/ros/qos.py, ``input_qos``): reliable in lockstep, best effort in real
time, so that a real-time node takes the pose from a sensor-data publisher (a motion-capture bridge's
``qos_profile_sensor_data``) as well as from a reliable one, and a lockstep node says why it gets nothing from one.
"""

from __future__ import annotations

from contextlib import contextmanager
from pathlib import Path

import pytest

from helpers.procs import node_and_probe, spin_until
from quad_gpebo_control.ros import codec
from quad_gpebo_control.ros.qos import input_qos, loop_qos
from quad_sim.launch.supervisor import FUSED_MODULE

REPO = Path(__file__).resolve().parents[2]
PNS = 1_000_000  # the paper config's 1 kHz


def test_input_qos_is_the_loops_reliable_profile_in_lockstep_and_best_effort_in_real_time():
    from rclpy.qos import ReliabilityPolicy

    lockstep, realtime, loop = input_qos(False, 1000), input_qos(True, 1000), loop_qos(1000)
    assert lockstep == loop
    assert realtime.reliability == ReliabilityPolicy.BEST_EFFORT
    assert (realtime.history, realtime.depth, realtime.durability) == (loop.history, loop.depth, loop.durability)


@contextmanager
def fused_and_mocap_bridge(ros_env, tmp_path: Path, timing: str):
    """The fused estimator-controller in ``timing``, and a probe publishing ``/quad/pose`` with sensor-data QoS
    (best effort, keep-last 5) and reading ``/quad/rotor_speeds`` best effort: yields ``(proc, probe, pose_pub,
    commands)``."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    overrides = tmp_path / "overrides.yaml"
    overrides.write_text(f"/**/observer:\n  ros__parameters: {{timing: {timing}, kind: gpebo}}\n/**/controller:\n"
                         f"  ros__parameters: {{timing: {timing}, command_filter: {{start: command}}}}\n")
    with node_and_probe(FUSED_MODULE, ros_env, REPO, "mocap_bridge", "--params-file", str(REPO / "config" /
                        "paper.yaml"), "--params-file", str(overrides), "-r", "__ns:=/quad") as (proc, probe, _):
        commands: list[bytes] = []
        pub = probe.create_publisher(PoseStamped, "/quad/pose", qos_profile_sensor_data)
        # (best effort too, but deep: a probe slowed by a loaded machine keeps every command it was sent)
        probe.create_subscription(JointState, "/quad/rotor_speeds", commands.append, input_qos(True, 1000), raw=True)
        yield proc, probe, pub, commands


@pytest.mark.integration
def test_a_real_time_node_answers_poses_from_a_best_effort_publisher(ros_env, tmp_path):
    sent = 300
    with fused_and_mocap_bridge(ros_env, tmp_path, "realtime") as (proc, probe, pub, commands):
        assert spin_until(probe, lambda: pub.get_subscription_count() >= 1 and probe.count_publishers(
            "/quad/rotor_speeds") >= 1, timeout=60), "the real-time node never matched the best-effort publisher"
        spin_until(probe, lambda: False, timeout=0.5)
        for k in range(sent):  # on the ground where the paper's vehicle starts, stamps 1 ms apart
            pub.publish(codec.POSE.encode(k, PNS, [0.0] * 6))
            spin_until(probe, lambda: False, timeout=0.002)
        spin_until(probe, lambda: len(commands) >= sent, timeout=2.0)
    stamps = [codec.ROTOR_SPEEDS.decode(data, PNS)[0] for data in commands]
    # best effort loses nothing on loopback here, but the test asserts what the code guarantees: answers to the
    # poses it got, each stamped like its pose
    assert len(stamps) >= sent // 2, proc.output[-3000:]
    assert set(stamps) <= set(range(sent))


@pytest.mark.integration
def test_a_lockstep_node_names_the_incompatible_best_effort_pose_publisher(ros_env, tmp_path):
    with fused_and_mocap_bridge(ros_env, tmp_path, "lockstep") as (proc, probe, pub, commands):
        def warned() -> bool:
            pub.publish(codec.POSE.encode(0, PNS, [0.0] * 6))  # a pose it cannot receive
            return any("lockstep input /quad/pose" in line for line in proc.lines)

        spin_until(probe, warned, timeout=60)
        matched = pub.get_subscription_count()
    assert matched == 0 and not commands
    warning = next((line for line in proc.output.splitlines() if "lockstep input /quad/pose" in line), "")
    assert "reliability" in warning and "timing:=realtime" in warning, proc.output[-3000:]
