"""The recorder's bookkeeping, without ROS: stamps, lockstep acks, the gate, the drain, the write figures.

The recorder node (:mod:`.recorder_node`) subscribes and writes; these plain
objects decide what it writes when, and what it tells:

Timestamps (``time_source``, :class:`Stamps`)
---------------------------------------------
``header`` (default): the message's own stamp -- ``header.stamp`` for stamped
types, ``clock`` for ``/clock`` -- read from the CDR bytes without
deserialising. The nodes stamp with sim time, so the bag's timeline *is* sim
time and replay timing follows the simulation, independent of how fast the
lockstep simulation ran or how late messages were delivered. Messages with a
zero stamp (or types without a leading stamp, and ``diagnostics``, which each
node stamps with its own clock) get the latest non-zero stamp seen on any
topic (0 before the first one), which keeps a single time base.
``receive``: the node clock at reception (wall time, or sim time with
``use_sim_time:=true``), as ``ros2 bag record`` does.

Lossless in lockstep (``ack``, :class:`StepAcks`)
-------------------------------------------------
With ``ack:=true`` the recorder is a lockstep participant: after writing a
message of one of the per-step topics (:data:`STEP_TOPICS`: ``pose``,
``rotor_speeds``, ``estimate/*``, ``ground_truth/*``, those of them it records)
it publishes on ``recorder/ack`` (``rosgraph_msgs/Clock``) the stamp of the
newest step of which it has written *all* of them, whenever that advances. A
plant with ``wait_for_recorder`` integrates past step k only once step k is
acknowledged (its step gate, :class:`quad_gpebo_control.ros.gate.AckGate`), so the loop cannot run ahead of the
recorder and no publisher's history (1000 samples) can overflow: a lockstep
bag holds every message of every step, under any load. (The ``reference`` of
step k is published by the controller right after its ``rotor_speeds``, and is
not part of the condition: on a fallback step the controller sends none, and
waiting for it would stall the loop.)

The gate (``gate_topic``, :class:`Gate`)
----------------------------------------
The gate topic is subscribed only once every other subscription has a
publisher (then :data:`GATE_SETTLE` s more, for the writers' side of the
match), or after ``gate_timeout`` s. The plant starts a lockstep run only when
its pose topic has all its subscribers; gating the recorder's pose
subscription this way makes the plant wait until the recorder is matched to
every publisher, so the bag holds the run from its first step.

What was missed
---------------
At the end the per-topic counts are printed as ``QUAD_GPEBO_REPORT {json}``
(``counts``); the launcher compares them with what the nodes report having
published, and the difference is a verdict (:func:`~quad_sim.launch.summary.recorder_verdict`):
a finished lockstep run, whose plant this recorder gates, fails if the recorder missed
any message (or a report is missing); in real time, where nothing gates the loop and
a loaded machine may lose some, the loss is reported in a ``warning:`` line.

Shutdown (:class:`Drain`)
-------------------------
rclpy's own signal handlers are disabled; SIGINT and SIGTERM set a flag, the
spin loop (``spin_once`` with a 0.1 s timeout) notices it, drains the messages
already delivered to the subscriptions (until none arrived for
:data:`DRAIN_QUIET` s, at most ``drain_timeout`` s), and the bag is closed in
a ``finally`` -- also when a callback raises, or rclpy raises. A second signal
ends the drain at once (the bag is still closed). At the end the per-topic
counts and the cost of ``write()`` are logged (:meth:`WriteStats.lines`).
"""

from __future__ import annotations

import importlib
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path
from typing import Callable, Iterable

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.ros import topics as contract

from .writer import BagWriter

__all__ = ["RecorderParams", "Recording", "topic_names", "open_writer", "default_bag_path", "message_class", "Stamps",
           "StepAcks",
           "Gate", "Drain", "WriteStats", "STEP_TOPICS", "DRAIN_QUIET", "GATE_SETTLE"]

