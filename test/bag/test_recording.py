"""The recorder's bookkeeping (bag/recording.py) without ROS: stamps, acks, the gate, the drain, the figures."""

from __future__ import annotations

import subprocess
import sys
from datetime import UTC, datetime

import pytest

from quad_gpebo_control.bag.recording import DRAIN_QUIET, GATE_SETTLE, Drain, Gate, Recording, Stamps, StepAcks, \
    WriteStats, default_bag_path, topic_names
from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.ros import topics


def test_header_stamps_keep_one_time_base():
    s = Stamps()
    assert s.of(-1) == 0  # an unstamped message before any stamp
    assert s.of(0) == 0 and s.of(5_000_000) == 5_000_000  # 0 is step 0 of sim time, not "no stamp"
    assert s.of(-1) == 5_000_000  # unstamped (or diagnostics): the latest stamp seen on any topic
    assert s.of(3_000_000) == 3_000_000 and s.of(-1) == 3_000_000  # the latest, not the largest


def test_the_ack_is_the_newest_step_every_per_step_topic_has_written():
    acks = StepAcks(["/quad/pose", "/quad/rotor_speeds"])
    assert acks.written("/quad/pose", 0) is None  # rotor_speeds of step 0 not written yet
    assert acks.written("/quad/rotor_speeds", 0) == 0
    assert acks.written("/quad/rotor_speeds", 0) is None  # a repeat: no new ack
    assert acks.written("/quad/pose", 2) is None and acks.written("/quad/rotor_speeds", 1) == 1
    assert acks.written("/quad/rotor_speeds", 3) == 2 and acks.acked == 2


def test_the_gate_opens_after_every_publisher_matched_and_settled_or_on_timeout():
    g = Gate(now=0.0, timeout=10.0)
    assert g.check(["/quad/pose"], 1.0) is None
    assert g.check([], 2.0) is None  # matched: wait GATE_SETTLE for the writers' side
    assert g.check([], 2.0 + GATE_SETTLE / 2) is None
    assert g.check([], 2.0 + GATE_SETTLE) == "open"
    assert Gate(now=0.0, timeout=10.0).check(["/quad/pose"], 10.5) == "timeout"


def test_the_drain_ends_when_quiet_or_at_its_deadline():
    d = Drain(now=0.0, timeout=0.5, received=10)
    assert d.more(0.0, 10) and d.more(DRAIN_QUIET / 2, 11)  # a message arrived: quiet from now
    assert d.more(DRAIN_QUIET, 11) and not d.more(DRAIN_QUIET * 1.5 + 1e-9, 11)
    busy = Drain(now=0.0, timeout=0.5, received=0)
    assert all(busy.more(t / 100, t) for t in range(1, 50)) and not busy.more(0.5, 99)
    assert not Drain(now=0.0, timeout=0.0, received=0).more(0.0, 0)  # drain_timeout 0: no drain


def test_write_figures_and_their_log_lines():
    w = WriteStats()
    assert w.lines("b", {"/a": 0}, 0) == ["bag b closed: 0 messages", "  /a: 0"]
    w.add(2e-6, 100)
    w.add(4e-6, 300)
    lines = w.lines("b", {"/b": 1, "/a": 1}, 3)
    assert lines[:3] == ["bag b closed: 2 messages", "  /a: 1", "  /b: 1"]
    assert lines[3] == "  write(): 3.0 us/msg mean (333333 msg/s), max 0.00 ms, 200 B/msg payload, 3 flushes"


class _Writer:
    def __init__(self):
        self.rows = []

    def write(self, name, t, data):
        self.rows.append((name, t, data))


def test_each_message_is_added_stamped_written_and_acked():
    writer, added, acked = _Writer(), [], []
    rec = Recording(writer, StepAcks(["/q/pose"]), added.append, acked.append)
    rec.pending.update({"/q/pose": "geometry_msgs/msg/PoseStamped", "/q/diagnostics": "x"})
    pose = rec.callback("/q/pose", stamp_of=lambda data: int(data[:1].hex(), 16) * 1000)
    diag = rec.callback("/q/diagnostics", stamp_of=None)
    pose(b"\x07pose")
    rec.pending.pop("/q/pose")  # (the node's add_topic does this)
    pose(b"\x07pose")
    diag(b"diag")
    assert added == ["/q/pose", "/q/diagnostics"]
    assert writer.rows == [("/q/pose", 7000, b"\x07pose"), ("/q/pose", 7000, b"\x07pose"),
                           ("/q/diagnostics", 7000, b"diag")]  # unstamped: the latest stamp
    assert acked == [7000]  # once per advance
    assert rec.stats.received == 3 and rec.stats.bytes == 5 + 5 + 4
    receive = rec.callback("/q/other", now_ns=lambda: 42)
    receive(b"x")
    assert writer.rows[-1] == ("/q/other", 42, b"x")


def test_topic_names_and_default_bag_path(tmp_path):
    assert topic_names(("",)) == [t.name for t in topics.ALL_TOPICS]
    assert topic_names(("pose",)) == ["pose"]
    with pytest.raises(ConfigError, match="'topics': not in the topic contract: nope"):
        topic_names(("pose", "nope"))
    now = datetime(2026, 1, 2, 3, 4, 5, tzinfo=UTC)
    first = default_bag_path(tmp_path, "gpebo", now)
    assert first.name == "gpebo-20260102T030405Z"
    first.mkdir()
    assert default_bag_path(tmp_path, "gpebo", now).name == "gpebo-20260102T030405Z-1"


def test_no_rclpy_needed():
    code = "import sys, quad_gpebo_control.bag.recording; sys.exit('rclpy' in sys.modules)"
    assert subprocess.run([sys.executable, "-c", code], timeout=60).returncode == 0
