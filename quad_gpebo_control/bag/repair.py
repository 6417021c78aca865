"""``repair_bag``: make a bag readable again after its recorder was killed (SIGKILL, crash).

What a killed :class:`~quad_gpebo_control.bag.writer.BagWriter` leaves behind:

* MCAP: header + the complete chunks flushed so far (+ perhaps a truncated
  chunk), no summary, no footer, no ``metadata.yaml``. rosbags refuses it.
  ``repair_bag`` reads it sequentially with ``mcap.stream_reader.StreamReader``
  and keeps every *complete* chunk (its data length matches the header and it
  decodes); reading stops at the first incomplete record -- only the tail
  written after the last flush is lost.
* sqlite3: the ``.db3`` with every committed transaction (+ a hot
  ``-journal`` for the interrupted one), no ``metadata`` row, no
  ``metadata.yaml``. ``repair_bag`` works on a *copy* of the database and its
  journal (SQLite rolls the interrupted transaction back on the copy) and
  reads topics, definitions and messages from it.

In both cases the recovered messages are rewritten into a fresh bag of the same
storage in a temporary sibling directory (``.<name>.repair-<pid>``); only when
that bag is complete are files swapped inside the bag directory:

    <bag>/<bag>.mcap          -> <bag>/<bag>.mcap.broken   (original, untouched)
    <bag>/<bag>.db3-journal   -> <bag>/<bag>.db3.broken-journal (kept paired with it)
    <bag>/metadata.yaml       -> <bag>/metadata.yaml.broken (if there was one)
    repaired file + metadata.yaml moved into <bag>/

If anything fails before the swap the original is left as it was and
:class:`BagError` is raised. A bag that already opens with rosbags is left
alone (``status == "intact"``) unless ``force=True``.
"""

from __future__ import annotations

import os
import shutil
import sqlite3
import struct
from dataclasses import dataclass, field
from pathlib import Path

from rosbags.rosbag2 import Reader
from rosbags.rosbag2.metadata import parse_qos

from ..errors import BagError
from .writer import BagWriter, jazzy_typestore

__all__ = ["RepairReport", "find_storage_file", "repair_bag"]


@dataclass
class RepairReport:
    """What :func:`repair_bag` did.

    ``topics`` maps topic name to the number of messages in the (repaired)
    bag; ``original`` is where the untouched original storage file now lives
    (``None`` if nothing was changed); ``discarded_bytes`` is the MCAP tail
    that could not be used; ``stop_reason`` says why reading stopped.
    """

    path: Path
    storage: str
    status: str  # "intact" | "repaired"
    topics: dict[str, int] = field(default_factory=dict)
    original: Path | None = None
    discarded_bytes: int = 0
    stop_reason: str = ""

    @property
    def message_count(self) -> int:
        return sum(self.topics.values())

    def __str__(self) -> str:
        lines = [f"{self.path}: {self.status} ({self.storage}), {self.message_count} messages"]
        lines += [f"  {name}: {count}" for name, count in sorted(self.topics.items())]
        if self.original is not None:
            lines.append(f"  original kept as {self.original}")
        if self.discarded_bytes:
            lines.append(f"  discarded {self.discarded_bytes} trailing bytes ({self.stop_reason})")
        return "\n".join(lines)


def find_storage_file(bag_dir: Path) -> tuple[Path, str]:
    """The single ``.mcap`` / ``.db3`` file of a bag directory and its storage name."""
    found = [p for p in sorted(bag_dir.iterdir()) if p.suffix in (".mcap", ".db3") and p.is_file()]
    if not found:
        raise BagError(f"{bag_dir}: no .mcap or .db3 file in the bag directory")
    if len(found) > 1:
        raise BagError(f"{bag_dir}: several storage files ({', '.join(p.name for p in found)}); "
                       "split bags are not supported")
    return found[0], ("mcap" if found[0].suffix == ".mcap" else "sqlite3")


def _opens(bag_dir: Path) -> dict[str, int] | None:
    if not (bag_dir / "metadata.yaml").is_file():
        return None
    try:
        with Reader(bag_dir) as reader:
            return {c.topic: c.msgcount for c in reader.connections}
    except Exception:  # noqa: BLE001 - any failure means "needs repair"
        return None


def _type_hash(msgtype: str, msgdef: str, encoding: str) -> str:
    store = jazzy_typestore()
    if msgtype in store.fielddefs:
        return store.hash_rihs01(msgtype)
    from rosbags.typesys import (
        Stores,
        get_types_from_idl,
        get_types_from_msg,
        get_typestore,
    )

    fresh = get_typestore(Stores.EMPTY)
    try:
        if encoding == "ros2idl":
            fresh.register(get_types_from_idl(msgdef))
        else:
            fresh.register(get_types_from_msg(msgdef, msgtype))
        return fresh.hash_rihs01(msgtype)
    except Exception as exc:
        raise BagError(f"cannot compute the type hash of {msgtype} from its definition: {exc}") from exc


def _unique(path: Path) -> Path:
    if not path.exists():
        return path
    i = 1
    while path.with_name(f"{path.name}.{i}").exists():
        i += 1
    return path.with_name(f"{path.name}.{i}")


