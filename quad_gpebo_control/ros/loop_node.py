"""The node skeleton every node of the project is built on: :class:`LoopNode`.

A node module defines a subclass at module level and sets three class
attributes; the skeleton does the rest, the same way for every node:

* ``NODE_NAME`` (``plant``, ...), ``SCHEMA`` (the typed dataclass of
  :mod:`quad_gpebo_control.params`, or None for the recorder and player, whose
  parameters are all node-local) and ``COUNTS`` (the counter names, in report
  order);
* :meth:`LoopNode.configure` declares the schema's and the node-local
  parameters (:class:`~.parameters.SchemaParameters`: descriptors, strict
  params files, one-line errors), zeroes the counters and calls the
  subclass's :meth:`setup` with the validated dataclass;
* :meth:`reject` counts a refused message (``rejected`` and
  ``rejected_by_reason``) with a throttled warning; :meth:`warn` is the
  same throttled warning alone;
* :meth:`refresh_diagnostics` publishes the counters on ``diagnostics`` at
  most once a second (its level is WARN while a counter of ``WARN_COUNTS``
  is non-zero; ``diagnostics_message`` describes the state);
* :meth:`run` spins until SIGINT / SIGTERM and prints the report
  (``QUAD_GPEBO_REPORT {json}``); the plant overrides it with its schedulers.

``main`` of a node module is ``return NodeClass.main(args)``
(:func:`~.lifecycle.run_node`: DDS defaults, signals, exit codes).
"""

from __future__ import annotations

import time
from typing import Any

from rclpy.event_handler import SubscriptionEventCallbacks
from rclpy.node import Node
from rclpy.qos import QoSPolicyKind

try:
    from rclpy._rclpy_pybind11 import RCLError
except ImportError:  # pragma: no cover - layout of other rclpy versions
    RCLError = RuntimeError  # noqa: N816

from quad_gpebo_control.errors import MessageError
from quad_gpebo_control.params import node_local_specs

from . import topics
from .diagnostics import Diagnostics, Throttle
from .lifecycle import count_publications, log_cpu, print_report, run_node, thread_cpu
from .parameters import SchemaParameters
from .qos import input_qos
from .sched import cpu_set, pin_threads, real_time_policy
from .spin import STOP_POLL, fail, make_executor, running, spin_for

__all__ = ["LoopNode", "RCLError"]

_UNKNOWN_NAME = "_NODE_NAME_UNKNOWN_"  # rmw's node name of an endpoint whose participant's names are not known yet
NAME_WAIT = 2.0  # s: longest wait for a second publisher's node name before the error names its writer only


