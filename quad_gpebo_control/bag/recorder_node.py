"""``recorder`` node: records every topic of the contract into a rosbag2 bag.

    python -m quad_gpebo_control.bag.recorder_node --ros-args -r __ns:=/quad \\
        -p scheme:=gpebo -p storage:=mcap

Parameters
----------
``output_dir`` (``bags``), ``scheme`` (``run``): the bag goes to
``<output_dir>/<scheme>-<UTC YYYYMMDDTHHMMSSZ>/`` (``-1``, ``-2``... appended if
that exists). ``bag_path`` (default empty): explicit bag directory, overrides
both; it must not exist. ``storage``: ``mcap`` (default) or ``sqlite3``.
``time_source``: ``header`` (default) or ``receive``. ``flush_interval``
(0.5 s): data reach the file at least this often (bounds what a SIGKILL
loses, see ``writer``). ``depth`` (1000): subscription queue depth.
``compress`` (false): zstd chunk compression (about 10x smaller; costs CPU).
``gate_topic`` (default "": off): subscribe to this topic only once every
other topic has a matched publisher (or after ``gate_timeout`` s); the
launcher gates ``pose``, so a lockstep plant waits for a fully matched recorder.
``ack`` (default false): lockstep acknowledgements for lossless recording
(below; the launcher sets it for lockstep runs).
``topics`` (default: all of ``topics.ALL_TOPICS``): relative or absolute
names, resolved in the node's namespace. ``executor``: ``events`` (default,
``rclpy.experimental.EventsExecutor`` driven by a ``spin_once`` loop) or
``single`` (``SingleThreadedExecutor``). Measured on 2 cores with the
publisher on the same machine: ``single`` drops messages above ~3-4k msg/s
(callback overhead, not ``write()``), ``events`` kept all of 10k msg/s.

Subscriptions are ``raw=True`` (the CDR bytes go to the bag untouched), reliable,
volatile, keep-last ``depth``, ``/clock`` included. A reliable subscription
does not match best-effort publishers; the project's publishers are reliable.

Timestamps (``time_source``)
----------------------------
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

Each topic's connection is added on its first message, with the offered QoS of
the publishers discovered at that moment (``get_publishers_info_by_topic``;
DDS does not propagate history/depth, they read ``unknown``/0); topics that
never received a message are added at the end with the default profile, so
``bag info`` lists every subscribed topic.

Lossless in lockstep (``ack``)
------------------------------
With ``ack:=true`` the recorder is a lockstep participant: after writing a
message of one of the per-step topics (``pose``, ``rotor_speeds``,
``estimate/*``, ``ground_truth/*``, those of them it records) it publishes
on ``recorder/ack`` (``rosgraph_msgs/Clock``) the stamp of the newest step of
which it has written *all* of them, whenever that advances. A plant with
``wait_for_recorder`` integrates past step k only once step k is
acknowledged (``quad_gpebo_control/ros/plant_node.py``), so the loop cannot run ahead of
the recorder and no publisher's history (1000 samples) can overflow: a
lockstep bag holds every message of every step, under any load. (The
``reference`` of step k is published by the controller right after its
``rotor_speeds``, and is not part of the condition: on a fallback step the
controller sends none, and waiting for it would stall the loop.)

What was missed
---------------
At the end the per-topic counts are printed as ``QUAD_GPEBO_REPORT {json}``
(``counts``); the launcher compares them with what the nodes report having
published, and reports the difference (what the recorder missed; in real
time, where nothing gates the loop, it may be non-zero on a loaded machine).

Shutdown
--------
rclpy's own signal handlers are disabled (``SignalHandlerOptions.NO``); SIGINT
and SIGTERM set a flag, the spin loop (``spin_once`` with a 0.1 s timeout)
notices it, drains the messages already delivered to the subscriptions (until
none arrived for 0.1 s, at most ``drain_timeout`` = 0.5 s), and the bag is
closed in a ``finally`` -- also when a
callback raises, or rclpy raises ``ExternalShutdownException`` / ``RCLError``.
A second signal ends the drain at once (the bag is still closed).
At the end the per-topic counts and the cost of ``write()`` are logged.
"""

from __future__ import annotations

import importlib
import sys
import time
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock as ClockMsg

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import TIME_SOURCES  # noqa: F401 - re-exported (test_node_local_params)
from quad_gpebo_control.ros import codec
from quad_gpebo_control.ros import topics as contract
from quad_gpebo_control.ros.loop_node import LoopNode, RCLError
from quad_gpebo_control.ros.node_params import print_report, running, signal_count, stop_signal

