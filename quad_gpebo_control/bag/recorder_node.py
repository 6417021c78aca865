"""``recorder`` node: records every topic of the contract into a rosbag2 bag.

    python -m quad_gpebo_control.bag.recorder_node --ros-args -r __ns:=/quad \\
        -p scheme:=gpebo -p storage:=mcap

Subscribes (``raw=True``: the CDR bytes go to the bag untouched; reliable, volatile, keep-last
``depth``, ``/clock`` included: a reliable subscription does not match best-effort publishers, and
the project's are reliable) to ``topics`` (default: all of ``topics.ALL_TOPICS``, resolved in the
node's namespace); publishes ``recorder/ack`` with ``ack``. Parameters: :class:`RecorderParams`
(docs/parameters.md; the bag goes to ``<output_dir>/<scheme>-<UTC time>/`` or ``bag_path``). The
``events`` executor kept all of 10k msg/s on 2 cores, ``single`` dropped messages above ~3-4k msg/s.

Each topic's connection is added on its first message, with the offered QoS of the publishers
discovered then (DDS does not propagate history/depth: ``unknown``/0); topics that never received
a message are added at the end with the default profile, so ``bag info`` lists every one. Stamps,
lockstep acks, the gate, the drain after a signal and the end-of-run counts: :mod:`.recording`.
"""

from __future__ import annotations

import sys
import time

import rclpy
from rclpy.clock import Clock, ClockType
from rclpy.executors import ExternalShutdownException
from rosgraph_msgs.msg import Clock as ClockMsg

from quad_gpebo_control.params import TIME_SOURCES  # noqa: F401 - re-exported (test_node_local_params)
from quad_gpebo_control.ros import codec
from quad_gpebo_control.ros import topics as contract
from quad_gpebo_control.ros.lifecycle import print_report
from quad_gpebo_control.ros.loop_node import LoopNode, RCLError
from quad_gpebo_control.ros.qos import loop_qos
from quad_gpebo_control.ros.spin import running, signal_count, stop_signal

from .qos import default_offered_qos, qos_from_rclpy
from .recording import STEP_TOPICS, Drain, Gate, RecorderParams, Recording, StepAcks, default_bag_path, \
    message_class, open_writer, topic_names
from .writer import jazzy_typestore

NODE_NAME = "recorder"
ACK_TOPIC = "recorder/ack"
__all__ = ["RecorderNode", "RecorderParams", "main", "message_class", "default_bag_path", "ACK_TOPIC"]

class RecorderNode(LoopNode):
    """Subscribes raw to the contract topics and writes them to a bag (see the module docstring)."""

    NODE_NAME, LOCAL_SCHEMA, NAMESPACE, DIAGNOSTICS, ERROR_EXIT = NODE_NAME, RecorderParams, None, False, 1

    def setup(self, p: RecorderParams) -> None:
        names, types = topic_names(p.topics), {t.name: t.type for t in contract.ALL_TOPICS}
        self.writer = open_writer(p, self.get_namespace())
        self.get_logger().info(f"recording to {self.writer.path} ({p.storage}, time_source={p.time_source})")
        self._qos = loop_qos(p.depth)  # reliable, keep-last depth, volatile
        acks = StepAcks(self.resolve_topic_name(n) for n in names if p.ack and n in STEP_TOPICS)
        self.rec, self._subs = Recording(self.writer, acks, self._add_topic, self._publish_ack), []
        if acks.newest:
            self._ack_pub, self._ack_msg = self.create_publisher(ClockMsg, ACK_TOPIC, self._qos), ClockMsg()
        self._gate = (p.gate_topic, types[p.gate_topic]) if p.gate_topic and p.gate_topic in names else None
        for name in names:
            if self._gate is None or name != self._gate[0]:
                self._subscribe(name, types[name])
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._flush_timer = self.create_timer(p.flush_interval / 2, self.writer.maybe_flush, clock=steady)
        if self._gate is not None:
            self.gate = Gate(time.monotonic(), p.gate_timeout)
            self._gate_timer = self.create_timer(0.02, self._open_gate, clock=steady)

    def _subscribe(self, name: str, msgtype: str) -> None:
        resolved = self.resolve_topic_name(name)
        self.rec.pending[resolved] = msgtype
        # diagnostics are stamped with each node's own clock (wall time for the plant): like
        # unstamped types, they take the latest loop stamp, so the bag keeps one time base
        if self.params.time_source == "header":
            stamped = msgtype != contract.DIAGNOSTICS.type
            cb = self.rec.callback(resolved, codec.stamp_reader(msgtype, jazzy_typestore()) if stamped else None)
        else:
            cb = self.rec.callback(resolved, now_ns=lambda clock=self.get_clock(): clock.now().nanoseconds)
        self._subs.append(self.create_subscription(message_class(msgtype), resolved, cb, self._qos, raw=True))

    def _open_gate(self) -> None:
        """Subscribe to the gate topic once every other subscription is matched (or on timeout: :class:`Gate`)."""
        names = [s.topic_name for s in self._subs if s.get_publisher_count() < 1
                 and not s.topic_name.endswith(contract.DIAGNOSTICS.name)]
        verdict = self.gate.check(names, time.monotonic())
        if verdict is None:
            return
        if verdict == "timeout":
            self.get_logger().warning(f"no publisher after {self.params.gate_timeout:g} s on {', '.join(names)}")
        self._gate_timer.cancel()
        for name in list(self.rec.pending):  # add the topics now, not on the first message mid-run
            if self.count_publishers(name):
                self._add_topic(name)
        self._subscribe(*self._gate)

    def _publish_ack(self, t: int) -> None:
        self._ack_msg.clock.sec, self._ack_msg.clock.nanosec = divmod(t, 1_000_000_000)
        self._ack_pub.publish(self._ack_msg)

    def _add_topic(self, name: str) -> None:
        msgtype = self.rec.pending.pop(name)
        try:
            profiles = [qos_from_rclpy(i.qos_profile) for i in self.get_publishers_info_by_topic(name)]
        except Exception as exc:  # noqa: BLE001 - the graph query is best effort
            self.get_logger().warning(f"{name}: cannot query publishers' QoS ({exc})")
            profiles = []
        self.writer.add_topic(name, msgtype, profiles or [default_offered_qos()])

    def run(self) -> int:
        """Spin until a signal, drain what was delivered before it (:class:`Drain`), close the bag."""
        executor = self.start_executor(count=False)
        try:
            while running():
                executor.spin_once(timeout_sec=0.1)
            received = self.rec.stats
            drain = Drain(time.monotonic(), self.params.drain_timeout, received.received)
            while drain.more(time.monotonic(), received.received) and signal_count() < 2 and rclpy.ok():
                executor.spin_once(timeout_sec=0.02)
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
            for name in list(self.rec.pending):
                w.add_topic(name, self.rec.pending.pop(name), [default_offered_qos()])
        finally:
            w.close()
        self.get_logger().info("\n".join(self.rec.stats.lines(w.path, w.counts, w.flushes)))
        print_report(dict(node=NODE_NAME, bag=str(w.path), counts=dict(w.counts), messages=sum(w.counts.values())),
                     mark_stop=False)


def main(args=None) -> int:
    """Entry point (``recorder_node``). Returns 0, or 1 on an error."""
    return RecorderNode.main(args)


if __name__ == "__main__":
    sys.exit(main())
