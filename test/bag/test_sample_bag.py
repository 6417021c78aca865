"""The committed sample bag (bags/sample-gpebo): the first 12 s of the paper's ARGPEBO run, recorded
through the nodes. Other tools read it, the evaluator scores it, and replaying it into a fresh
observer node reproduces the estimates it recorded."""

import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from quad_sim.bag.evaluate import evaluate_bags, load_run
from quad_gpebo_control.bag.reader import bag_info
from quad_gpebo_control.ros import codec

ROOT = Path(__file__).resolve().parents[2]
SAMPLE = ROOT / "bags" / "sample-gpebo"


def test_sample_bag_is_complete():
    info = bag_info(SAMPLE)
    counts = {name: t.count for name, t in info.topics.items()}
    assert counts["/quad/pose"] == 12001
    for topic in ("/quad/rotor_speeds", "/quad/estimate/odometry", "/quad/estimate/disturbance", "/quad/reference",
                  "/quad/ground_truth/odometry", "/quad/ground_truth/disturbance"):
        assert counts[topic] == counts["/quad/pose"], topic


def test_an_independent_reader_decodes_every_topic():
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    seen = {}
    with open(next(SAMPLE.glob("*.mcap")), "rb") as f:
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            seen.setdefault(channel.topic, msg)
    assert set(seen) == set(bag_info(SAMPLE).topics)
    assert seen["/quad/rotor_speeds"].name == ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
    assert seen["/quad/estimate/odometry"].child_frame_id == "base_link"


def test_evaluation_of_the_sample_bag():
    result = evaluate_bags([SAMPLE])["schemes"]["gpebo"]
    assert 0 < result["ISE"]["z"] < 4.0  # the 2 m initial climb dominates
    assert result["observer"]["disturbance_changes"] == [pytest.approx(10.0)]
    assert all(t < 2.0 for t in result["observer"]["convergence_time"]["x"])


def test_cli_evaluate_prints_the_table(tmp_path):
    out = subprocess.run([sys.executable, "-m", "quad_sim.cli", "evaluate", str(SAMPLE), "--json",
                          str(tmp_path / "r.json")], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "CNFTSM+ARGPEBO" in out.stdout and (tmp_path / "r.json").exists()


@pytest.mark.integration
def test_replaying_the_sample_into_the_observer_node_reproduces_its_estimates(ros_env, tmp_path):
    """player (pose + rotor_speeds) -> observer_node -> a plain subscriber; compare with the bag."""
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    recorded = load_run(SAMPLE)
    env = ros_env.env
    observer = subprocess.Popen([sys.executable, "-m", "quad_gpebo_control.ros.observer_node", "--ros-args",
                                 "--params-file", str(ROOT / "config" / "paper.yaml"), "-r", "__ns:=/quad"],
                                env=env, cwd=ROOT)
    player = None
    received = {}
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=ros_env.domain_id)
    try:
        node = rclpy.create_node("replay_check", context=context)
        def on_odometry(data: bytes) -> None:
            stamp, _pose, velocity = codec.ODOMETRY.decode(data, 1)
            received[stamp] = velocity

        node.create_subscription(Odometry, "/quad/estimate/odometry", on_odometry,
                                 QoSProfile(depth=20000, reliability=ReliabilityPolicy.RELIABLE), raw=True)
        executor = rclpy.executors.SingleThreadedExecutor(context=context)
        executor.add_node(node)
        deadline = time.monotonic() + 20
        while node.count_publishers("/quad/estimate/odometry") < 1 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        player = subprocess.Popen([sys.executable, "-m", "quad_gpebo_control.bag.player_node", "--ros-args",
                                   "-p", f"bag_path:={SAMPLE}", "-p", "rate:=1.0",
                                   "-p", "topics:=['/quad/pose', '/quad/rotor_speeds']",
                                   "-p", "wait_for_subscribers:=true"], env=env, cwd=ROOT)
        deadline = time.monotonic() + 40
        while player.poll() is None and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + 2
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
    finally:
        for p in (player, observer):
            if p is not None and p.poll() is None:
                p.terminate()
                p.wait(timeout=10)
        rclpy.try_shutdown(context=context)
    start = int(round(recorded.t[0] * 1e9))
    index = {start + int(round(t * 1e9)): i for i, t in enumerate(recorded.t)}
    common = [s for s in received if s in index]
    assert len(common) > 0.95 * len(recorded.t)
    replayed = np.array([received[s] for s in common])
    original = recorded.velocity_hat[[index[s] for s in common], 0]
    same = np.isclose(replayed, original, rtol=1e-12, atol=1e-12).all(axis=1)
    print(f"replay: {same.mean():.4f} of {len(same)} estimates equal; first differing steps "
          f"{[common[i] // 1000000 for i in np.nonzero(~same)[0][:10]]}")
    assert np.allclose(replayed, original, rtol=1e-12, atol=1e-12)