class LoopNode(Node):
    """Parameters, counters, rejections, diagnostics and the spin loop of one node (module docstring)."""

    NODE_NAME: str = ""
    SCHEMA: type | None = None  # a dataclass of quad_gpebo_control.params (model, gains...), or None
    LOCAL_SCHEMA: type | None = None  # without a SCHEMA: a frozen dataclass of the node-local parameters
    NAMESPACE: str | None = topics.DEFAULT_NAMESPACE
    COUNTS: tuple[str, ...] = ()
    WARN_COUNTS: tuple[str, ...] = ("rejected",)  # any of them non-zero: the diagnostics' level is WARN
    DIAGNOSTICS = True  # publish ``diagnostics`` (the recorder and player do not)
    STEP_COUNT = ""  # the counter whose first increment starts the CPU clock (count_step), and log_cpu's unit
    ERROR_EXIT: int | None = None  # exit code of any QuadGpeboError (run_node's error_exit); None: 2 / 3
    # lockstep: the inputs whose one publisher is the loop's node upstream (single_publisher, watch_publishers)
    OWNED_INPUTS: tuple[str, ...] = ()
    PUBLISHER_CHECK = 0.2  # s between checks of OWNED_INPUTS' publishers (steady clock)

    def __init__(self, **kwargs):
        super().__init__(self.NODE_NAME, namespace=self.NAMESPACE, **kwargs)
        self.pns = 0  # the control period in ns (set by setup): the stamps' unit, for decode
        self.published: dict[str, int] = {}
        self.cpu0 = 0.0  # process CPU time at the first step
        self.threads0: dict[str, float] = {}  # and its threads' (lifecycle.thread_cpu)

    @classmethod
    def main(cls, args=None) -> int:
        """The node's ``main()``: :func:`~.lifecycle.run_node` of this class."""
        return run_node(cls, args, error_exit=cls.ERROR_EXIT)

    # ------------------------------------------------------------ set-up
    def configure(self, args=None) -> None:
        """Declare and validate the parameters, then :meth:`setup` (ConfigError on a bad value)."""
        self.cfg = SchemaParameters(self, self.SCHEMA, self.NODE_NAME, extras=node_local_specs(self.NODE_NAME),
                                    apply=self.apply_params, args=args)
        self._local = self.LOCAL_SCHEMA(**self.cfg.extra_values) if self.LOCAL_SCHEMA is not None else None
        self.counts = dict.fromkeys(self.COUNTS, 0)
        self.rejected_by_reason: dict[str, int] = {}
        self.warn_throttle = Throttle(1.0)
        self.diag = None
        local = {s.name for s in node_local_specs(self.NODE_NAME)}
        # the loop's schedule (the plant, observer and controller have it; the recorder and player do not)
        self.realtime = "timing" in local and self.extra("timing") == "realtime"
        # where the process runs (ros/sched.py): the plant, observer and controller have both parameters
        scheduled = "thread_priority" in local
        self.cpus = cpu_set(self.extra("cpu_affinity")) if scheduled else None  # (a bad CPU is refused now)
        self.thread_priority = int(self.extra("thread_priority")) if scheduled else 0
        self.setup(self.params)
        if self.DIAGNOSTICS:  # (after the node's own publishers, as before the skeleton: the report's order)
            self.diag = Diagnostics(self, self.NODE_NAME)
        self.watch_publishers()

    def watch_publishers(self) -> None:
        """Lockstep, ``single_publisher``: stop (:func:`~.spin.fail`) once an input of ``OWNED_INPUTS`` has
        more than one publisher -- another run on this ROS domain, whose messages would be taken for ours.

        Checked every ``PUBLISHER_CHECK`` s on the steady clock, outside the message callbacks (a graph
        query costs ~50 us); the error names the topic and its publishers (node and writer GUID).
        """
        if not self.OWNED_INPUTS or self.extra("timing") != "lockstep" or not self.extra("single_publisher"):
            return
        from rclpy.clock import Clock, ClockType

        owned = tuple(self.resolve_topic_name(t) for t in self.OWNED_INPUTS)
        seen: dict[str, float] = {}  # topic -> when a second publisher was first seen

        def check() -> None:
            for topic in owned:
                infos = self.get_publishers_info_by_topic(topic)
                if len(infos) > 1:
                    # the writer is discovered before its node's name: give the name up to NAME_WAIT s
                    first = seen.setdefault(topic, time.monotonic())
                    unnamed = any(i.node_name == _UNKNOWN_NAME for i in infos)
                    if unnamed and time.monotonic() - first < NAME_WAIT:
                        continue
                    who = " and ".join(
                        ("a node not yet named" if i.node_name == _UNKNOWN_NAME else
                         i.node_namespace.rstrip("/") + "/" + i.node_name)
                        + f" (writer {bytes(i.endpoint_gid[:12]).hex()})" for i in infos)
                    fail(f"lockstep input {topic} has {len(infos)} publishers: {who}; another run on this ROS "
                         f"domain? (give each its own ROS_DOMAIN_ID, or single_publisher:=false to allow it)")
                    self.destroy_timer(timer)
                    return

        timer = self.create_timer(self.PUBLISHER_CHECK, check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def subscribe_input(self, msg_type, topic: str, callback, depth: int = 10):
        """Subscribe a loop input: raw CDR, :func:`~.qos.input_qos` for this node's ``timing`` (reliable in
        lockstep, best effort in real time).

        In lockstep a publisher that cannot match (one that offers best effort, such as a sensor-data
        publisher) sends this node nothing, and the loop would wait for it forever: a warning names the
        topic, the policy and the two ways out."""
        events = None if self.realtime else SubscriptionEventCallbacks(
            incompatible_qos=lambda status: self._incompatible_input(topic, status))
        return self.create_subscription(msg_type, topic, callback, input_qos(self.realtime, depth), raw=True,
                                        event_callbacks=events)

    def _incompatible_input(self, topic: str, status) -> None:
        try:
            policy = QoSPolicyKind(status.last_policy_kind).name.lower()
        except ValueError:  # a kind this rclpy does not name
            policy = str(status.last_policy_kind)
        self.get_logger().warning(
            f"lockstep input {self.resolve_topic_name(topic)}: a publisher offers QoS this node cannot take "
            f"({policy}), so none of its messages arrive. Lockstep inputs are reliable (a lost sample would "
            f"stall the loop): publish it reliable, or run with timing:=realtime, whose inputs also take "
            f"best-effort publishers")

    @property
    def params(self) -> Any:
        """The current parameters: the SCHEMA dataclass (run-time changes included), else the LOCAL_SCHEMA one."""
        return self.cfg.params if self.SCHEMA is not None else self._local

    def setup(self, params: Any) -> None:
        """Create publishers, subscriptions and the core objects (``params``: :attr:`params`)."""

    def apply_params(self, new: Any, changed: set) -> None:
        """Apply an accepted run-time change of the schema parameters ``changed`` (``new``: all of them).

        Every parameter the schema does not mark read-only must take effect here, as a start-up with ``new``
        would set it; raise ConfigError only for a value the node cannot take (never for a name)."""

    def extra(self, name: str) -> Any:
        """A node-local parameter's value."""
        return self.cfg.extra(name)

    # ------------------------------------------------------------ counters
    def reject(self, reason: str, text: str) -> None:
        """A message refused for ``reason``: counted, and ``rejected {text}`` warned (throttled)."""
        self.counts["rejected"] += 1
        self.rejected_by_reason[reason] = self.rejected_by_reason.get(reason, 0) + 1
        self.warn(f"rejected {text}")

    def decode(self, decoder, msg, what: str):
        """``decoder(msg, self.pns)`` (a ``decode`` of :mod:`.codec`'s table), or None after a
        :meth:`reject` of the message (``rejected {what}: {error}``)."""
        try:
            return decoder(msg, self.pns)
        except MessageError as err:
            self.reject(err.reason, f"{what}: {err}")
            return None

    def warn(self, text: str) -> None:
        """A warning, at most one a second (shared with :meth:`reject`)."""
        if self.warn_throttle():
            self.get_logger().warning(text)

    def count_step(self) -> None:
        """One more step done (the ``STEP_COUNT`` counter); the first starts the CPU clock of :meth:`run`."""
        self.counts[self.STEP_COUNT] += 1
        if self.counts[self.STEP_COUNT] == 1:
            self.cpu0 = time.process_time()
            self.threads0 = thread_cpu()

    # ------------------------------------------------------------ diagnostics
    def diagnostics_warn(self) -> bool:
        return any(self.counts.get(name) for name in self.WARN_COUNTS)

    def diagnostics_message(self) -> str:
        return "running"

    def refresh_diagnostics(self) -> None:
        """Publish the counters if a period has passed since the last time."""
        diag = self.diag
        if diag is not None and diag.next <= time.monotonic():
            diag.counters = dict(self.counts, **{f"rejected_{k}": v for k, v in self.rejected_by_reason.items()})
            diag.warn = self.diagnostics_warn()
            diag.message = self.diagnostics_message()
            diag.publish()

    # ------------------------------------------------------------ run
    def start_executor(self, count: bool = True):
        """The node's executor (node-local ``executor``); ``count``: the publications counted from now on."""
        executor = make_executor(self.extra("executor"))
        executor.add_node(self)
        if count:
            self.published = count_publications(self)
        self.schedule_threads()
        return executor

    def schedule_threads(self) -> None:
        """Every thread of the process on the CPUs of ``cpu_affinity``, and in real time under ``SCHED_FIFO`` at
        ``thread_priority`` (:mod:`.sched`); a refused policy is one warning, and the run goes on under the
        normal one."""
        if self.cpus is not None:
            self.get_logger().info(f"cpu_affinity: {pin_threads(self.cpus)}")
        if self.thread_priority == 0 or not self.realtime:
            return
        done, what = real_time_policy(self.thread_priority)
        if done:
            self.get_logger().info(f"real time: {what}")
        else:
            self.get_logger().warning(f"real time under the normal scheduling policy: {what}")

    def run(self) -> int:
        """Spin until stopped (SIGINT / SIGTERM, between callbacks); then log the CPU cost and print the report."""
        executor = self.start_executor()
        try:
            while running():
                spin_for(executor, STOP_POLL)
                self.refresh_diagnostics()
        finally:
            self.end_of_run()
        return 0

    def end_of_run(self) -> None:
        """Log the CPU cost per step and print the (partial) report."""
        log_cpu(self.get_logger(), self.counts[self.STEP_COUNT], self.STEP_COUNT, self.cpu0, self.threads0)
        print_report(self.report())

    def report_fields(self) -> dict:
        """The node's own report entries (after ``node``, before the counters)."""
        return {}

    def report(self) -> dict:
        """Counts so far (the node runs until stopped, so every report is a partial one)."""
        return dict(node=self.NODE_NAME, **self.report_fields(), counts=dict(self.counts),
                    rejected_by_reason=dict(self.rejected_by_reason), published=dict(self.published))