DRAIN_QUIET = 0.1  # s without a message that ends the drain after a signal
GATE_SETTLE = 0.5  # s between "every subscription matched" and opening the gate topic
STEP_TOPICS = {contract.POSE.name, contract.ROTOR_SPEEDS.name, contract.ESTIMATE_ODOMETRY.name,  # the ack's
               contract.ESTIMATE_DISTURBANCE.name, contract.GROUND_TRUTH_ODOMETRY.name,
               contract.GROUND_TRUTH_DISTURBANCE.name}


@dataclass(frozen=True)
class RecorderParams:
    """The recorder's parameters (:data:`quad_gpebo_control.params.NODE_LOCAL` ``['recorder']``: docs, ranges)."""

    output_dir: str
    scheme: str
    bag_path: str
    storage: str
    time_source: str
    flush_interval: float  # s
    depth: int
    topics: tuple[str, ...]
    drain_timeout: float  # s
    executor: str
    gate_topic: str
    gate_timeout: float  # s
    compress: bool
    ack: bool


def topic_names(topics: Iterable[str]) -> list[str]:
    """The ``topics`` parameter: the names to record (empty: the whole contract); ConfigError for others."""
    names = [n for n in topics if n] or [t.name for t in contract.ALL_TOPICS]
    unknown = [n for n in names if n not in {t.name for t in contract.ALL_TOPICS}]
    if unknown:
        raise ConfigError("topics", f"not in the topic contract: {', '.join(unknown)}")
    return names