from .qos import default_offered_qos, qos_from_rclpy
from .writer import BagWriter, jazzy_typestore

NODE_NAME = "recorder"
ACK_TOPIC = "recorder/ack"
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


class RecorderNode(LoopNode):
    """Subscribes raw to the contract topics and writes them to a bag (see the module docstring)."""

    NODE_NAME, LOCAL_SCHEMA, NAMESPACE, DIAGNOSTICS, ERROR_EXIT = NODE_NAME, RecorderParams, None, False, 1

    def setup(self, p: RecorderParams) -> None:
        self.writer = None
        names = [n for n in p.topics if n] or [t.name for t in contract.ALL_TOPICS]
        self.types = types = {t.name: t.type for t in contract.ALL_TOPICS}
        unknown = [n for n in names if n not in types]
        if unknown:
            raise ConfigError("topics", f"not in the topic contract: {', '.join(unknown)}")
        self.time_source = p.time_source
        path = Path(p.bag_path) if p.bag_path else default_bag_path(p.output_dir, p.scheme)
        self.writer = BagWriter(path, storage=p.storage, flush_interval=p.flush_interval, compress=p.compress)
        self.writer.open()
        for key, value in (("time_source", p.time_source), ("scheme", p.scheme), ("namespace", self.get_namespace()),
                           ("recorded_at", datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ"))):
            self.writer.set_custom_data(f"quad_gpebo_control.{key}", value)
        self.get_logger().info(f"recording to {path} ({p.storage}, time_source={p.time_source})")
        self._qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=p.depth, reliability=ReliabilityPolicy.RELIABLE,
                               durability=DurabilityPolicy.VOLATILE)
        self.received, self.write_s, self.max_write_s, self.bytes, self._last_stamp = 0, 0.0, 0.0, 0, 0
        self._pending: dict[str, str] = {}  # resolved name -> type, not yet in the bag
        self._subs = []
        # lockstep acknowledgements: newest stamp written per per-step topic; the ack is their minimum
        self._newest = {self.resolve_topic_name(n): -1 for n in names if p.ack and n in STEP_TOPICS}
        self._acked = -1
        if self._newest:
            self._ack_pub = self.create_publisher(ClockMsg, ACK_TOPIC, self._qos)
            self._ack_msg = ClockMsg()
        self._gate = (p.gate_topic, types[p.gate_topic]) if p.gate_topic and p.gate_topic in names else None
        for name in names:
            if self._gate is None or name != self._gate[0]:
                self._subscribe(name, types[name])
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(p.flush_interval / 2, self.writer.maybe_flush, clock=steady)
        if self._gate is not None:
            self._gate_deadline = time.monotonic() + p.gate_timeout
            self._gate_settled = None
            self._gate_timer = self.create_timer(0.02, self._open_gate, clock=steady)

    def _subscribe(self, name: str, msgtype: str) -> None:
        resolved = self.resolve_topic_name(name)
        self._pending[resolved] = msgtype
        cb = self._make_callback(resolved, msgtype)
        self._subs.append(self.create_subscription(message_class(msgtype), resolved, cb, self._qos, raw=True))

    def _open_gate(self) -> None:
        """Subscribe to the gate topic once every other subscription is matched (or on timeout).

        The plant starts a lockstep run only when its pose topic has all its
        subscribers; gating the recorder's pose subscription this way makes
        the plant wait until the recorder is matched to every publisher, so
        the bag holds the run from its first step.
        """
        names = [s.topic_name for s in self._subs if s.get_publisher_count() < 1
                 and not s.topic_name.endswith(contract.DIAGNOSTICS.name)]
        now = time.monotonic()
        timed_out = now > self._gate_deadline
        if names and not timed_out:
            return
        if not names:
            # our readers see every writer; give the writers' side of the match (which
            # decides delivery of the first samples) a moment to complete too
            self._gate_settled = self._gate_settled or now + GATE_SETTLE
            if now < self._gate_settled:
                return
        else:
            self.get_logger().warning(f"no publisher after {self.params.gate_timeout:g} s on {', '.join(names)}")
        self._gate_timer.cancel()
        for name in list(self._pending):  # add the topics now, not on the first message mid-run
            if self.count_publishers(name):
                self._add_topic(name)
        self._subscribe(*self._gate)

    def _make_callback(self, name: str, msgtype: str):
        writer = self.writer
        # diagnostics are stamped with each node's own clock (wall time for the plant): like
        # unstamped types, they take the latest loop stamp, so the bag keeps one time base
        stamp_of = codec.stamp_reader(msgtype, jazzy_typestore()) if (self.time_source == "header"
                                                      and msgtype != contract.DIAGNOSTICS.type) else None
        clock = self.get_clock()
        perf = time.perf_counter
        newest = self._newest
        ack_tracked = name in newest

        def on_message(data: bytes) -> None:
            if name in self._pending:
                self._add_topic(name)
            if self.time_source == "header":
                # a stamp of 0 is step 0 of sim time, not a missing stamp: only unstamped types (and
                # negative stamps, which a bag cannot hold) take the latest stamp seen
                t = stamp_of(data) if stamp_of is not None else -1
                if t >= 0:
                    self._last_stamp = t
                else:
                    t = self._last_stamp
            else:
                t = clock.now().nanoseconds
            t0 = perf()
            writer.write(name, t, data)
            dt = perf() - t0
            self.write_s += dt
            self.max_write_s = max(self.max_write_s, dt)
            self.received += 1
            self.bytes += len(data)
            if ack_tracked and t > newest[name]:  # written: maybe a step is complete (lockstep ack)
                newest[name] = t
                self._maybe_ack()

        return on_message

    def _maybe_ack(self) -> None:
        """Publish the newest step of which every per-step topic has been written, if it advanced."""
        t = min(self._newest.values())
        if t > self._acked:
            self._acked = t
            self._ack_msg.clock.sec, self._ack_msg.clock.nanosec = divmod(t, 1_000_000_000)
            self._ack_pub.publish(self._ack_msg)

    def _add_topic(self, name: str) -> None:
        msgtype = self._pending.pop(name)
        try:
            infos = self.get_publishers_info_by_topic(name)
            profiles = [qos_from_rclpy(i.qos_profile) for i in infos]
        except Exception as exc:  # noqa: BLE001 - the graph query is best effort
            self.get_logger().warning(f"{name}: cannot query publishers' QoS ({exc})")
            profiles = []
        self.writer.add_topic(name, msgtype, profiles or [default_offered_qos()])

    def run(self) -> int:
        """Spin until a signal, drain what was delivered before it, close the bag."""
        executor = self.start_executor(count=False)
        try:
            while running():
                executor.spin_once(timeout_sec=0.1)
            # drain what was delivered before the signal (until nothing arrived for DRAIN_QUIET s,
            # at most drain_timeout s; a second signal ends it at once)
            now = time.monotonic()
            deadline, quiet_since, last = now + self.params.drain_timeout, now, self.received
            while now < deadline and signal_count() < 2 and _rclpy_ok():
                executor.spin_once(timeout_sec=0.02)
                now = time.monotonic()
                if self.received != last:
                    last, quiet_since = self.received, now
                elif now - quiet_since >= DRAIN_QUIET:
                    break
        except (ExternalShutdownException, RCLError, KeyboardInterrupt):
            pass
        if stop_signal():
            self.get_logger().info(f"{stop_signal()} received, closing the bag")
        try:
            self.close_bag()
        finally:
            executor.shutdown(timeout_sec=1.0)
        return 0

    def destroy_node(self) -> None:
        try:
            self.close_bag()  # also after an error in setup or in a callback
        finally:
            super().destroy_node()

    def close_bag(self) -> None:
        """Add never-seen topics, close the bag, log the counts. Idempotent."""
        w = getattr(self, "writer", None)
        if w is None or not w.is_open:
            return
        try:
            for name in list(self._pending):
                w.add_topic(name, self._pending.pop(name), [default_offered_qos()])
        finally:
            w.close()
        lines = [f"bag {w.path} closed: {sum(w.counts.values())} messages"]
        lines += [f"  {name}: {count}" for name, count in sorted(w.counts.items())]
        if self.received:
            mean_us = self.write_s / self.received * 1e6
            lines.append(
                f"  write(): {mean_us:.1f} us/msg mean ({self.received / self.write_s:.0f} msg/s), "
                f"max {self.max_write_s * 1e3:.2f} ms, {self.bytes / self.received:.0f} B/msg payload, "
                f"{w.flushes} flushes")
        self.get_logger().info("\n".join(lines))
        print_report(dict(node=NODE_NAME, bag=str(w.path), counts=dict(w.counts), messages=sum(w.counts.values())),
                     mark_stop=False)


def _rclpy_ok() -> bool:
    import rclpy

    return rclpy.ok()


def main(args=None) -> int:
    """Entry point (``recorder_node``). Returns 0, or 1 on an error."""
    return RecorderNode.main(args)


if __name__ == "__main__":
    sys.exit(main())
