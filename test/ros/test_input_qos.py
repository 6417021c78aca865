"""The loop inputs' QoS (quad_gpebo_control/ros/qos.py, ``input_qos``): reliable in lockstep, best effort in real
time, so that a real-time node takes the pose from a sensor-data publisher (a motion-capture bridge's
``qos_profile_sensor_data``) as well as from a reliable one, and a lockstep node says why it gets nothing from one.
"""

from __future__ import annotations

import subprocess
import sys
import time
from pathlib import Path

import pytest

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


def _fused(ros_env, tmp_path: Path, timing: str) -> subprocess.Popen:
    overrides = tmp_path / "overrides.yaml"
    overrides.write_text(f"/**/observer:\n  ros__parameters: {{timing: {timing}, kind: gpebo}}\n/**/controller:\n"
                         f"  ros__parameters: {{timing: {timing}, command_filter: {{start: command}}}}\n")
    argv = [sys.executable, "-m", FUSED_MODULE, "--ros-args", "--params-file", str(REPO / "config" / "paper.yaml"),
            "--params-file", str(overrides), "-r", "__ns:=/quad"]
    return subprocess.Popen(argv, env=ros_env.env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                            text=True)


def _stop(proc: subprocess.Popen) -> str:
    if proc.poll() is None:
        proc.send_signal(2)  # SIGINT: the node stops cleanly and removes its shared memory
    try:
        out, _ = proc.communicate(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()
        out, _ = proc.communicate()
    return out


def _sensor_data_pose_publisher(ros_env):
    """A context, a node, a best-effort ``pose`` publisher and a best-effort ``rotor_speeds`` reader."""
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import qos_profile_sensor_data
    from rclpy.signals import SignalHandlerOptions
    from sensor_msgs.msg import JointState

    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_env.domain_id, signal_handler_options=SignalHandlerOptions.NO)
    node = rclpy.create_node("mocap_bridge", namespace="/quad", context=context)
    commands: list[bytes] = []
    pub = node.create_publisher(PoseStamped, "pose", qos_profile_sensor_data)
    sub = node.create_subscription(JointState, "rotor_speeds", commands.append, qos_profile_sensor_data, raw=True)
    return context, node, pub, sub, commands


def _spin(node, seconds: float, done=lambda: False) -> bool:
    from rclpy.executors import SingleThreadedExecutor

    ex = SingleThreadedExecutor(context=node.context)
    ex.add_node(node)
    deadline = time.monotonic() + seconds
    while not done() and time.monotonic() < deadline:
        ex.spin_once(timeout_sec=0.01)
    ex.remove_node(node)
    return done()


@pytest.mark.integration
def test_a_real_time_node_answers_poses_from_a_best_effort_publisher(ros_env, tmp_path):
    import rclpy

    proc = _fused(ros_env, tmp_path, "realtime")
    context, node, pub, sub, commands = _sensor_data_pose_publisher(ros_env)
    try:
        assert _spin(node, 60, lambda: pub.get_subscription_count() >= 1 and sub.get_publisher_count() >= 1), \
            "the real-time node never matched the best-effort pose publisher"
        _spin(node, 0.5)
        sent = 300
        for k in range(sent):  # hovering on the ground where the paper's vehicle starts, 1 ms apart in stamps
            pub.publish(codec.POSE.encode(k, PNS, [0.0] * 6))
            _spin(node, 0.002)
        _spin(node, 2.0, lambda: len(commands) >= sent)
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        out = _stop(proc)
    stamps = [codec.ROTOR_SPEEDS.decode(data, PNS)[0] for data in commands]
    # best effort on loopback: nothing is lost here, but the test asserts what the code guarantees, an answer to
    # the poses it got, each stamped like its pose
    assert len(stamps) >= sent // 2, out[-3000:]
    assert set(stamps) <= set(range(sent))


@pytest.mark.integration
def test_a_lockstep_node_names_the_incompatible_best_effort_pose_publisher(ros_env, tmp_path):
    import rclpy

    proc = _fused(ros_env, tmp_path, "lockstep")
    context, node, pub, _sub, commands = _sensor_data_pose_publisher(ros_env)
    try:
        assert _spin(node, 60, lambda: "observer" in node.get_node_names()), "the lockstep node never came up"
        for _ in range(15):  # 3 s of poses it cannot receive
            pub.publish(codec.POSE.encode(0, PNS, [0.0] * 6))
            _spin(node, 0.2)
        matched = pub.get_subscription_count()
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)
        out = _stop(proc)
    assert matched == 0 and not commands
    warning = next((line for line in out.splitlines() if "lockstep input /quad/pose" in line), "")
    assert "reliability" in warning and "timing:=realtime" in warning, out[-3000:]
