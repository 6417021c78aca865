"""Replay: the ROS-free schedule of ``play()`` and the player node into a subscriber process.

    python test/bag/test_bag_player.py subscribe --out got.json --expect N [--clock]
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_gpebo_control.bag import BagWriter, play
from quad_gpebo_control.errors import BagError

REPO = Path(__file__).resolve().parents[2]
POSE, ROTORS = "/quad/pose", "/quad/rotor_speeds"
T0 = 5_000_000_000  # bag start (sim time 5 s)


def _bag(path: Path, duration: float = 1.5) -> list[tuple[str, int, int]]:
    """pose at 100 Hz, rotor_speeds at 50 Hz offset by 5 ms, /clock at 100 Hz.

    Returns the (topic, t_ns, counter) of the pose/rotor messages in time order."""
    from geometry_msgs.msg import PoseStamped
    from rclpy.serialization import serialize_message
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    written = []
    with BagWriter(path) as bag:
        bag.add_topic(POSE, "geometry_msgs/msg/PoseStamped", [_graph_qos()])
        bag.add_topic(ROTORS, "sensor_msgs/msg/JointState")
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        n = int(duration * 100)
        for i in range(n):
            t = T0 + i * 10_000_000
            c = Clock()
            c.clock.sec, c.clock.nanosec = divmod(t, 1_000_000_000)
            bag.write("/clock", t, serialize_message(c))
            p = PoseStamped()
            p.header.stamp.sec, p.header.stamp.nanosec = divmod(t, 1_000_000_000)
            p.pose.position.x = float(i)
            bag.write(POSE, t, serialize_message(p))
            written.append((POSE, t, i))
            if i % 2 == 0:
                j = JointState()
                tj = t + 5_000_000
                j.header.stamp.sec, j.header.stamp.nanosec = divmod(tj, 1_000_000_000)
                j.name = ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
                j.velocity = [float(i), 1.0, 2.0, 3.0]
                bag.write(ROTORS, tj, serialize_message(j))
                written.append((ROTORS, tj, i))
    return sorted(written, key=lambda w: w[1])


def _graph_qos():
    """A profile as the recorder sees it on the graph: history unknown, depth 0, infinite durations."""
    from rclpy.duration import Infinite
    from rclpy.qos import (
        DurabilityPolicy,
        HistoryPolicy,
        LivelinessPolicy,
        QoSProfile,
        ReliabilityPolicy,
    )

    from quad_gpebo_control.bag.qos import qos_from_rclpy

    return qos_from_rclpy(QoSProfile(
        history=HistoryPolicy.UNKNOWN, depth=0, reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE, liveliness=LivelinessPolicy.AUTOMATIC,
        deadline=Infinite, lifespan=Infinite, liveliness_lease_duration=Infinite))


def test_qos_conversion():
    from rclpy.duration import Duration, Infinite
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
    from rosbags.interfaces import QosDurability, QosHistory, QosReliability, QosTime

    from quad_gpebo_control.bag.qos import (
        choose_playback_qos,
        qos_from_rclpy,
        qos_to_rclpy,
    )

    g = _graph_qos()
    assert g.history == QosHistory.UNKNOWN and g.depth == 0
    assert g.deadline == QosTime(9223372036, 854775807)
    play_qos = qos_to_rclpy(choose_playback_qos([g]))
    assert play_qos.history == HistoryPolicy.KEEP_LAST and play_qos.depth == 1000
    assert play_qos.reliability == ReliabilityPolicy.RELIABLE
    assert play_qos.deadline == Infinite and play_qos.lifespan == Infinite

    p = QoSProfile(depth=7, reliability=ReliabilityPolicy.BEST_EFFORT,
                   durability=DurabilityPolicy.TRANSIENT_LOCAL, deadline=Duration(seconds=1.5))
    q = qos_from_rclpy(p)
    assert (q.depth, q.reliability, q.durability) == (7, QosReliability.BEST_EFFORT,
                                                      QosDurability.TRANSIENT_LOCAL)
    back = qos_to_rclpy(q)
    assert back == p
    mixed = choose_playback_qos([g, q])
    assert mixed.reliability == QosReliability.BEST_EFFORT and mixed.durability == QosDurability.VOLATILE
    # the legacy (Foxy-era) spelling of "infinite" reads back as infinite
    legacy = q._replace(lifespan=QosTime(2147483647, 4294967295))
    assert qos_to_rclpy(legacy).lifespan == Infinite


# --------------------------------------------------------------------------- ROS-free schedule
class FakeTime:
    def __init__(self):
        self.now = 100.0

    def monotonic(self):
        return self.now

    def sleep(self, dt):
        assert dt > 0
        self.now += dt


@pytest.mark.parametrize("rate", [1.0, 2.0, 0.5])
def test_schedule_follows_bag_time(tmp_path, rate):
    written = _bag(tmp_path / "bag", duration=0.5)
    ft = FakeTime()
    log = []
    stats = play(tmp_path / "bag", lambda topic, data, t: log.append((topic, t, ft.now)),
                 rate=rate, topics=[POSE, ROTORS], monotonic=ft.monotonic, sleep=ft.sleep)
    assert [(w[0], w[1]) for w in written] == [(x[0], x[1]) for x in log]
    w0 = log[0][2]
    for _topic, t, wall in log:
        assert wall - w0 == pytest.approx((t - T0) / 1e9 / rate, abs=1e-6)
    assert stats.total == len(written) and stats.loops == 1 and not stats.stopped


def test_offset_filter_loop_clock(tmp_path):
    _bag(tmp_path / "bag", duration=0.5)
    ft = FakeTime()
    log, clock = [], []
    passes = {"n": 0}

    def publish(topic, data, t):
        assert isinstance(data, bytes)
        log.append((topic, t))

    def should_stop():
        return len(log) >= 3 * 30  # three passes of 30 pose messages (0.2 .. 0.49 s)

    stats = play(tmp_path / "bag", publish, start_offset=0.2, topics=[POSE, "/clock"], loop=True,
                 clock=clock.append, clock_period=0.05, should_stop=should_stop,
                 monotonic=ft.monotonic, sleep=ft.sleep)
    passes["n"] = stats.loops
    assert {t for t, _ in log} == {POSE}  # recorded /clock not replayed when clock= is given
    assert all(t >= T0 + 200_000_000 for _, t in log)
    assert stats.stopped and stats.loops >= 2 and stats.total == 90
    first_pass = clock[: clock.index(T0 + 490_000_000) + 1]
    assert first_pass == sorted(first_pass) and first_pass[0] == T0 + 200_000_000
    with pytest.raises(BagError, match="rate"):
        play(tmp_path / "bag", publish, rate=0)
    with pytest.raises(BagError, match="no topic"):
        play(tmp_path / "bag", publish, topics=["/nope"])


# --------------------------------------------------------------------------- subscriber (child)
def _subscriber(out: str, expect: int, with_clock: bool, timeout: float) -> int:
    from quad_gpebo_control.ros.dds import apply_dds_defaults

    apply_dds_defaults(os.environ)
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState

    rclpy.init()
    node = rclpy.create_node("bag_test_subscriber")
    got, clocks = [], []
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)

    def on_pose(m):
        got.append((POSE, int(m.pose.position.x), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                    time.monotonic()))

    def on_rotors(m):
        assert list(m.velocity[1:]) == [1.0, 2.0, 3.0]
        got.append((ROTORS, int(m.velocity[0]), m.header.stamp.sec * 10**9 + m.header.stamp.nanosec,
                    time.monotonic()))

    node.create_subscription(PoseStamped, POSE, on_pose, qos)
    node.create_subscription(JointState, ROTORS, on_rotors, qos)
    if with_clock:
        node.create_subscription(Clock, "/clock", lambda m: clocks.append(
            m.clock.sec * 10**9 + m.clock.nanosec), qos)
    print("subscribed", flush=True)
    deadline = time.monotonic() + timeout
    try:
        while len(got) < expect and time.monotonic() < deadline:
            rclpy.spin_once(node, timeout_sec=0.05)
        end = time.monotonic() + 0.2  # late extras (there should be none)
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.02)
    finally:
        Path(out).write_text(json.dumps({"got": got, "clock": clocks}))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


def _run_play(tmp_path, ros_env, written, rate: float, extra=()):
    from helpers.procs import stop_process  # here, not on top: this file also runs as a script
    out = tmp_path / "got.json"
    sub = subprocess.Popen(
        [sys.executable, __file__, "subscribe", "--out", str(out), "--expect", str(len(written)),
         *(["--clock"] if "publish_clock:=true" in extra else [])],
        env=ros_env.env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    player = None
    try:
        assert sub.stdout.readline().strip() == "subscribed"
        player = subprocess.Popen(
            [sys.executable, "-m", "quad_gpebo_control.bag.player_node", "--ros-args",
             "-p", f"bag_path:={tmp_path / 'bag'}", "-p", f"rate:={rate}",
             "-p", "wait_for_subscribers:=true", "-p", "delay:=0.3", *extra],
            env=ros_env.env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        player_out, _ = player.communicate(timeout=20)
        assert player.returncode == 0, player_out
        sub.communicate(timeout=15)
    finally:
        for p in (sub, player):
            if p is not None:
                stop_process(p)
    return json.loads(out.read_text()), player_out


def _player_stats(out: str) -> tuple[float, float, float]:
    """``(wall_s, max_late_s, started)`` from the player's ``played ...`` line."""
    import re

    m = re.search(r"played \d+ messages in ([\d.]+) s \(\d+ passes, max lateness ([\d.]+) ms, "
                  r"started at monotonic ([\d.]+) s\)", out)
    assert m, out
    return float(m[1]), float(m[2]) * 1e-3, float(m[3])