def open_writer(p: RecorderParams, namespace: str) -> BagWriter:
    """The bag (``bag_path``, else :func:`default_bag_path`), opened, with the run's custom data."""
    path = Path(p.bag_path) if p.bag_path else default_bag_path(p.output_dir, p.scheme)
    writer = BagWriter(path, storage=p.storage, flush_interval=p.flush_interval, compress=p.compress)
    writer.open()
    for key, value in (("time_source", p.time_source), ("scheme", p.scheme), ("namespace", namespace),
                       ("recorded_at", datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ"))):
        writer.set_custom_data(f"quad_gpebo_control.{key}", value)
    return writer


def default_bag_path(output_dir: str | Path, scheme: str, now: datetime | None = None) -> Path:
    """``<output_dir>/<scheme>-<UTC YYYYMMDDTHHMMSSZ>``, suffixed ``-N`` if it exists."""
    now = now or datetime.now(UTC)
    base = Path(output_dir) / f"{scheme}-{now.astimezone(UTC):%Y%m%dT%H%M%SZ}"
    path, n = base, 1
    while path.exists():
        path = base.with_name(f"{base.name}-{n}")
        n += 1
    return path


def message_class(msgtype: str):
    """The rclpy message class of ``'pkg/msg/Type'``."""
    pkg, kind, name = msgtype.split("/")
    return getattr(importlib.import_module(f"{pkg}.{kind}"), name)


class Stamps:
    """``header`` time source: the bag stamp of a message from its own stamp, else the latest one seen."""

    def __init__(self):
        self.last = 0

    def of(self, stamp: int) -> int:
        """The bag stamp of a message whose own stamp is ``stamp`` (-1: none readable, or unstamped)."""
        # a stamp of 0 is step 0 of sim time, not a missing stamp: only unstamped types (and
        # negative stamps, which a bag cannot hold) take the latest stamp seen
        if stamp >= 0:
            self.last = stamp
            return stamp
        return self.last


class StepAcks:
    """Lockstep acks: the newest stamp written per per-step topic; the ack is their minimum."""

    def __init__(self, names: Iterable[str]):
        self.newest = {name: -1 for name in names}
        self.acked = -1

    def written(self, name: str, t: int) -> int | None:
        """Topic ``name`` was written at stamp ``t``: the stamp to acknowledge now, if it advanced, else None."""
        newest = self.newest
        if t > newest[name]:
            newest[name] = t
            done = min(newest.values())
            if done > self.acked:
                self.acked = done
                return done
        return None


class Gate:
    """When to open the gate topic: every other subscription matched (+ :data:`GATE_SETTLE` s), or a timeout."""

    def __init__(self, now: float, timeout: float):
        self.deadline = now + timeout
        self.settled: float | None = None

    def check(self, unmatched: list[str], now: float) -> str | None:
        """``unmatched``: topics without a publisher. ``"open"``, ``"timeout"`` (open, warning) or None (wait)."""
        timed_out = now > self.deadline
        if unmatched and not timed_out:
            return None
        if not unmatched:
            # our readers see every writer; give the writers' side of the match (which
            # decides delivery of the first samples) a moment to complete too
            self.settled = self.settled or now + GATE_SETTLE
            return "open" if now >= self.settled else None
        return "timeout"


class Drain:
    """After a signal: keep spinning until nothing arrived for :data:`DRAIN_QUIET` s, at most ``timeout`` s."""

    def __init__(self, now: float, timeout: float, received: int):
        self.deadline, self.quiet_since, self.last = now + timeout, now, received

    def more(self, now: float, received: int) -> bool:
        """Spin once more? (``received``: messages so far.)"""
        if now >= self.deadline:
            return False
        if received != self.last:
            self.last, self.quiet_since = received, now
        elif now - self.quiet_since >= DRAIN_QUIET:
            return False
        return True


class WriteStats:
    """What ``write()`` cost: messages, seconds (sum, max), payload bytes."""

    def __init__(self):
        self.received, self.write_s, self.max_write_s, self.bytes = 0, 0.0, 0.0, 0

    def add(self, seconds: float, size: int) -> None:
        self.write_s += seconds
        if seconds > self.max_write_s:
            self.max_write_s = seconds
        self.received += 1
        self.bytes += size

    def lines(self, path, counts: dict, flushes: int) -> list[str]:
        """The log lines of a closed bag: its counts per topic and the cost of ``write()``."""
        lines = [f"bag {path} closed: {sum(counts.values())} messages"]
        lines += [f"  {name}: {count}" for name, count in sorted(counts.items())]
        if self.received:
            mean_us = self.write_s / self.received * 1e6
            lines.append(
                f"  write(): {mean_us:.1f} us/msg mean ({self.received / self.write_s:.0f} msg/s), "
                f"max {self.max_write_s * 1e3:.2f} ms, {self.bytes / self.received:.0f} B/msg payload, "
                f"{flushes} flushes")
        return lines


class Recording:
    """What happens to each received message: its bag stamp, the write and its cost, the lockstep ack.

    ``add_topic(name)`` adds a pending topic's connection to the bag (on its first message);
    ``publish_ack(t)`` sends ``recorder/ack`` with stamp ``t``.
    """

    def __init__(self, writer, acks: StepAcks, add_topic: Callable[[str], None], publish_ack: Callable[[int], None]):
        self.writer, self.acks, self.add_topic, self.publish_ack = writer, acks, add_topic, publish_ack
        self.stamps, self.stats = Stamps(), WriteStats()
        self.pending: dict[str, str] = {}  # resolved name -> type, not yet in the bag

    def callback(self, name: str, stamp_of: Callable[[bytes], int] | None = None,
                 now_ns: Callable[[], int] | None = None) -> Callable[[bytes], None]:
        """The subscription callback of topic ``name``: the ``header`` time source reads each message's
        stamp with ``stamp_of`` (None: an unstamped type, the latest stamp); ``receive`` takes ``now_ns()``."""
        writer, stats, acks, pending, perf = self.writer, self.stats, self.acks, self.pending, time.perf_counter
        stamp, add_topic, publish_ack = self.stamps.of, self.add_topic, self.publish_ack
        header, ack_tracked = now_ns is None, name in acks.newest

        def on_message(data: bytes) -> None:
            if name in pending:
                add_topic(name)
            if header:
                t = stamp(stamp_of(data) if stamp_of is not None else -1)
            else:
                t = now_ns()
            t0 = perf()
            writer.write(name, t, data)
            stats.add(perf() - t0, len(data))
            if ack_tracked:  # written: maybe a step is complete (lockstep ack)
                done = acks.written(name, t)
                if done is not None:
                    publish_ack(done)

        return on_message
