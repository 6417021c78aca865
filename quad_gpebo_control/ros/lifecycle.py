"""A node's life: :func:`run_node` (the shared ``main()``), its report line, and what it flushes at exit.

* :func:`run_node`: DDS defaults, init, configure, run, exit codes, clean-up (signals: :mod:`.spin`).
* :func:`print_report`: the end-of-run line ``QUAD_GPEBO_REPORT {json}`` the launcher parses.
* :func:`count_publications`, :func:`log_cpu`: what goes into it.
* :func:`flush_publishers`: before a node goes, its readers acknowledge what it sent.
"""

from __future__ import annotations

import gc
import os
import sys
import time
from typing import Any, Callable, Sequence

from quad_gpebo_control.blas import single_threaded_blas
from quad_gpebo_control.errors import ConfigError, DivergedError, QuadGpeboError

from . import dds
from .spin import catch_stop_signals, restore_signals, stop_error, stop_signal

__all__ = ["run_node", "print_report", "count_publications", "fast_publish", "log_cpu", "thread_cpu",
           "flush_publishers", "die_with_supervisor",
           "REPORT_PREFIX", "SUPERVISOR_VARIABLE"]

REPORT_PREFIX = "QUAD_GPEBO_REPORT "

SUPERVISOR_VARIABLE = "QUAD_GPEBO_SUPERVISOR_PID"
"""The launcher's pid, in the environment of the nodes it starts (:mod:`quad_sim.launch.supervisor`)."""

_PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def die_with_supervisor(environ=os.environ) -> bool:
    """If a launcher started this process (``QUAD_GPEBO_SUPERVISOR_PID``), get SIGTERM when it dies.

    ``prctl(PR_SET_PDEATHSIG, SIGTERM)``: the kernel signals this process when its parent goes, even by
    SIGKILL, and the stop flag (:mod:`.spin`) ends the node cleanly (partial report, shared memory
    removed). If the parent is already gone (it died before this call), the SIGTERM is sent at once.
    Returns True when armed; False without the variable or off Linux.
    """
    import ctypes
    import signal

    text = environ.get(SUPERVISOR_VARIABLE, "").strip()
    if not text.isdigit() or not sys.platform.startswith("linux"):
        return False
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(_PR_SET_PDEATHSIG, int(signal.SIGTERM), 0, 0, 0) != 0:
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != int(text):  # orphaned before the request took effect
        os.kill(os.getpid(), signal.SIGTERM)
    return True


def thread_cpu() -> dict[str, float]:
    """CPU seconds (user + system) of this process's threads since they started, by kind: ``main`` (rclpy's
    callbacks run there), ``dds`` (Fast DDS's ``dds.*`` threads: receive, events, shared memory), ``other``.
    Empty where ``/proc/self/task`` cannot be read."""
    out: dict[str, float] = {}
    tick = os.sysconf("SC_CLK_TCK")
    try:
        tasks = os.listdir("/proc/self/task")
    except OSError:
        return out
    for tid in tasks:
        try:
            with open(f"/proc/self/task/{tid}/stat") as f:
                fields = f.read().rsplit(")", 1)[1].split()
            with open(f"/proc/self/task/{tid}/comm") as f:
                name = f.read().strip()
        except OSError:
            continue
        kind = "main" if int(tid) == os.getpid() else "dds" if name.startswith("dds.") else "other"
        out[kind] = out.get(kind, 0.0) + (int(fields[11]) + int(fields[12])) / tick  # utime, stime
    return out


def log_cpu(logger, steps: int, what: str, since: float = 0.0, threads_since: dict | None = None) -> None:
    """Log this process's CPU time (user + system) since ``since`` per step, at the end of a run, and how it
    splits over the threads (:func:`thread_cpu`, minus ``threads_since``) -- rclpy's callbacks run in ``main``."""
    cpu = time.process_time() - since
    text = f"{steps} {what}; process CPU {cpu:.2f} s" + (f", {cpu / steps * 1e6:.0f} us each" if steps else "")
    if steps:
        before = threads_since or {}
        split = {k: (v - before.get(k, 0.0)) / steps * 1e6 for k, v in thread_cpu().items()}
        if split:
            text += " (" + ", ".join(f"{k} {v:.0f}" for k, v in sorted(split.items())) + " us each by thread)"
    import rclpy

    if rclpy.ok():  # (a node stopped by a signal still has its context: see run_node)
        logger.info(text)
    else:  # after SIGINT the context is gone: rclpy would complain that /rosout cannot be published
        print(f"[INFO] [{logger.name}]: {text}", file=sys.stderr, flush=True)


