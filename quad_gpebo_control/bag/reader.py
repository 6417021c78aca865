"""Reading bags: a ``ros2 bag info`` equivalent and time-ordered message iteration.

ROS-free (rosbags only). Messages are deserialised with the rosbags typestore of
ROS 2 Jazzy (types the store lacks are registered from the definitions stored in
the bag); the resulting objects have the same field names as rclpy messages.
The loop's topics are decoded from their raw CDR bytes by the nodes' own table
(:mod:`quad_gpebo_control.ros.codec`) with :meth:`Bag.values`.

    with open_bag("bags/run-20260101T000000Z") as bag:
        print(bag.info())                       # topics, types, counts, duration
        for m in bag.messages(["/quad/pose"]):  # BagMessage(topic, t_ns, msg, msgtype)
            ...

Fast CDR (rclpy's serializer) pads a trailing *empty* sequence of 8-byte
elements to 8 bytes -- e.g. a ``JointState`` with ``effort == []`` is 4 bytes
longer than rosbags' own serialisation, and rosbags' ``deserialize_cdr``
rejects it ("CDR message size mismatch"). :func:`deserialize_cdr` accepts up to
7 trailing padding bytes.

A bag whose recorder was killed has no ``metadata.yaml`` (or, for MCAP, no
summary): :func:`open_bag` raises :class:`BagError` pointing to
:func:`~quad_gpebo_control.bag.repair.repair_bag`.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, NamedTuple, Self

from rosbags.interfaces import Qos
from rosbags.rosbag2 import Reader

from ..errors import BagError, MessageError
from .writer import jazzy_typestore

__all__ = ["Bag", "BagInfo", "BagMessage", "TopicInfo", "bag_info", "deserialize_cdr", "open_bag", "read_messages"]


def deserialize_cdr(data: bytes | memoryview, msgtype: str, typestore=None):
    """Deserialise CDR bytes with rosbags, tolerating Fast CDR's trailing alignment padding."""
    from rosbags.serde import SerdeError

    store = typestore or jazzy_typestore()
    try:
        return store.deserialize_cdr(data, msgtype)
    except SerdeError as exc:
        if "size mismatch" not in str(exc):
            raise
        msgdef = store.get_msgdef(msgtype)
        func = msgdef.deserialize_cdr_le if data[1] else msgdef.deserialize_cdr_be
        msg, pos = func(data[4:], 0, msgdef.cls, store)
        if len(data) - 4 - pos >= 8:
            raise
        return msg


class BagMessage(NamedTuple):
    topic: str
    t_ns: int
    msg: Any  # deserialised message, or CDR bytes with raw=True
    msgtype: str


@dataclass(frozen=True)
class TopicInfo:
    name: str
    type: str
    count: int
    type_hash: str
    offered_qos: tuple[Qos, ...]
    serialization_format: str = "cdr"


@dataclass(frozen=True)
class BagInfo:
    path: Path
    storage: str
    version: int
    start_ns: int
    end_ns: int
    message_count: int
    topics: dict[str, TopicInfo]
    custom_data: dict[str, str]

    @property
    def duration_s(self) -> float:
        return (self.end_ns - self.start_ns) / 1e9 if self.message_count else 0.0

    def __str__(self) -> str:
        width = max([len(t) for t in self.topics] + [5])
        lines = [
            f"Files:             {self.path}",
            f"Storage id:        {self.storage}",
            f"Version:           {self.version}",
            f"Duration:          {self.duration_s:.3f} s",
            f"Start:             {self.start_ns / 1e9:.9f}",
            f"End:               {self.end_ns / 1e9:.9f}",
            f"Messages:          {self.message_count}",
            "Topic information:",
        ]
        for t in self.topics.values():
            lines.append(f"  {t.name:<{width}}  {t.type:<45} {t.count:>8} msgs  {t.serialization_format}")
        return "\n".join(lines)


