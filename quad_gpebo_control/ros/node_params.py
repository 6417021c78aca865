"""What the three nodes share: parameters from a schema, QoS, diagnostics, main().

Parameters
----------
:class:`SchemaParameters` declares every leaf of a schema
(:func:`quad_gpebo_control.params.parameter_specs`) on a node with a
``ParameterDescriptor`` (description with unit, ``FloatingPointRange`` /
``IntegerRange`` where the schema gives bounds, ``read_only``), then builds
the frozen dataclass with :func:`quad_gpebo_control.params.build`. One
validator serves both paths: :func:`~quad_gpebo_control.params.check_value`.

* The on-set-parameters callback is registered *before* declaring (rclpy
  runs it on declared values only then), so a bad ``-p`` override or
  params-file value fails the declaration.
* Float parameters are declared with ``dynamic_typing`` so that ``2`` is
  accepted for a float, as the offline loader accepts it; the callback
  coerces and checks the value (a string for a float is still refused).
* ``--params-file PATH`` given in the ROS arguments is also validated strictly
  with :func:`~quad_gpebo_control.params.read_params_file` +
  :func:`~quad_gpebo_control.params.node_parameters` (``strict=True``), so
  unknown keys are refused instead of silently ignored; ``-p`` overrides of
  names the node does not have are refused too.
* Any failure raises :class:`~quad_gpebo_control.errors.ConfigError`;
  :func:`run_node` prints it as one line ``error: parameter 'NAME': problem;
  allowed: ...`` and returns exit code 2.
* At run time (``ros2 param set``, the ``set_parameters`` services) the
  callback builds a new dataclass with the changes, validates it and hands it
  to the node's ``apply`` hook; a rejected change keeps the old values and
  ``SetParametersResult.reason`` says why.

QoS
---
==========================  =====================================  ==============================
topic                       profile                                why
==========================  =====================================  ==============================
pose, rotor_speeds,         reliable, keep_last 10, volatile       a lost sample would stall the
                            (publishers: keep_last 1000, so a
                            recorder that falls behind does not
                            lose samples)
estimate/odometry,                                                 lockstep loop; depth 10 absorbs
estimate/disturbance,                                              short bursts (in real time a
reference, ground_truth/*                                          longer stall drops the oldest)
``/clock``                  reliable, keep_last 1, volatile        ROS convention is depth 1;
                                                                   reliable matches rclpy's
                                                                   best-effort TimeSource and
                                                                   reliable recorders alike;
                                                                   100 Hz by default (plant
                                                                   ``clock_rate``)
diagnostics                 reliable, keep_last 10, volatile       ROS default
reference (plant, only      reliable, keep_last 100, volatile      evaluation only: never lose one
with ``trace_path``)
==========================  =====================================  ==============================

The loop topics are subscribed with ``raw=True`` and published as bytes
(:mod:`.cdr`): same wire format, a fraction of the Python cost.
"""

from __future__ import annotations

import gc
import math
import os
import sys
import time
from typing import Any, Callable, Iterable, Sequence

from quad_gpebo_control.errors import ConfigError, DivergedError, QuadGpeboError
from quad_gpebo_control.params import (
    EXECUTORS,
    TIMINGS,
    ParamSpec,
    all_parameter_names,
    build,
    check_value,
    node_parameters,
    parameter_specs,
    read_params_file,
    split_local,
)

from . import dds

__all__ = ["SchemaParameters", "loop_qos", "publisher_qos", "clock_qos",
           "params_files_in", "run_node", "spin_until", "spin_for", "make_executor", "Diagnostics", "EXECUTORS",
           "TIMINGS", "Throttle", "log_cpu", "running", "stop_signal", "print_report", "count_publications",
           "REPORT_PREFIX", "STOP_POLL", "InputGate", "publisher_matched"]

REPORT_PREFIX = "QUAD_GPEBO_REPORT "
STOP_POLL = 0.1  # s: the longest a spin slice lasts, i.e. how late a node notices SIGINT / SIGTERM when idle

