"""The recorder node as a real process: what reaches the bag when it is stopped or killed.

A publisher process (this file run as a script) publishes a counter on
``pose`` and ``rotor_speeds`` at ~500 Hz each; after ~3 s the recorder gets
SIGINT, SIGTERM or SIGKILL. The bag is read back (``repair_bag`` first after
SIGKILL) and compared with what the publisher had sent before the signal.

    python test/bag/test_bag_recorder.py publish --out sent.json --rate 500 --duration 6
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_gpebo_control.ros import shm

REPO = Path(__file__).resolve().parents[2]
NS = "/quad"
TOPICS = {"pose": "geometry_msgs/msg/PoseStamped", "rotor_speeds": "sensor_msgs/msg/JointState"}
RATE = 500.0
SIGNAL_AFTER = 1500  # messages per topic published before the recorder gets its signal (3 s at RATE)


# ----------------------------------------------------------------------------- child process
def _publisher(out: str, rate: float, duration: float, wait: float) -> int:
    """Publish counter i on both topics (stamp = i * period, value = i); log send times."""
    from quad_gpebo_control.ros.dds import apply_dds_defaults

    apply_dds_defaults(os.environ)
    import rclpy
    from geometry_msgs.msg import PoseStamped
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    stop = {"flag": False}
    signal.signal(signal.SIGTERM, lambda *_: stop.update(flag=True))
    rclpy.init()
    node = rclpy.create_node("bag_test_publisher", namespace=NS)
    qos = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    pose_pub = node.create_publisher(PoseStamped, "pose", qos)
    rotor_pub = node.create_publisher(JointState, "rotor_speeds", qos)
    deadline = time.monotonic() + wait
    while (pose_pub.get_subscription_count() < 1 or rotor_pub.get_subscription_count() < 1):
        if time.monotonic() > deadline:
            print("no subscriber", flush=True)
            return 2
        time.sleep(0.02)
    time.sleep(0.2)  # let the reliable readers settle
    print("publishing", flush=True)
    period = 1.0 / rate
    sent = []  # (i, wall ns after both publish() calls returned)
    t_start = time.monotonic()
    i = 0
    try:
        while not stop["flag"] and time.monotonic() - t_start < duration:
            i += 1
            sec, nsec = divmod(i * int(period * 1e9), 1_000_000_000)
            p = PoseStamped()
            p.header.stamp.sec, p.header.stamp.nanosec = sec, nsec
            p.header.frame_id = "world"
            p.pose.position.x = float(i)
            p.pose.orientation.w = 1.0
            j = JointState()
            j.header.stamp.sec, j.header.stamp.nanosec = sec, nsec
            j.name = ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
            j.velocity = [float(i), 0.0, 0.0, -float(i)]
            t_before = time.time_ns()
            pose_pub.publish(p)
            rotor_pub.publish(j)
            sent.append((i, t_before))
            if i % 250 == 0:
                print(f"sent {i}", flush=True)  # progress: the test signals the recorder on a count, not a clock
            delay = t_start + i * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
    finally:
        Path(out).write_text(json.dumps(sent))
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


# ----------------------------------------------------------------------------- helpers
def _wait_line(proc: subprocess.Popen, needle: str, timeout: float) -> str:
    """Read proc's stdout lines until one contains needle (stdout must be a pipe)."""
    import selectors

    sel = selectors.DefaultSelector()
    sel.register(proc.stdout, selectors.EVENT_READ)
    deadline = time.monotonic() + timeout
    seen = []
    while time.monotonic() < deadline:
        if not sel.select(timeout=max(0.0, deadline - time.monotonic())):
            break
        line = proc.stdout.readline()
        if not line:
            break
        seen.append(line)
        if needle in line:
            return line
    raise AssertionError(f"{needle!r} not seen within {timeout} s; got: {''.join(seen)[-2000:]}")


def _start_recorder(env, bag: Path | None, storage: str, extra=()):
    cmd = [sys.executable, "-m", "quad_gpebo_control.bag.recorder_node", "--ros-args",
           "-r", f"__ns:={NS}", "-p", f"storage:={storage}", "-p", "flush_interval:=0.5", *extra]
    if bag is not None:
        cmd += ["-p", f"bag_path:={bag}"]
    return subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _start_publisher(env, out: Path, duration: float):
    cmd = [sys.executable, str(Path(__file__).resolve()), "publish", "--out", str(out),
           "--rate", str(RATE), "--duration", str(duration)]
    return subprocess.Popen(cmd, env=env, cwd=REPO, stdout=subprocess.PIPE,
                            stderr=subprocess.STDOUT, text=True)


def _recorded_counters(bag: Path) -> dict[str, list[int]]:
    from quad_gpebo_control.bag.reader import open_bag

    out = {}
    with open_bag(bag) as b:
        for rel, msgtype in TOPICS.items():
            name = f"{NS}/{rel}"
            assert b.topics[name].type == msgtype
            values = []
            for t_ns, msg in b.topic_messages(name):
                i = int(msg.pose.position.x) if rel == "pose" else int(msg.velocity[0])
                assert t_ns == i * int(1e9 / RATE)  # header stamp used as bag time
                values.append(i)
            out[name] = values
    return out