def _check_replay(written, got, rate, player_out):
    """What the player guarantees (player.py): per topic in order, none lost or repeated; none published
    before its due time ``w0 + (t - t0) / rate``; the schedule's length is bag span / rate plus the lateness
    the player measured. The interleaving of two topics at the subscriber is not guaranteed (one DDS writer
    and reader per topic): seen, pose 101 delivered before rotor_speeds 100 stamped 5 ms earlier."""
    for topic in (POSE, ROTORS):
        assert [(g[1], g[2]) for g in got if g[0] == topic] == [(w[2], w[1]) for w in written if w[0] == topic]
    assert len(got) == len(written)
    wall_s, max_late, w0 = _player_stats(player_out)
    t0 = written[0][1]
    # causality: received (subscriber's monotonic clock, the same clock on one machine) after it was due
    early = [(g[2] - t0) / 1e9 / rate - (g[3] - w0) for g in got]
    assert max(early) < 0.0, f"a message arrived {max(early) * 1e3:.3f} ms before it was due"
    bag_span = (written[-1][1] - t0) / 1e9
    late = [-e for e in early]
    print(f"rate {rate}: bag span {bag_span:.3f} s, player {wall_s:.3f} s (max lateness {max_late * 1e3:.1f} ms), "
          f"delivery after due: median {sorted(late)[len(late) // 2] * 1e3:.2f} ms, max {max(late) * 1e3:.2f} ms")
    # the player's own schedule: never shorter than span / rate, longer only by its measured lateness
    # (+ 0.1 s for the code after the last publish, a preempted process included)
    assert bag_span / rate <= wall_s <= bag_span / rate + max_late + 0.1, (wall_s, bag_span / rate, max_late)
    return wall_s, max_late