_FLOAT_MAX = sys.float_info.max
_INT_MAX = 2**63 - 1


PUBLISHER_DEPTH = 1000


def publisher_qos():
    """The loop topics' publishers: as :func:`loop_qos`, but a history of 1000 samples (1 s at 1 kHz).

    A reliable writer drops a sample for a reader that has not acknowledged it
    once ``depth`` newer samples exist; the loop's own readers keep up, but a
    recorder on a busy machine may fall behind by more than 10 for a moment.
    """
    return loop_qos(PUBLISHER_DEPTH)


def loop_qos(depth: int = 10):
    """Reliable, keep-last ``depth``, volatile: the loop topics (see the module table)."""
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.VOLATILE)


def clock_qos():
    """``/clock``: keep-last 1 (ROS convention), reliable (matches best-effort and reliable readers)."""
    return loop_qos(1)


def params_files_in(args: Sequence[str] | None) -> list[str]:
    """The ``--params-file`` paths of the ROS arguments in ``args`` (``sys.argv`` if None)."""
    argv = list(sys.argv if args is None else args)
    files, in_ros = [], False
    for i, token in enumerate(argv):
        if token == "--ros-args":
            in_ros = True
        elif token == "--":
            in_ros = False
        elif in_ros and token == "--params-file" and i + 1 < len(argv):
            files.append(argv[i + 1])
    return files


def _descriptor(spec: ParamSpec):
    from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor

    text = spec.doc + (f" [{spec.unit}]" if spec.unit else "") + f"; allowed: {spec.allowed()}"
    d = ParameterDescriptor(description=text, read_only=spec.read_only)
    if spec.kind in ("float", "floats"):
        d.dynamic_typing = True  # accept integers for floats; check_value coerces
    if spec.low is not None or spec.high is not None:
        if spec.kind == "float":
            d.floating_point_range = [FloatingPointRange(
                from_value=-_FLOAT_MAX if spec.low is None else float(spec.low),
                to_value=_FLOAT_MAX if spec.high is None else float(spec.high), step=0.0)]
        elif spec.kind == "int":
            d.integer_range = [IntegerRange(
                from_value=-_INT_MAX if spec.low is None else int(math.ceil(spec.low)),
                to_value=_INT_MAX if spec.high is None else int(math.floor(spec.high)), step=0)]
    if spec.choices:
        d.additional_constraints = "one of " + ", ".join(spec.choices)
    return d


def _ros_value(value: Any) -> Any:
    return list(value) if isinstance(value, tuple) else value