# ---------------------------------------------------------------------------- MCAP
def _recover_mcap(src: Path, out: BagWriter, report: RepairReport) -> None:
    from mcap.exceptions import InvalidMagic, McapError
    from mcap.records import Channel, Chunk, Message, Schema
    from mcap.stream_reader import StreamReader, breakup_chunk

    schemas: dict[int, Schema] = {}
    channels: dict[int, str] = {}  # channel id -> topic name in `out`
    size = src.stat().st_size
    good_end = 0

    def handle(record) -> None:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel):
            if record.id in channels:
                return
            schema = schemas.get(record.schema_id)
            if schema is None:
                raise BagError(f"channel {record.topic} refers to unknown schema {record.schema_id}")
            meta = record.metadata or {}
            qos = parse_qos(meta.get("offered_qos_profiles", "")) or None
            msgdef = schema.data.decode("utf-8")
            type_hash = meta.get("topic_type_hash") or _type_hash(schema.name, msgdef, schema.encoding)
            out.add_topic(record.topic, schema.name, qos, msgdef=msgdef, type_hash=type_hash)
            channels[record.id] = record.topic
        elif isinstance(record, Message):
            topic = channels.get(record.channel_id)
            if topic is None:
                raise BagError(f"message on unknown channel {record.channel_id}")
            out.write(topic, record.log_time, record.data)

    with src.open("rb") as f:
        reader = StreamReader(f, emit_chunks=True, record_size_limit=size)
        stream = reader._stream
        try:
            for record in reader.records:
                if isinstance(record, Chunk):
                    if record.compression == "" and len(record.data) != record.uncompressed_size:
                        raise EOFError("truncated chunk")
                    inner = breakup_chunk(record)  # complete (or raises) before anything is written
                    for sub in inner:
                        handle(sub)
                else:
                    handle(record)
                good_end = getattr(stream, "count", good_end)
            report.stop_reason = "footer reached"
        except BagError:
            raise
        except InvalidMagic as exc:
            raise BagError(f"{src}: not an MCAP file ({exc})") from exc
        except (McapError, EOFError, struct.error, ValueError, MemoryError) as exc:
            report.stop_reason = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    report.discarded_bytes = max(0, size - good_end) if report.stop_reason != "footer reached" else 0


# ---------------------------------------------------------------------------- sqlite3
def _recover_sqlite3(src: Path, tmp: Path, out: BagWriter, report: RepairReport) -> None:
    copy = tmp / "recover.db3"
    shutil.copy2(src, copy)
    for suffix in ("-journal", "-wal", "-shm"):
        side = src.with_name(src.name + suffix)
        if side.exists():
            shutil.copy2(side, copy.with_name(copy.name + suffix))
    try:
        conn = sqlite3.connect(f"file:{copy}", uri=True)
    except sqlite3.Error as exc:
        raise BagError(f"{src}: cannot open the database: {exc}") from exc
    try:
        cur = conn.cursor()
        defs = {
            row[0]: (row[1], row[2], row[3])
            for row in cur.execute(
                "SELECT topic_type, encoding, encoded_message_definition, type_description_hash "
                "FROM message_definitions")
        }
        topics: dict[int, str] = {}
        for tid, name, msgtype, _fmt, qos_text, type_hash in cur.execute(
                "SELECT id, name, type, serialization_format, offered_qos_profiles, "
                "type_description_hash FROM topics ORDER BY id").fetchall():
            _encoding, msgdef, def_hash = defs.get(msgtype, ("ros2msg", None, None))
            type_hash = type_hash or def_hash
            if msgdef is None or not type_hash:
                msgdef = type_hash = None  # fall back on the typestore
            out.add_topic(name, msgtype, parse_qos(qos_text) or None, msgdef=msgdef, type_hash=type_hash)
            topics[tid] = name
        for tid, stamp, data in cur.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY id"):
            out.write(topics[tid], stamp, data)
        report.stop_reason = "all committed transactions read"
    except sqlite3.Error as exc:
        raise BagError(f"{src}: cannot read the database: {exc}") from exc
    finally:
        conn.close()


# ---------------------------------------------------------------------------- entry point
def repair_bag(path: Path | str, *, force: bool = False) -> RepairReport:
    """Rebuild a readable bag in place from what a killed recorder left on disk.

    ``path`` is the bag directory (or its storage file). Returns a
    :class:`RepairReport` with the per-topic counts of the resulting bag.
    """
    path = Path(path)
    bag_dir = path.parent if path.is_file() else path
    if not bag_dir.is_dir():
        raise BagError(f"{bag_dir}: no such bag directory")
    src, storage = find_storage_file(bag_dir)
    report = RepairReport(path=bag_dir, storage=storage, status="intact")

    if not force:
        counts = _opens(bag_dir)
        if counts is not None:
            report.topics = counts
            report.stop_reason = "bag opens with rosbags; nothing to do"
            return report

    tmp = bag_dir.parent / f".{bag_dir.name}.repair-{os.getpid()}"
    if tmp.exists():
        shutil.rmtree(tmp)
    tmp.mkdir()
    try:
        new_dir = tmp / bag_dir.name  # same name -> same storage file name
        out = BagWriter(new_dir, storage=storage, flush_interval=None)
        out.open()
        try:
            if storage == "mcap":
                _recover_mcap(src, out, report)
            else:
                _recover_sqlite3(src, tmp, out, report)
        except BaseException:
            out._writer.abort()
            out._writer = None
            raise
        out.close()
        report.topics = dict(out.counts)

        # ---- swap: keep the original, move the repaired bag in
        broken = _unique(src.with_name(src.name + ".broken"))
        os.replace(src, broken)
        for suffix in ("-journal", "-wal", "-shm"):
            side = src.with_name(src.name + suffix)
            if side.exists():
                os.replace(side, broken.with_name(broken.name + suffix))
        meta = bag_dir / "metadata.yaml"
        if meta.exists():
            os.replace(meta, _unique(meta.with_name("metadata.yaml.broken")))
        os.replace(new_dir / src.name, src)
        os.replace(new_dir / "metadata.yaml", meta)
        report.original = broken
        report.status = "repaired"
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return report
