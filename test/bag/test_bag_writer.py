"""BagWriter + reader: every contract type round-trips through MCAP and sqlite3 bags.

Messages are real rclpy messages serialised with ``rclpy.serialization``; the bags
are read back with rosbags (``open_bag``) and, for MCAP, with the independent
``mcap`` + ``mcap-ros2-support`` decoder. Also: metadata version 9, offered QoS,
type hashes equal to rclpy's, no overwrite, data kept on exceptions / signals,
flushing.
"""

from __future__ import annotations

import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_gpebo_control.bag import BagWriter, bag_info, open_bag, repair_bag
from quad_gpebo_control.bag.qos import default_offered_qos
from quad_gpebo_control.errors import BagError
from quad_gpebo_control.ros import topics

REPO = Path(__file__).resolve().parents[2]
NS = "/quad"
STORAGES = ["mcap", "sqlite3"]


def _abs(name: str) -> str:
    return name if name.startswith("/") else f"{NS}/{name}"


def _stamp(msg, k: int) -> int:
    msg.header.stamp.sec = 100 + k
    msg.header.stamp.nanosec = 250_000_000
    return (100 + k) * 1_000_000_000 + 250_000_000


def _rclpy_messages(k: int):
    """One rclpy message per contract topic, with values depending on k. -> {topic: (t_ns, msg)}"""
    from builtin_interfaces.msg import Duration
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from geometry_msgs.msg import AccelStamped, PoseStamped, Transform, Twist, WrenchStamped
    from nav_msgs.msg import Odometry
    from rosgraph_msgs.msg import Clock
    from sensor_msgs.msg import JointState
    from trajectory_msgs.msg import (
        MultiDOFJointTrajectory,
        MultiDOFJointTrajectoryPoint,
    )

    out = {}
    c = Clock()
    c.clock.sec, c.clock.nanosec = 100 + k, 250_000_000
    out[topics.CLOCK.name] = ((100 + k) * 10**9 + 250_000_000, c)

    p = PoseStamped()
    t = _stamp(p, k)
    p.header.frame_id = topics.WORLD_FRAME
    p.pose.position.x, p.pose.position.y, p.pose.position.z = 1.0 + k, -2.0, 3.5
    p.pose.orientation.z, p.pose.orientation.w = math.sin(0.1 * k), math.cos(0.1 * k)
    out[topics.POSE.name] = (t, p)

    for topic in (topics.ROTOR_SPEEDS, topics.ROTOR_SPEEDS_MEASURED):
        j = JointState()
        t = _stamp(j, k)
        j.name = list(topics.ROTOR_NAMES)
        j.velocity = [400.0 + k, -401.0, 402.0, -403.0]
        out[topic.name] = (t, j)

    for topic in (topics.ESTIMATE_ODOMETRY, topics.GROUND_TRUTH_ODOMETRY):
        o = Odometry()
        t = _stamp(o, k)
        o.header.frame_id = topics.WORLD_FRAME
        o.child_frame_id = topics.BODY_FRAME
        o.pose.pose.position.x = 10.0 + k
        o.pose.pose.orientation.w = 1.0
        o.pose.covariance = [float(i) for i in range(36)]
        o.twist.twist.linear.y = -0.5 * k
        o.twist.twist.angular.z = 0.25
        out[topic.name] = (t, o)

    for topic in (topics.ESTIMATE_DISTURBANCE, topics.GROUND_TRUTH_DISTURBANCE):
        a = AccelStamped()
        t = _stamp(a, k)
        a.header.frame_id = topics.WORLD_FRAME
        a.accel.linear.x, a.accel.linear.z = 0.1 * k, -9.81
        a.accel.angular.y = 0.02
        out[topic.name] = (t, a)

    r = MultiDOFJointTrajectory()
    t = _stamp(r, k)
    r.header.frame_id = topics.WORLD_FRAME
    r.joint_names = [topics.BODY_FRAME]
    pt = MultiDOFJointTrajectoryPoint()
    tf = Transform()
    tf.translation.x, tf.rotation.w = 5.0 + k, 1.0
    tw = Twist()
    tw.linear.x = 0.5
    pt.transforms, pt.velocities, pt.accelerations = [tf], [tw], [Twist()]
    pt.time_from_start = Duration(sec=k, nanosec=5)
    r.points = [pt]
    out[topics.REFERENCE.name] = (t, r)

    for topic in (topics.WRENCH_DEMANDED, topics.WRENCH_ACHIEVED):
        w = WrenchStamped()
        t = _stamp(w, k)
        w.header.frame_id = topics.BODY_FRAME
        w.wrench.force.z, w.wrench.torque.x, w.wrench.torque.z = 19.6 + k, 0.5, -0.25
        out[topic.name] = (t, w)

    d = DiagnosticArray()
    t = _stamp(d, k)
    s = DiagnosticStatus(level=DiagnosticStatus.WARN, name="observer", message=f"k={k}",
                         hardware_id="sim")
    s.values = [KeyValue(key="rejected", value=str(k))]
    d.status = [s]
    out[topics.DIAGNOSTICS.name] = (t, d)
    assert set(out) == {t.name for t in topics.ALL_TOPICS}
    return out