class SchemaParameters:
    """Declares a schema's parameters on ``node`` and keeps the validated dataclass.

    Parameters
    ----------
    node : rclpy.node.Node
    schema : type or None
        PlantParams, ObserverParams or ControllerParams; None for a node whose parameters are all
        node-local (recorder, player: ``params`` is then None).
    node_name : str
        Name of the node's section in a params file (``plant``, ...).
    extras : node-local parameters (:func:`quad_gpebo_control.params.node_local_specs`), read with :meth:`extra`.
    apply : ``apply(new_params, changed_names)`` called for an accepted
        run-time change; it raises ConfigError to refuse it.
    args : the process arguments (for ``--params-file``; ``sys.argv`` if None).

    Attributes
    ----------
    params : the current dataclass instance.
    """

    def __init__(self, node, schema: type, node_name: str, *, extras: Iterable[ParamSpec] = (),
                 apply: Callable[[Any, set], None] | None = None, args: Sequence[str] | None = None):
        from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException

        self.node = node
        self.schema = schema
        self.apply = apply
        self.specs = {s.name: s for s in parameter_specs(schema)} if schema is not None else {}
        self.extra_specs = {s.name: s for s in extras}
        self._declaring = True
        self._declare_error: ConfigError | None = None
        node.add_on_set_parameters_callback(self._on_set)  # before declaring: see module docstring

        overrides = _check_files_and_overrides(node, node_name, args, set(self.specs) | set(self.extra_specs),
                                               None if schema is None else lambda values: build(schema, values))

        values: dict[str, Any] = {}
        extra_values: dict[str, Any] = {}
        for table, out in ((self.specs, values), (self.extra_specs, extra_values)):
            for name, spec in table.items():
                self._declare_error = None
                try:
                    param = node.declare_parameter(name, _ros_value(spec.default), _descriptor(spec))
                except (InvalidParameterValueException, InvalidParameterTypeException) as err:
                    raise self._declare_error or self._explain(spec, overrides.get(name), err) from None
                out[name] = check_value(spec, param.value)
        self.values = values
        self.extra_values = extra_values
        self.params = build(schema, values) if schema is not None else None
        self._declaring = False

    def _explain(self, spec: ParamSpec, override, err) -> ConfigError:
        value = getattr(override, "value", None)
        try:
            check_value(spec, value)
        except ConfigError as mine:
            return mine
        return ConfigError(spec.name, f"{err}; allowed: {spec.allowed()}")

    def extra(self, name: str) -> Any:
        """Value of a node-local parameter."""
        return self.extra_values[name]

    def _on_set(self, parameters):
        from rcl_interfaces.msg import SetParametersResult

        try:
            if self._declaring:
                for p in parameters:
                    spec = self.specs.get(p.name) or self.extra_specs.get(p.name)
                    if spec is not None:
                        check_value(spec, p.value)
                return SetParametersResult(successful=True)
            candidate, extras, changed = dict(self.values), dict(self.extra_values), set()
            for p in parameters:
                if p.name in self.specs:
                    candidate[p.name] = check_value(self.specs[p.name], p.value)
                    changed.add(p.name)
                elif p.name in self.extra_specs:
                    extras[p.name] = check_value(self.extra_specs[p.name], p.value)
            new = build(self.schema, candidate) if changed else self.params
            if changed and self.apply is not None:
                self.apply(new, changed)
        except ConfigError as err:
            if self._declaring:
                self._declare_error = err
            return SetParametersResult(successful=False, reason=str(err))
        if not self._declaring:
            self.values, self.extra_values, self.params = candidate, extras, new
        return SetParametersResult(successful=True)


def _check_files_and_overrides(node, node_name: str, args, own: set, build_schema=None) -> dict:
    """Strict check of the params files in ``args`` and of the node's overrides; returns the overrides.

    A params file's section for this node may hold only its own parameters (schema or node-local: that is
    what launch_ros writes for ``parameters=[{...}]``); a shared section any node's. Node-local values are
    checked with check_value, schema values by ``build_schema`` (the schema's cross-field checks too).
    ``-p`` overrides of names no node has are typos (a ``/**`` section may hold other nodes' names).
    """
    namespace = node.get_namespace()
    from_files: dict[str, Any] = {}
    for path in params_files_in(args):  # later files win, as in rcl
        from_files.update(node_parameters(read_params_file(path), node_name, namespace, strict=True))
    schema_values, _ = split_local(node_name, from_files)
    if build_schema is not None:
        build_schema(schema_values)
    overrides = getattr(node, "_parameter_overrides", {}) or {}
    known = own | all_parameter_names()
    for name in overrides:
        if name not in known and not name.startswith("qos_overrides."):
            raise ConfigError(name, f"unknown parameter for node '{node_name}'")
    return overrides


