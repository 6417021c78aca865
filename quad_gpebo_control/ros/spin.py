"""Spinning a node in slices, and the stop flag that SIGINT / SIGTERM set (see :func:`~.lifecycle.run_node`).

* :func:`make_executor`: the node-local ``executor`` (``events`` | ``single``).
* :func:`spin_for` / :func:`spin_until`: process callbacks for a time, or until a condition; a node's loop
  spins in slices of at most :data:`STOP_POLL` s, so it sees the stop flag between callbacks.
* :func:`running`, :func:`stop_signal`, :func:`signal_count`: the stop flag (:func:`catch_stop_signals`
  installs the handlers that set it; rclpy's own are not installed).
"""

from __future__ import annotations

import time
from typing import Callable

from quad_gpebo_control.params import EXECUTORS

__all__ = ["EXECUTORS", "STOP_POLL", "make_executor", "spin_for", "spin_until", "Spinner", "running", "signal_count",
           "stop_signal", "stop_error", "fail", "catch_stop_signals", "restore_signals", "tight_timer_slack"]

STOP_POLL = 0.1  # s: the longest a spin slice lasts, i.e. how late a node notices SIGINT / SIGTERM when idle


def make_executor(kind: str, context=None):
    """``events``: rclpy.experimental.EventsExecutor (driven by spin_once); ``single``: SingleThreadedExecutor
    (of ``context``; default: rclpy's default context)."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    from rclpy.executors import SingleThreadedExecutor

    return SingleThreadedExecutor(context=context)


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


class Spinner:
    """An executor and the spin helpers as methods: what a plain run loop (``quad_sim.plant_loop``) is given.

    :meth:`spin` returns early once :meth:`finish` has been called (the run is over).
    """

    def __init__(self, executor, poll: float = 0.05):
        from rclpy.task import Future

        self.executor, self.poll, self.done = executor, poll, Future()

    def spin(self, seconds: float) -> None:
        """:func:`spin_for` ``seconds``, or until :meth:`finish`."""
        spin_for(self.executor, seconds, self.done)

    def spin_once(self, seconds: float) -> None:
        """At most one callback, waiting at most ``seconds``."""
        self.executor.spin_once(timeout_sec=seconds)

    def spin_until(self, done: Callable[[], bool], seconds: float) -> bool:
        """:func:`spin_until` ``done()`` for at most ``seconds`` (slices of ``poll`` s)."""
        return spin_until(self.executor, done, self.poll, time.monotonic() + seconds)

    def finish(self) -> None:
        """The run is over: :meth:`spin` returns at once from now on."""
        self.done.set_result(True)

    @staticmethod
    def running() -> bool:
        return running()


_PR_SET_TIMERSLACK = 29  # <linux/prctl.h>


def tight_timer_slack(ns: int = 1000) -> bool:
    """Let this thread's timed waits end within ``ns`` of their deadline (Linux ``PR_SET_TIMERSLACK``).

    The kernel may defer a normal thread's timed wake-up by its timer slack, 50 us by default, to batch
    wake-ups; the plant's real-time ticks wait in the executor until an absolute deadline, so that slack was
    lateness on every tick. (Threads of a real-time policy, e.g. under ``chrt -f``, have no slack anyway.)
    True when set; False off Linux or if refused.
    """
    import sys

    if not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        return ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_TIMERSLACK, int(ns), 0, 0, 0) == 0
    except (OSError, AttributeError):
        return False


_STOP: dict = {"signal": 0, "count": 0, "error": None}


def running() -> bool:
    """True until SIGINT / SIGTERM (see :func:`~.lifecycle.run_node`), :func:`fail` or an rclpy shutdown."""
    import rclpy

    return not _STOP["signal"] and _STOP["error"] is None and rclpy.ok()


def fail(text: str) -> None:
    """Stop the node as a signal would (between callbacks), with an error: :func:`~.lifecycle.run_node` prints
    ``error: {text}`` and exits 2. The first error is kept."""
    if _STOP["error"] is None:
        _STOP["error"] = text


def stop_error() -> str | None:
    """The text given to :func:`fail`, or None."""
    return _STOP["error"]


def signal_count() -> int:
    """How many SIGINT / SIGTERM the process received (a second one ends a drain at once)."""
    return _STOP["count"]


def stop_signal() -> str | None:
    """Name of the signal that stopped the node (``SIGINT``...), or None."""
    import signal

    return signal.Signals(_STOP["signal"]).name if _STOP["signal"] else None


def _on_signal(signum, _frame) -> None:
    # never raise here: the handler may run in the middle of a callback (a half-published step)
    import signal

    _STOP["signal"] = _STOP["signal"] or signum
    _STOP["count"] += 1
    if _STOP["count"] >= 2:  # a second signal: the node is stuck somewhere; let the default action end it
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)


def catch_stop_signals() -> dict:
    """Install the SIGINT / SIGTERM handlers that set the stop flag (main thread only); the previous handlers."""
    import signal
    import threading

    return ({s: signal.signal(s, _on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
            if threading.current_thread() is threading.main_thread() else {})


def restore_signals(previous: dict) -> None:
    """Put back the handlers :func:`catch_stop_signals` replaced (not after a second signal: the default stays)."""
    import signal

    for sig, handler in previous.items():
        if _STOP["count"] < 2:
            signal.signal(sig, handler)