def _check(name: str, msg, k: int) -> None:
    """Field values of a decoded message (rosbags, rclpy or mcap_ros2: same attribute names)."""
    if name == topics.CLOCK.name:
        assert (msg.clock.sec, msg.clock.nanosec) == (100 + k, 250_000_000)
        return
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (100 + k, 250_000_000)
    if name == topics.POSE.name:
        assert msg.header.frame_id == "world"
        assert (msg.pose.position.x, msg.pose.position.y, msg.pose.position.z) == (1.0 + k, -2.0, 3.5)
        assert msg.pose.orientation.w == pytest.approx(math.cos(0.1 * k), abs=0)
    elif name in (topics.ROTOR_SPEEDS.name, topics.ROTOR_SPEEDS_MEASURED.name):
        assert list(msg.name) == list(topics.ROTOR_NAMES)
        assert list(msg.velocity) == [400.0 + k, -401.0, 402.0, -403.0]
        assert len(msg.position) == 0
    elif name in (topics.ESTIMATE_ODOMETRY.name, topics.GROUND_TRUTH_ODOMETRY.name):
        assert msg.child_frame_id == "base_link"
        assert msg.pose.pose.position.x == 10.0 + k
        assert list(msg.pose.covariance) == [float(i) for i in range(36)]
        assert msg.twist.twist.linear.y == -0.5 * k and msg.twist.twist.angular.z == 0.25
    elif name in (topics.ESTIMATE_DISTURBANCE.name, topics.GROUND_TRUTH_DISTURBANCE.name):
        assert (msg.accel.linear.x, msg.accel.linear.z, msg.accel.angular.y) == (0.1 * k, -9.81, 0.02)
    elif name == topics.REFERENCE.name:
        assert list(msg.joint_names) == ["base_link"]
        (pt,) = msg.points
        assert pt.transforms[0].translation.x == 5.0 + k and pt.transforms[0].rotation.w == 1.0
        assert pt.velocities[0].linear.x == 0.5
        assert (pt.time_from_start.sec, pt.time_from_start.nanosec) == (k, 5)
    elif name in (topics.WRENCH_DEMANDED.name, topics.WRENCH_ACHIEVED.name):
        assert msg.header.frame_id == "base_link"
        assert (msg.wrench.force.z, msg.wrench.torque.x, msg.wrench.torque.z) == (19.6 + k, 0.5, -0.25)
    elif name == topics.DIAGNOSTICS.name:
        (s,) = msg.status
        level = s.level if isinstance(s.level, int) else ord(s.level)
        assert level == 1 and s.name == "observer" and s.message == f"k={k}"
        assert (s.values[0].key, s.values[0].value) == ("rejected", str(k))
    else:  # pragma: no cover
        raise AssertionError(name)


N = 3  # messages per topic


def _reliable_transient():
    return default_offered_qos(depth=1, transient_local=True)


def _write_contract_bag(path: Path, storage: str) -> dict[str, str]:
    from rclpy.serialization import serialize_message

    types = {_abs(t.name): t.type for t in topics.ALL_TOPICS}
    with BagWriter(path, storage=storage) as bag:
        for name, msgtype in types.items():
            qos = [_reliable_transient()] if name == "/clock" else [default_offered_qos(depth=10)]
            bag.add_topic(name, msgtype, qos)
        for k in range(N):
            for rel, (t_ns, msg) in _rclpy_messages(k).items():
                bag.write(_abs(rel), t_ns, serialize_message(msg))
    return types


def _rclpy_type_hash(msgtype: str) -> str:
    """The RIHS01 hash rosidl generated for rclpy (share/<pkg>/msg/<Type>.json)."""
    import json

    pkg, _, name = msgtype.split("/")
    data = json.loads((Path(sys.prefix) / "share" / pkg / "msg" / f"{name}.json").read_text())
    return next(h["hash_string"] for h in data["type_hashes"] if h["type_name"] == msgtype)