def make_executor(kind: str):
    """``events``: rclpy.experimental.EventsExecutor (driven by spin_once); ``single``: SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor()
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor()


def spin_for(executor, seconds: float, future=None) -> None:
    """Process callbacks for ``seconds`` (or until ``future`` completes).

    ``spin_until_future_complete`` keeps the EventsExecutor's loop in C++: about
    35 us less CPU per message than a Python loop of ``spin_once`` calls (which
    cost ~60 us each even when idle). (Its ``spin()`` did not process callbacks
    here.)
    """
    if future is None:
        future = _NEVER[0] if _NEVER else _never()
    executor.spin_until_future_complete(future, timeout_sec=max(0.0, seconds))


_NEVER: list = []


def _never():
    from rclpy.task import Future

    _NEVER.append(Future())
    return _NEVER[0]


def spin_until(executor, done: Callable[[], bool], timeout_sec: float = 0.1,
               deadline: float | None = None) -> bool:
    """``spin_once`` until ``done()`` (True) or the monotonic ``deadline`` / shutdown (False)."""
    while running():
        if done():
            return True
        if deadline is not None:
            left = deadline - time.monotonic()
            if left <= 0:
                return False
            executor.spin_once(timeout_sec=min(timeout_sec, left))
        else:
            executor.spin_once(timeout_sec=timeout_sec)
    return False


def log_cpu(logger, steps: int, what: str, since: float = 0.0) -> None:
    """Log this process's CPU time (user + system) since ``since`` per step, at the end of a run."""
    cpu = time.process_time() - since
    text = f"{steps} {what}; process CPU {cpu:.2f} s" + (f", {cpu / steps * 1e6:.0f} us each" if steps else "")
    import rclpy

    if rclpy.ok():  # (a node stopped by a signal still has its context: see run_node)
        logger.info(text)
    else:  # after SIGINT the context is gone: rclpy would complain that /rosout cannot be published
        print(f"[INFO] [{logger.name}]: {text}", file=sys.stderr, flush=True)


class Throttle:
    """At most one call per ``period`` seconds of wall time (for warnings)."""

    def __init__(self, period: float = 1.0):
        self.period = period
        self.last = -math.inf

    def __call__(self) -> bool:
        now = time.monotonic()
        if now - self.last >= self.period:
            self.last = now
            return True
        return False


def publisher_matched(node, publisher) -> bool:
    """``publisher`` (writer side) is matched with every subscription the graph shows on its topic.

    Delivery of a reliable sample is decided on the writer's side: a writer sends to, and keeps
    until acknowledged, only the readers it has matched. Seeing a subscription in the graph (or a
    reader seeing our writer) does not mean our writer has matched it yet; under load the gap
    was seen to last seconds (issue 12: a listener lost the first 59 estimates).
    """
    return publisher.get_subscription_count() >= node.count_subscribers(publisher.topic_name)