# ----------------------------------------------------------------------------- tests
@pytest.mark.integration
@pytest.mark.slow
@pytest.mark.parametrize(("storage", "sig", "executor"), [
    ("mcap", "SIGINT", "events"), ("sqlite3", "SIGINT", "events"),
    ("mcap", "SIGTERM", "events"), ("sqlite3", "SIGTERM", "events"),
    ("mcap", "SIGKILL", "events"), ("sqlite3", "SIGKILL", "events"),
    ("mcap", "SIGTERM", "single"),
])
def test_recorder_durability(tmp_path, ros_env, storage, sig, executor):
    from helpers.procs import stop_process  # here, not on top: this file also runs as a script
    from rosbags.interfaces import QosReliability

    from quad_gpebo_control.bag.reader import bag_info
    from quad_gpebo_control.bag.repair import repair_bag

    bag = tmp_path / "bag"
    sent_file = tmp_path / "sent.json"
    rec = _start_recorder(ros_env.env, bag, storage, extra=["-p", f"executor:={executor}"])
    pub = None
    try:
        _wait_line(rec, "recording to", 10)
        pub = _start_publisher(ros_env.env, sent_file, duration=60.0)  # stopped by SIGTERM below
        _wait_line(pub, "publishing", 10)
        _wait_line(pub, f"sent {SIGNAL_AFTER}", 60)  # however slowly the publisher runs on a loaded machine
        t_signal = time.time_ns()
        owned = shm.owned_segments(rec.pid) if sig == "SIGKILL" else set()
        rec.send_signal(getattr(signal, sig))
        rec_out, _ = rec.communicate(timeout=10)
        shm.remove_orphaned(owned)  # a killed process cannot remove its shared memory: do it for it
        ros_env.killed.update(owned)  # and again at the end (the publisher re-creates the recorder's port)
        pub.send_signal(signal.SIGTERM)  # stops publishing, writes what it sent
        pub.communicate(timeout=15)
    finally:
        for p in (rec, pub):
            if p is not None:
                stop_process(p)

    sent = json.loads(sent_file.read_text())
    before = {i for i, t in sent if t < t_signal}
    assert len(before) >= SIGNAL_AFTER

    if sig == "SIGKILL":
        assert rec.returncode == -signal.SIGKILL
        report = repair_bag(bag)
        assert report.status == "repaired"
        assert report.original is not None and report.original.exists()
    else:
        assert rec.returncode == 0, rec_out
        assert "closed" in rec_out
        print(rec_out[rec_out.index("write():"):].splitlines()[0])

    info = bag_info(bag)
    for rel in TOPICS:  # the publishers' offered QoS, as discovered on the graph
        (qos,) = info.topics[f"{NS}/{rel}"].offered_qos
        assert qos.reliability == QosReliability.RELIABLE
    recorded = _recorded_counters(bag)
    lost = {}
    for name, values in recorded.items():
        assert values == sorted(values)
        assert len(values) == len(set(values))
        missing = sorted(before - set(values))
        lost[name] = len(missing)
        if missing:
            print(name, "missing", missing[:3], "...", missing[-3:], "recorded", values[:2], values[-2:])
    print(f"{storage} {sig} {executor}: sent before signal {len(before)}/topic, lost {lost}, "
          f"recorded {({k: len(v) for k, v in recorded.items()})}")
    if sig == "SIGKILL":
        # flush_interval 0.5 s: at most ~0.5 s (+ scheduling) of data; allow 1 s
        assert all(n <= RATE * 1.0 for n in lost.values()), lost
    else:
        assert all(n <= 5 for n in lost.values()), lost


@pytest.mark.integration
def test_recorder_default_path_and_counts(tmp_path, ros_env):
    """Default naming bags/<scheme>-<UTC>/, all contract topics listed, counts logged."""
    from helpers.procs import stop_process  # here, not on top: this file also runs as a script
    import re

    from quad_gpebo_control.bag.reader import bag_info
    from quad_gpebo_control.ros import topics

    rec = _start_recorder(ros_env.env, None, "mcap",
                          extra=["-p", f"output_dir:={tmp_path / 'bags'}", "-p", "scheme:=gpebo"])
    try:
        line = _wait_line(rec, "recording to", 10)
        time.sleep(0.3)
        rec.send_signal(signal.SIGINT)
        out, _ = rec.communicate(timeout=10)
    finally:
        stop_process(rec)
    assert rec.returncode == 0, out
    m = re.search(r"recording to (\S+)", line)
    path = Path(m.group(1))
    assert path.parent == tmp_path / "bags"
    assert re.fullmatch(r"gpebo-\d{8}T\d{6}Z", path.name)
    info = bag_info(path)
    expected = {t.name if t.name.startswith("/") else f"{NS}/{t.name}" for t in topics.ALL_TOPICS}
    assert set(info.topics) == expected
    assert info.message_count == 0
    assert "closed: 0 messages" in out


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser()
    ap.add_argument("role", choices=["publish"])
    ap.add_argument("--out", required=True)
    ap.add_argument("--rate", type=float, default=RATE)
    ap.add_argument("--duration", type=float, default=5.0)
    ap.add_argument("--wait", type=float, default=10.0)
    a = ap.parse_args(argv)
    return _publisher(a.out, a.rate, a.duration, a.wait)


if __name__ == "__main__":
    sys.exit(main())