@pytest.mark.parametrize("storage", STORAGES)
def test_contract_roundtrip_rosbags(tmp_path, storage):
    from ruamel.yaml import YAML

    path = tmp_path / "bag"
    types = _write_contract_bag(path, storage)
    meta = YAML(typ="safe").load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9
    assert meta["storage_identifier"] == storage
    by_name = {t["topic_metadata"]["name"]: t for t in meta["topics_with_message_count"]}
    assert set(by_name) == set(types)
    for name, entry in by_name.items():
        tm = entry["topic_metadata"]
        assert entry["message_count"] == N
        assert tm["type"] == types[name]
        assert tm["type_description_hash"] == _rclpy_type_hash(types[name])
        (qos,) = tm["offered_qos_profiles"]
        assert qos["reliability"] == "reliable"
        assert qos["durability"] == ("transient_local" if name == "/clock" else "volatile")
        assert qos["depth"] == (1 if name == "/clock" else 10)

    info = bag_info(path)
    assert info.version == 9 and info.message_count == N * len(types)
    assert info.start_ns == 100 * 10**9 + 250_000_000
    assert info.duration_s == pytest.approx(N - 1)
    assert "Topic information" in str(info)
    with open_bag(path) as bag:
        assert bag.topics["/clock"].offered_qos[0].durability.name == "TRANSIENT_LOCAL"
        stamps = [m.t_ns for m in bag.messages()]
        assert stamps == sorted(stamps)
        for name in types:
            rel = name if name == "/clock" else name[len(NS) + 1:]
            got = list(bag.topic_messages(name))
            assert len(got) == N
            for k, (_t, msg) in enumerate(got):
                _check(rel, msg, k)
        raw = list(bag.messages([f"{NS}/pose"], raw=True))
        assert all(isinstance(m.msg, bytes) for m in raw)
        with pytest.raises(BagError, match="no topic"):
            list(bag.messages(["/nope"]))