def print_report(report: dict, mark_stop: bool = True) -> None:
    """The node's end-of-run (or, after a signal, partial) report: ``QUAD_GPEBO_REPORT {json}`` on stdout.

    Plain ``print`` (not the ROS logger), so it works in any state of the context;
    the launcher collects one per node (:attr:`~quad_sim.launch.supervisor.LaunchResult.reports`).
    """
    import json

    stopped_by = stop_signal() if mark_stop else None
    if stopped_by:
        report = dict(report, stopped_by=stopped_by)
    print(REPORT_PREFIX + json.dumps(report, allow_nan=True), flush=True)


def count_publications(node) -> dict[str, int]:
    """Count every message ``node``'s publishers send, per resolved topic name (for the end-of-run report),
    and give each publisher the hot path's ``publish`` (:func:`fast_publish`).

    The launcher compares these with what the recorder wrote: the difference is
    what the recorder missed. Costs ~0.2 us per message.
    """
    counts: dict[str, int] = {}
    for pub in node.publishers:
        name = pub.topic_name
        counts.setdefault(name, 0)
        pub.publish = fast_publish(pub, counts, name)
    return counts


def fast_publish(pub, counts: dict[str, int], name: str) -> Callable[[Any], None]:
    """``pub.publish`` for the loop: CDR ``bytes`` straight to rclpy's C++ publisher, and only if a reader is
    matched (on a volatile topic; other durabilities always write); every message counted in ``counts[name]``
    (offered on the topic, read or not).

    rclpy's ``Publisher.publish`` (a ``with handle`` and type checks around ``publish_raw``) and its
    counting wrapper cost ~3 us of Python per message; a raw sample with no matched reader on a volatile
    topic reaches nobody, now or later, so not writing it changes nothing on the wire (a reader matched
    later gets the samples written after it matched, as before). Message objects (diagnostics) take
    rclpy's path. Without rclpy's private ``_Publisher__publisher`` (another rclpy), rclpy's path for all.
    """
    handle = getattr(pub, "_Publisher__publisher", None)
    slow = pub.publish
    if handle is None or not hasattr(handle, "publish_raw") or not hasattr(handle, "get_subscription_count"):
        def publish(msg) -> None:
            slow(msg)
            counts[name] += 1
        return publish
    publish_raw, matched = handle.publish_raw, handle.get_subscription_count
    from rclpy.qos import DurabilityPolicy

    if pub.qos_profile.durability != DurabilityPolicy.VOLATILE:  # a late reader may get what is written now
        def matched() -> bool:
            return True

    def publish(msg) -> None:
        if type(msg) is bytes:
            if matched():
                publish_raw(msg)
        else:
            slow(msg)
        counts[name] += 1

    return publish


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
    a flag (:func:`~.spin.running` turns False); the node's loop spins in slices of at
    most :data:`~.spin.STOP_POLL` s, sees it between callbacks, prints its partial
    report (:func:`print_report`), and the context is shut down here, after
    the executor has stopped. Exit code 0. A second signal gets the default
    action (KeyboardInterrupt / termination) in case a node is stuck.
    """
    dds.apply_dds_defaults()
    single_threaded_blas()  # the loop's other nodes need these cores (quad_gpebo_control/blas.py)
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.signals import SignalHandlerOptions

    try:
        from rclpy._rclpy_pybind11 import RCLError
    except ImportError:  # pragma: no cover - layout of other rclpy versions
        RCLError = RuntimeError  # noqa: N806

    previous = catch_stop_signals()
    die_with_supervisor()  # a launcher that dies (even by SIGKILL) takes its nodes with it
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
        if stop_error() is not None:  # the node stopped itself (spin.fail): a second publisher on an input...
            print(f"error: {stop_error()}", file=sys.stderr, flush=True)
            code = error_exit or 2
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
        if rclpy.ok() and not stop_signal():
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
        restore_signals(previous)
    return code