class Bag:
    """An open bag (context manager). Use :func:`open_bag`."""

    def __init__(self, path: Path | str):
        self.path = Path(path)
        if not self.path.is_dir():
            raise BagError(f"{self.path}: not a bag directory")
        if not (self.path / "metadata.yaml").is_file():
            raise BagError(f"{self.path}: no metadata.yaml (recorder killed?); run repair_bag() first")
        try:
            self._reader = Reader(self.path)
            self._reader.open()
        except Exception as exc:
            raise BagError(f"{self.path}: cannot open bag ({exc}); try repair_bag()") from exc
        self._typestore = None
        self._conn_by_topic = {}
        for c in self._reader.connections:
            self._conn_by_topic.setdefault(c.topic, []).append(c)

    # ---- context manager
    def close(self) -> None:
        self._reader.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False

    # ---- info
    @property
    def topics(self) -> dict[str, TopicInfo]:
        out = {}
        for name, conns in self._conn_by_topic.items():
            c = conns[0]
            qos: list[Qos] = []
            for cc in conns:
                qos.extend(getattr(cc.ext, "offered_qos_profiles", []) or [])
            out[name] = TopicInfo(
                name=name,
                type=c.msgtype,
                count=sum(cc.msgcount for cc in conns),
                type_hash=c.digest,
                offered_qos=tuple(qos),
                serialization_format=getattr(c.ext, "serialization_format", "cdr"),
            )
        return out

    def info(self) -> BagInfo:
        r = self._reader
        meta = self.metadata
        count = r.message_count
        return BagInfo(
            path=self.path,
            storage=meta.get("storage_identifier", ""),
            version=int(meta.get("version", 0)),
            start_ns=r.start_time if count else 0,
            end_ns=(r.end_time - 1) if count else 0,  # rosbags: end_time = last stamp + 1
            message_count=count,
            topics=self.topics,
            custom_data=dict(meta.get("custom_data") or {}),
        )

    @property
    def metadata(self) -> dict:
        """``rosbag2_bagfile_information`` of ``metadata.yaml`` as a dict."""
        from ruamel.yaml import YAML

        text = (self.path / "metadata.yaml").read_text("utf8")
        return dict(YAML(typ="safe").load(text).get("rosbag2_bagfile_information", {}))

    # ---- messages
    @property
    def typestore(self):
        """Jazzy typestore, extended with the bag's definitions of unknown types."""
        if self._typestore is None:
            store = jazzy_typestore()
            missing = [c for c in self._reader.connections if c.msgtype not in store.fielddefs]
            if missing:
                from rosbags.typesys import (
                    Stores,
                    get_types_from_idl,
                    get_types_from_msg,
                    get_typestore,
                )

                store = get_typestore(Stores.ROS2_JAZZY)  # a private copy to extend
                for c in missing:
                    text = c.msgdef.data
                    types = (get_types_from_idl(text) if text.lstrip().startswith("=" * 10 + "\nIDL")
                             else get_types_from_msg(text, c.msgtype))
                    store.register(types)
            self._typestore = store
        return self._typestore

    def messages(
        self,
        topics: Iterable[str] | str | None = None,
        *,
        start_ns: int | None = None,
        stop_ns: int | None = None,
        raw: bool = False,
    ) -> Iterator[BagMessage]:
        """Messages of ``topics`` (default all) in time order; ``raw=True`` yields CDR bytes."""
        if isinstance(topics, str):
            topics = [topics]
        if topics is None:
            conns = list(self._reader.connections)
        else:
            topics = list(topics)
            unknown = [t for t in topics if t not in self._conn_by_topic]
            if unknown:
                raise BagError(f"{self.path}: no topic(s) {', '.join(unknown)} in the bag "
                               f"(has {', '.join(sorted(self._conn_by_topic))})")
            conns = [c for t in topics for c in self._conn_by_topic[t]]
        if not conns:
            return
        store = None if raw else self.typestore
        for conn, t_ns, data in self._reader.messages(connections=conns, start=start_ns, stop=stop_ns):
            msg = data if raw else deserialize_cdr(data, conn.msgtype, store)
            yield BagMessage(conn.topic, t_ns, msg, conn.msgtype)

    def values(self, topics: Iterable[str] | str) -> Iterator[tuple[str, int, tuple]]:
        """``(topic, stamp_ns, values)`` of the messages of ``topics`` (all of a type in
        :data:`~quad_gpebo_control.ros.codec.BY_TYPE`) in time order, decoded as the nodes decode them;
        messages that do not decode (:class:`~quad_gpebo_control.errors.MessageError`) are skipped."""
        from ..ros.codec import BY_TYPE

        if isinstance(topics, str):
            topics = [topics]
        decoders = {}
        for t in topics:
            for c in self._conn_by_topic.get(t, []):
                if c.msgtype not in BY_TYPE:
                    raise BagError(f"{self.path}: {t} is a {c.msgtype}, not a type of the loop")
                decoders[t] = BY_TYPE[c.msgtype].decode
        for m in self.messages(topics, raw=True):
            try:
                stamp, *values = decoders[m.topic](m.msg, 1)  # period 1 ns: the stamp in ns
            except MessageError:
                continue
            yield m.topic, stamp, tuple(values)

    def topic_messages(self, topic: str) -> Iterator[tuple[int, Any]]:
        """``(t_ns, msg)`` of one topic, in time order."""
        for m in self.messages([topic]):
            yield m.t_ns, m.msg


def open_bag(path: Path | str) -> Bag:
    """Open a bag directory for reading (raises :class:`BagError` if unreadable)."""
    return Bag(path)


def bag_info(path: Path | str) -> BagInfo:
    """``ros2 bag info`` equivalent (``print(bag_info(p))``)."""
    with open_bag(path) as bag:
        return bag.info()


def read_messages(path: Path | str, topics: Iterable[str] | str | None = None,
                  *, raw: bool = False) -> Iterator[BagMessage]:
    """Iterate the messages of a bag (opens and closes it)."""
    with open_bag(path) as bag:
        yield from bag.messages(topics, raw=raw)
