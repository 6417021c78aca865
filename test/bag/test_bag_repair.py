"""repair_bag: rebuilding bags left behind by a killed writer (no DDS involved)."""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from quad_gpebo_control.bag import BagWriter, bag_info, open_bag, repair_bag
from quad_gpebo_control.bag.writer import jazzy_typestore
from quad_gpebo_control.errors import BagError

REPO = Path(__file__).resolve().parents[2]
STORAGES = ["mcap", "sqlite3"]


def _clock_cdr(i: int) -> bytes:
    ts = jazzy_typestore()
    c = ts.types["rosgraph_msgs/msg/Clock"](clock=ts.types["builtin_interfaces/msg/Time"](
        sec=i // 1000, nanosec=(i % 1000) * 1_000_000))
    return bytes(ts.serialize_cdr(c, "rosgraph_msgs/msg/Clock"))


def _values(path: Path) -> list[int]:
    with open_bag(path) as bag:
        return [m.msg.clock.sec * 1000 + m.msg.clock.nanosec // 1_000_000 for m in bag.messages()]


# --------------------------------------------------------------------------- child: write until killed
def _writer_child(path: str, storage: str, flush_interval: float) -> int:
    with BagWriter(path, storage=storage, flush_interval=flush_interval) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        t0 = time.monotonic()
        i = 0
        while True:
            bag.write("/clock", i * 1_000_000, _clock_cdr(i))
            # unbuffered: the parent sees exactly what was written, and after which message each flush
            # (inside write(), after the message) put everything so far on disk
            os.write(1, f"{i} {bag.flushes}\n".encode())
            i += 1
            delay = t0 + i * 0.001 - time.monotonic()  # ~1 kHz
            if delay > 0:
                time.sleep(delay)


def _first_with(lines, flushes: int) -> int:
    """The first message after which the writer had made ``flushes`` flushes (inf if none yet)."""
    for line in lines:
        i, f = map(int, line.split())
        if f >= flushes:
            return i
    return 10**12


@pytest.mark.parametrize("storage", STORAGES)
def test_sigkill_loses_at_most_flush_interval(tmp_path, storage):
    path = tmp_path / "bag"
    env = dict(os.environ, PYTHONPATH=str(REPO))
    proc = subprocess.Popen([sys.executable, __file__, str(path), storage, "0.5"], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    lines = []
    try:
        first = proc.stdout.readline()
        assert first.split()[0] == b"0", proc.stderr.read()
        lines.append(first)
        # kill 200 messages (0.2 s) after the third flush: conditions on the child's progress, not sleeps
        while int(lines[-1].split()[1]) < 3 or int(lines[-1].split()[0]) < _first_with(lines, 3) + 200:
            line = proc.stdout.readline()
            assert line, proc.stderr.read()
            lines.append(line)
        proc.send_signal(signal.SIGKILL)
        out, _ = proc.communicate(timeout=10)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    records = [tuple(map(int, line.split())) for line in b"".join(lines + [out]).splitlines() if line.strip()]
    written = records[-1][0] + 1
    flushed_through = min(i for i, flushes in records if flushes == records[-1][1])  # messages 0..this on disk
    assert not (path / "metadata.yaml").exists()

    report = repair_bag(path)
    assert report.status == "repaired" and report.storage == storage
    assert report.original.exists() and report.original.name.endswith(".broken")
    values = _values(path)
    assert values == list(range(len(values)))  # a prefix, in order, nothing invented
    assert report.topics == {"/clock": len(values)}
    lost = written - len(values)
    print(f"{storage}: written {written}, last flush with message {flushed_through}, recovered {len(values)}, "
          f"lost {lost} (written since that flush: {written - flushed_through - 1})")
    # the guarantee: everything up to the last flush survives a SIGKILL; what came after may be lost
    assert flushed_through + 1 <= len(values) <= written, (flushed_through, len(values), written)
    assert bag_info(path).message_count == len(values)


def test_truncated_mcap_keeps_complete_chunks(tmp_path):
    src = tmp_path / "bag"
    with BagWriter(src, flush_interval=None) as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        for i in range(1000):
            bag.write("/clock", i * 1_000_000, _clock_cdr(i))
            if i % 100 == 99:
                bag.flush()  # one chunk per 100 messages
    data = (src / "bag.mcap").read_bytes()
    previous = -1
    for k, cut in enumerate(range(40, len(data), len(data) // 37)):
        d = tmp_path / f"t{k}"
        d.mkdir()
        (d / f"t{k}.mcap").write_bytes(data[:cut])
        report = repair_bag(d)
        n = report.message_count
        assert n % 100 == 0 and n >= previous, (cut, n)
        assert _values(d) == list(range(n))
        assert report.discarded_bytes > 0
        previous = n
    assert previous == 1000 - 100 or previous == 1000


def test_intact_bag_is_left_alone(tmp_path):
    path = tmp_path / "bag"
    with BagWriter(path, storage="sqlite3") as bag:
        bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
        bag.write("/clock", 1, _clock_cdr(1))
    before = sorted(p.name for p in path.iterdir())
    report = repair_bag(path)
    assert report.status == "intact" and report.topics == {"/clock": 1} and report.original is None
    assert sorted(p.name for p in path.iterdir()) == before
    forced = repair_bag(path, force=True)
    assert forced.status == "repaired" and forced.topics == {"/clock": 1}
    assert (path / "bag.db3.broken").exists() and (path / "metadata.yaml.broken").exists()
    again = repair_bag(path, force=True)
    assert again.original.name == "bag.db3.broken.1"
    assert _values(path) == [1]


def test_garbage_is_refused_and_untouched(tmp_path):
    path = tmp_path / "bag"
    path.mkdir()
    (path / "bag.mcap").write_bytes(b"not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP"):
        repair_bag(path)
    assert sorted(p.name for p in path.iterdir()) == ["bag.mcap"]
    assert not any(p.name.startswith(".bag.repair") for p in tmp_path.iterdir())
    with pytest.raises(BagError, match="no .mcap or .db3"):
        repair_bag(tmp_path)


def test_unreadable_bag_points_to_repair(tmp_path):
    path = tmp_path / "bag"
    bag = BagWriter(path)
    bag.open()
    bag.add_topic("/clock", "rosgraph_msgs/msg/Clock")
    bag.write("/clock", 1, _clock_cdr(1))
    bag.flush()
    copy = tmp_path / "copy"
    shutil.copytree(path, copy)
    (copy / "bag.mcap").rename(copy / "copy.mcap")
    bag.close()
    with pytest.raises(BagError, match="repair_bag"):
        open_bag(copy)
    assert repair_bag(copy).topics == {"/clock": 1}


if __name__ == "__main__":
    sys.exit(_writer_child(sys.argv[1], sys.argv[2], float(sys.argv[3])))