class InputGate:
    """Subscribe to a node's inputs only once its outputs reach their subscribers (``wait_for_subscribers``).

    ``wanted`` > 0: every publisher in ``main`` must be matched with >= ``wanted`` subscriptions,
    and every publisher in ``main`` and ``others`` with every subscription the graph shows on its
    topic (:func:`publisher_matched`; a subscription that never matches, e.g. one asking for an
    incompatible QoS, is waited for at most ``GRAPH_TIMEOUT`` s, then named in a warning); then
    ``open_inputs()`` is called, once. A lockstep plant starts when its pose topic has its
    subscribers, so a node gated this way cannot get the first pose before its own answers are
    sure to reach the next node (and a recorder or another stack listening): the chain plant ->
    observer -> controller is matched writer by writer before step 0. ``wanted`` = 0: the inputs
    open at once (a node used on its own, with a bag, ...).
    """

    PERIOD = 0.02  # s between checks (steady clock)
    GRAPH_TIMEOUT = 5.0  # s: longest wait, once ``wanted`` is met, for subscriptions the graph shows

    def __init__(self, node, wanted: int, main: Sequence, others: Sequence, open_inputs: Callable[[], None]):
        self.node, self.wanted, self.main, self.others = node, int(wanted), tuple(main), tuple(others)
        self.open_inputs = open_inputs
        self.graph_deadline: float | None = None
        if self.wanted <= 0:
            open_inputs()
        else:
            from rclpy.clock import Clock, ClockType

            self.timer = node.create_timer(self.PERIOD, self._check, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def _check(self) -> None:
        if not all(p.get_subscription_count() >= self.wanted for p in self.main):
            return
        node = self.node
        unmatched = [p.topic_name for p in self.main + self.others if not publisher_matched(node, p)]
        if unmatched:
            now = time.monotonic()
            self.graph_deadline = self.graph_deadline or now + self.GRAPH_TIMEOUT
            if now < self.graph_deadline:
                return
            node.get_logger().warning(f"not matched after {self.GRAPH_TIMEOUT:g} s with every subscription "
                                      f"the graph shows on {', '.join(unmatched)}: opening the inputs anyway")
        self.timer.cancel()
        node.destroy_timer(self.timer)
        self.open_inputs()


class Diagnostics:
    """A ``diagnostic_msgs/DiagnosticArray`` of counters, published at most once per ``period`` (wall)."""

    def __init__(self, node, name: str, period: float = 1.0):
        from diagnostic_msgs.msg import DiagnosticArray

        self.node = node
        self.name = name
        self.publisher = node.create_publisher(DiagnosticArray, "diagnostics", loop_qos())
        self.period = period
        self.next = time.monotonic() + period
        self.counters: dict[str, float] = {}
        self.message = "ok"
        self.warn = False

    def maybe_publish(self) -> None:
        if time.monotonic() >= self.next:
            self.publish()

    def publish(self) -> None:
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue

        self.next = time.monotonic() + self.period
        status = DiagnosticStatus(level=DiagnosticStatus.WARN if self.warn else DiagnosticStatus.OK,
                                  name=f"{self.node.get_namespace().rstrip('/')}/{self.name}",
                                  message=self.message, hardware_id="quad_gpebo_control")
        status.values = [KeyValue(key=k, value=f"{v:g}" if isinstance(v, float) else str(v))
                         for k, v in self.counters.items()]
        msg = DiagnosticArray(status=[status])
        msg.header.stamp = self.node.get_clock().now().to_msg()
        self.publisher.publish(msg)


_STOP = {"signal": 0, "count": 0}


def running() -> bool:
    """True until SIGINT / SIGTERM (see :func:`run_node`) or an rclpy shutdown."""
    import rclpy

    return not _STOP["signal"] and rclpy.ok()


def signal_count() -> int:
    """How many SIGINT / SIGTERM the process received (a second one ends a drain at once)."""
    return _STOP["count"]


def stop_signal() -> str | None:
    """Name of the signal that stopped the node (``SIGINT``...), or None."""
    import signal

    return signal.Signals(_STOP["signal"]).name if _STOP["signal"] else None


def print_report(report: dict, mark_stop: bool = True) -> None:
    """The node's end-of-run (or, after a signal, partial) report: ``QUAD_GPEBO_REPORT {json}`` on stdout.

    Plain ``print`` (not the ROS logger), so it works in any state of the context;
    the launcher collects one per node (:attr:`~quad_gpebo_control.launch.supervisor.LaunchResult.reports`).
    """
    import json

    if mark_stop and _STOP["signal"]:
        report = dict(report, stopped_by=stop_signal())
    print(REPORT_PREFIX + json.dumps(report, allow_nan=True), flush=True)


def count_publications(node) -> dict[str, int]:
    """Count every message ``node``'s publishers send, per resolved topic name (for the end-of-run report).

    The launcher compares these with what the recorder wrote: the difference is
    what the recorder missed. Costs ~0.2 us per message.
    """
    counts: dict[str, int] = {}
    for pub in node.publishers:
        name = pub.topic_name
        counts.setdefault(name, 0)

        def publish(msg, _raw=pub.publish, _name=name):
            _raw(msg)
            counts[_name] += 1

        pub.publish = publish
    return counts


def _on_signal(signum, _frame) -> None:
    # never raise here: the handler may run in the middle of a callback (a half-published step)
    import signal

    _STOP["signal"] = _STOP["signal"] or signum
    _STOP["count"] += 1
    if _STOP["count"] >= 2:  # a second signal: the node is stuck somewhere; let the default action end it
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def flush_publishers(node, budget: float = 0.2) -> None:
    """Before a node goes: wait, at most ``budget`` s in all, until its readers acknowledged every sample.

    A reliable sample that a reader has not received yet (it needs a repair) is lost once its writer
    is gone. Seen: a recording launch stopped by SIGINT 0.1 s in, when the observer's first estimates
    had reached the controller but not yet the recorder, which then missed them. A reader that died
    never answers: that costs the budget, once (0.2 s: a repair takes one heartbeat period, 0.1 s in
    our Fast DDS profile, plus a few ms).
    """
    from rclpy.duration import Duration

    deadline = time.monotonic() + budget
    try:
        for publisher in list(node.publishers):
            left = deadline - time.monotonic()
            if left <= 0:
                return
            publisher.wait_for_all_acked(Duration(nanoseconds=int(left * 1e9)))
    except Exception:  # noqa: BLE001 - the context may already be shut down: nothing left to wait for
        return


def run_node(factory: Callable[[], Any], args: Sequence[str] | None = None, *, error_exit: int | None = None) -> int:
    """The shared ``main()``: DDS defaults, init, build the node, run it, clean up.

    ``factory()`` creates the node, ``node.configure(args)`` declares its
    parameters and builds the core objects (ConfigError -> one ``error:``
    line, exit 2; a DivergedError exit 3; with ``error_exit``, as the recorder and player have it, every
    :class:`~quad_gpebo_control.errors.QuadGpeboError` exits with that code); ``node.run()`` spins it
    and returns the exit code.

    Signals: rclpy's own SIGINT handler is not installed
    (``SignalHandlerOptions.NO``). It shut the context down at once, so a
    callback running at that moment (at 1 kHz one nearly always is) failed
    inside ``publish()`` and the EventsExecutor logged ``[FATAL] Exception in
    'subscriptions' callback`` with a traceback. Instead SIGINT and SIGTERM set
    a flag (:func:`running` turns False); the node's loop spins in slices of at
    most :data:`STOP_POLL` s, sees it between callbacks, prints its partial
    report (:func:`print_report`), and the context is shut down here, after
    the executor has stopped. Exit code 0. A second signal gets the default
    action (KeyboardInterrupt / termination) in case a node is stuck.
    """
    dds.apply_dds_defaults()
    import signal

    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    try:
        from rclpy._rclpy_pybind11 import RCLError
    except ImportError:  # pragma: no cover - layout of other rclpy versions
        RCLError = RuntimeError  # noqa: N806

    import threading

    previous = ({s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
                if threading.current_thread() is threading.main_thread() else {})
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    code = 0
    try:
        node = factory()
        node.configure(args)
        # the start-up objects (imports, node) go to the permanent generation: otherwise the first
        # full collection, a few steps into the run, stops the process for ~50-100 ms
        gc.collect()
        gc.freeze()
        profile = os.environ.get("QUAD_GPEBO_PROFILE")  # development aid: cProfile stats per node
        if profile:
            import cProfile

            prof = cProfile.Profile()
            try:
                code = prof.runcall(node.run)
            finally:
                prof.dump_stats(f"{profile}.{node.get_name()}.prof")
        else:
            code = node.run()
    except (ConfigError, DivergedError) as err:
        print(f"error: {err}", file=sys.stderr, flush=True)
        code = error_exit or (2 if isinstance(err, ConfigError) else 3)
    except QuadGpeboError as err:
        if error_exit is None:
            raise
        print(f"error: {err}", file=sys.stderr, flush=True)
        code = error_exit
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except RCLError:
        if rclpy.ok() and not _STOP["signal"]:
            raise
        code = 0
    finally:
        if node is not None:
            flush_publishers(node)
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001 - the context may already be gone
                pass
        rclpy.try_shutdown()
        for sig, handler in previous.items():
            if _STOP["count"] < 2:
                signal.signal(sig, handler)
    return code