@pytest.mark.integration
def test_player_replays_in_order_with_timing(tmp_path, ros_env):
    written = _bag(tmp_path / "bag")
    result, out = _run_play(tmp_path, ros_env, written, 1.0, extra=["-p", "publish_clock:=true"])
    _check_replay(written, result["got"], 1.0, out)
    clock = result["clock"]
    assert clock == sorted(clock) and clock[0] >= T0 and clock[-1] == written[-1][1]
    assert len(clock) >= len(written) // 2
    assert "played" in out


@pytest.mark.integration
def test_player_rate_two_halves_duration(tmp_path, ros_env):
    written = _bag(tmp_path / "bag")
    result, out = _run_play(tmp_path, ros_env, written, 2.0, extra=["-p", f"topics:=[{POSE},{ROTORS}]"])
    wall_s, max_late = _check_replay(written, result["got"], 2.0, out)
    bag_span = (written[-1][1] - written[0][1]) / 1e9
    assert wall_s - max_late < 0.5 * bag_span + 0.1  # at rate 1 this would be >= bag_span


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("role", choices=["subscribe"])
    ap.add_argument("--out", required=True)
    ap.add_argument("--expect", type=int, required=True)
    ap.add_argument("--clock", action="store_true")
    ap.add_argument("--timeout", type=float, default=15.0)
    a = ap.parse_args(argv)
    return _subscriber(a.out, a.expect, a.clock, a.timeout)


if __name__ == "__main__":
    sys.exit(main())