def test_contract_roundtrip_mcap_library(tmp_path):
    """The independent mcap reader decodes every topic of our MCAP bag."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / "bag"
    types = _write_contract_bag(path, "mcap")
    seen: dict[str, list] = {n: [] for n in types}
    with open(path / "bag.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for ch in summary.channels.values():
            assert "offered_qos_profiles" in ch.metadata
            assert summary.schemas[ch.schema_id].name == types[ch.topic]
        for _schema, channel, message, decoded in reader.iter_decoded_messages():
            seen[channel.topic].append((message.log_time, decoded))
    for name, got in seen.items():
        rel = name if name == "/clock" else name[len(NS) + 1:]
        assert len(got) == N, name
        for k, (_t, msg) in enumerate(got):
            _check(rel, msg, k)


@pytest.mark.integration
def test_type_hashes_equal_rclpy_graph(tmp_path):
    """The hashes in the bag equal what rclpy publishers announce on the graph."""
    import rclpy

    from quad_gpebo_control.bag.recorder_node import message_class

    path = tmp_path / "bag"
    types = _write_contract_bag(path, "mcap")
    info = bag_info(path)
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = rclpy.create_node("bag_hash_check", context=ctx)
        for name, msgtype in types.items():
            node.create_publisher(message_class(msgtype), name, 10)
        for name in types:
            (pub,) = node.get_publishers_info_by_topic(name)
            assert str(pub.topic_type_hash) == info.topics[name].type_hash, name
        node.destroy_node()
    finally:
        rclpy.shutdown(context=ctx)


def test_stamp_reader_reads_every_contract_type():
    """The recorder's header-time source (codec.stamp_reader): the stamp straight from rclpy's CDR bytes."""
    from rclpy.serialization import serialize_message

    from quad_gpebo_control.bag.writer import jazzy_typestore
    from quad_gpebo_control.ros.codec import stamp_reader

    for rel, (t_ns, msg) in _rclpy_messages(7).items():
        msgtype = next(t.type for t in topics.ALL_TOPICS if t.name == rel)
        stamp_of = stamp_reader(msgtype, jazzy_typestore())
        assert stamp_of is not None, msgtype
        assert stamp_of(serialize_message(msg)) == t_ns
    assert stamp_reader("std_msgs/msg/String", jazzy_typestore()) is None
    assert stamp_reader("nope_msgs/msg/Nope", jazzy_typestore()) is None


def test_refuses_to_overwrite(tmp_path):
    path = tmp_path / "bag"
    path.mkdir()
    with pytest.raises(BagError, match="exists already"):
        BagWriter(path).open()
    assert list(path.iterdir()) == []
    with pytest.raises(BagError, match="storage"):
        BagWriter(tmp_path / "b2", storage="rosbag1")


@pytest.mark.parametrize("storage", STORAGES)
def test_exception_inside_with_keeps_data(tmp_path, storage):
    path = tmp_path / "bag"
    with pytest.raises(RuntimeError, match="boom"), BagWriter(path, storage=storage) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for i in range(10):
            bag.write("/clock", i, _clock_cdr(i))
        raise RuntimeError("boom")
    info = bag_info(path)
    assert info.topics["/clock"].count == 10


def test_write_errors(tmp_path):
    with BagWriter(tmp_path / "bag") as bag:
        with pytest.raises(BagError, match="not added"):
            bag.write("/clock", 0, b"")
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        assert bag.add_topic("/clock", "rosgraph_msgs/msg/Clock") is not None  # same type: no-op
        with pytest.raises(BagError, match="already added"):
            bag.add_topic("/clock", "std_msgs/msg/String")
        with pytest.raises(BagError, match="unknown message type"):
            bag.add_topic("/x", "nope_msgs/msg/Nope")
    with pytest.raises(BagError, match="not open"):
        bag.write("/clock", 0, _clock_cdr(0))


def _clock_cdr(i: int) -> bytes:
    from quad_gpebo_control.bag.writer import jazzy_typestore

    ts = jazzy_typestore()
    c = ts.types["rosgraph_msgs/msg/Clock"](clock=ts.types["builtin_interfaces/msg/Time"](
        sec=i // 1000, nanosec=(i % 1000) * 1_000_000))
    return bytes(ts.serialize_cdr(c, "rosgraph_msgs/msg/Clock"))


@pytest.mark.parametrize("storage", STORAGES)
def test_flush_puts_data_on_disk(tmp_path, storage):
    """After flush() a copy of the open bag (what a SIGKILL leaves) repairs to every message."""
    path = tmp_path / "bag"
    bag = BagWriter(path, storage=storage, flush_interval=None)
    bag.open()
    bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    for i in range(500):
        bag.write("/clock", i * 1_000_000, _clock_cdr(i))
    bag.flush()
    for i in range(500, 520):  # not flushed: lost in the copy
        bag.write("/clock", i * 1_000_000, _clock_cdr(i))
    copy = tmp_path / "copy"
    shutil.copytree(path, copy)
    for f in copy.iterdir():  # rosbags names the file after the directory
        f.rename(copy / f.name.replace("bag.", "copy.", 1))
    bag.close()
    report = repair_bag(copy)
    assert report.status == "repaired"
    assert report.topics == {"/clock": 500}
    assert bag_info(copy).topics["/clock"].count == 500
    assert bag_info(path).topics["/clock"].count == 520


def test_flush_interval_triggers_flush(tmp_path, monkeypatch):
    """The writer's clock is replaced by one the test advances: no race with how long open() takes.

    (With the real clock the test failed when run alone: open() plus loading the typestore, 84 ms,
    outlasted the 0.05 s interval, so the first write already flushed.)
    """
    import types

    from quad_gpebo_control.bag import writer as writer_module

    now = [1000.0]
    monkeypatch.setattr(writer_module, "time", types.SimpleNamespace(monotonic=lambda: now[0]))
    payload = [_clock_cdr(i) for i in range(4)]
    with BagWriter(tmp_path / "bag", flush_interval=0.5) as bag:  # binary-exact times: 0.25 + 0.25 == 0.5
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.write("/clock", 0, payload[0])
        now[0] += 0.25  # under the interval: no flush, by write() or the timer hook
        bag.write("/clock", 1, payload[1])
        assert bag.flushes == 0 and not bag.maybe_flush()
        now[0] += 0.25  # the interval has elapsed: the next write flushes
        bag.write("/clock", 2, payload[2])
        assert bag.flushes == 1
        assert not bag.maybe_flush()  # the flush restarted the interval
        now[0] += 0.5
        assert bag.maybe_flush() and bag.flushes == 2
        assert not bag.maybe_flush()
        bag.write("/clock", 3, payload[3])
        assert bag.flushes == 2
    assert bag_info(tmp_path / "bag").message_count == 4


# --------------------------------------------------------------------------- signals (child)
def _signal_child(path: str, storage: str) -> int:
    with BagWriter(path, storage=storage, handle_signals=True) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        i = 0
        while True:
            bag.write("/clock", i, _clock_cdr(i))
            i += 1
            if i == 200:
                print("writing", flush=True)
            if i % 50 == 0:
                time.sleep(0.001)


@pytest.mark.parametrize("storage", STORAGES)
@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_closes_bag(tmp_path, storage, sig):
    path = tmp_path / "bag"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, __file__, str(path), storage], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert proc.stdout.readline().strip() == "writing"
        time.sleep(0.3)
        proc.send_signal(sig)
        _out, err = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    if sig == signal.SIGTERM:
        assert proc.returncode == 128 + signal.SIGTERM, err
    else:
        assert "KeyboardInterrupt" in err
    info = bag_info(path)  # closed cleanly: metadata.yaml, index
    assert info.topics["/clock"].count >= 200


if __name__ == "__main__":
    sys.exit(_signal_child(sys.argv[1], sys.argv[2]))
