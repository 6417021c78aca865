"""The plant's run, without ROS: :class:`PlantLoop` steps a :class:`~.plant.Plant` by its scheduler.

The plant node (``quad_sim/ros/plant_node.py``) decodes the messages
and hands them here (:meth:`PlantLoop.on_command`; :meth:`PlantLoop.on_release` when its step gate may have
moved); it gives the loop its I/O as an object with the methods of :class:`PlantIO`
(publish a step, spin the executor, diagnostics) and, for a lossless recording, a
:class:`~.stepping.StepGate`.
The rest is here, testable with a fake I/O:

* ``lockstep`` (:meth:`PlantLoop.run_lockstep`): publish step k, wait for its
  command (:class:`~.stepping.Lockstep`), integrate, publish step k+1; if no
  command arrives for ``resend_after`` s of wall time (the plant's node-local
  parameter, default :data:`RESEND_AFTER`) the current pose is published again
  (the other nodes answer a duplicate stamp with their cached output). A step
  held by the gate is not a lost command: the loop asks whether the gate's
  party is gone instead.
* ``realtime`` (:meth:`PlantLoop.run_realtime`): the arming handshake, the
  wall-clock schedule (:class:`~.stepping.Realtime`) and the watchdog
  (:class:`~.stepping.Watchdog`).
* the end of the run (:meth:`PlantLoop.finish`: the last reference for the
  trace, the gate's release of step N), the report (:meth:`PlantLoop.report`)
  and its log lines (:meth:`PlantLoop.done_line`,
  :meth:`PlantLoop.interrupted_line`).

A vehicle whose state is no longer finite ends the run with
:class:`~quad_gpebo_control.errors.DivergedError` (one line, exit 3), raised
by the run loop, never in a subscription callback.
"""

from __future__ import annotations

import math
import time
from typing import Callable, Protocol, Sequence

import numpy as np

from quad_gpebo_control.errors import DivergedError

from .plant import Plant
from .stepping import Lockstep, Realtime, StepGate, Trace, Watchdog

__all__ = ["PlantLoop", "PlantIO", "Spinner", "percentiles", "RESEND_AFTER", "GATE_FINAL_WAIT"]

RESEND_AFTER = 1.0  # s of wall time without a command before the current pose is sent again (default)
GATE_FINAL_WAIT = 30.0  # s of wall time the plant waits for the gate to release the final step
GRAPH_SETTLE = 0.3  # s to let the other nodes' endpoints match each other once the graph is complete


class PlantIO(Protocol):
    """What :class:`PlantLoop` needs from the node: its messages and diagnostics."""

    def publish_pose(self, k: int, state: list) -> None: ...  # step k's pose (the loop's critical path)
    def publish_rest(self, k: int, state: list, eta: list) -> None: ...  # step k's clock, ground truth, views
    def republish(self) -> None: ...  # the last pose again
    def refresh_diagnostics(self) -> None: ...  # publish the counters if it is time
    def warn(self, text: str) -> None: ...  # a throttled warning


class Spinner(Protocol):
    """What :class:`PlantLoop` needs to spin the node (``quad_gpebo_control.ros.spin.Spinner``)."""

    def spin(self, seconds: float) -> None: ...  # process callbacks for ``seconds``, or until :meth:`finish`
    def spin_once(self, seconds: float) -> None: ...  # process at most one callback
    def spin_until(self, done: Callable[[], bool], seconds: float) -> bool: ...  # until done() (True), or seconds
    def finish(self) -> None: ...  # the run is over: :meth:`spin` returns at once
    def running(self) -> bool: ...  # False once the process was told to stop


def percentiles(values: Sequence[float]) -> dict:
    """p50, p99 and max of ``values`` [s], in ms (NaN for none)."""
    if not len(values):
        return {"p50": math.nan, "p99": math.nan, "max": math.nan}
    a = np.asarray(values, dtype=float) * 1e3
    return {"p50": float(np.percentile(a, 50)), "p99": float(np.percentile(a, 99)), "max": float(a.max())}


class PlantLoop:
    """One run of the plant: scheduler, watchdog, trace, latency, wall and CPU clocks (module docstring).

    Parameters
    ----------
    plant : the simulated vehicle; rate : control rate [Hz]; steps : steps of the run.
    lockstep : the timing (else real time); gate : lockstep, a :class:`~.stepping.StepGate` to wait for (or None).
    watchdog : returns the current ``WatchdogParams`` (``timeout``, ``action``; run-time changes apply).
    counts : the node's counters (:data:`~.stepping.COUNTS`); io : the node (:class:`PlantIO`).
    spinner : a :class:`Spinner`, set by the node before :meth:`wait_for_graph` (its executor starts then).
    log : a logger (``info``, ``warning``); trace : fill a :class:`~.stepping.Trace` (:attr:`trace`).
    """

    def __init__(self, plant: Plant, rate: float, steps: int, lockstep: bool, gate: StepGate | None,
                 watchdog: Callable, counts: dict, io: PlantIO, log, trace: bool = False,
                 resend_after: float = RESEND_AFTER):
        self.plant, self.rate, self.steps, self.lockstep = plant, rate, steps, lockstep
        self.resend_after = resend_after
        self.counts, self.io, self.log = counts, io, log
        self.trace = Trace(steps, plant.state, plant.lumped_disturbance()) if trace else None
        self.gated = lockstep and gate is not None
        self.hover = [float(plant.body.hover_speed())] * 4
        self.sched = Lockstep(steps, gate, counts) if lockstep else Realtime(steps, 1.0 / rate, self.hover, counts)
        self.watchdog = Watchdog(self.hover, counts)
        self.watchdog_params = watchdog
        self.spinner: Spinner | None = None
        self.diverged: DivergedError | None = None  # lockstep: raised by the run loop, not in a callback
        self.t_pub = 0.0
        self.last_pub_wall = time.monotonic()
        self.latency: list[float] = []  # s from publishing pose k to receiving command k
        self.wall_start: float | None = None
        self.cpu_start: float | None = None
        self.wall: float | None = None

    # ------------------------------------------------------------ one step
    def publish_step(self) -> None:
        """Publish step k: pose first (the loop's critical path), then the rest."""
        k, st = self.sched.k, self.plant.state
        if not math.isfinite(sum(st)):  # the vehicle diverged: end the run with one line, not a traceback
            raise DivergedError(f"the simulated vehicle diverged at step {k} (t = {k / self.rate:g} s): "
                                "its state is no longer finite")
        self.io.publish_pose(k, st)
        self.t_pub = time.perf_counter()
        if not self.lockstep:
            self.sched.published_at[k] = self.t_pub
        eta = self.plant.lumped_disturbance()
        self.io.publish_rest(k, st, eta)
        if k and self.trace is not None:
            self.trace.step(st, eta)
        self.last_pub_wall = time.monotonic()

    def step(self, omega) -> None:
        """Integrate step k with ``omega``, publish step k+1."""
        if self.trace is not None:
            self.trace.omega.append(omega)
        self.plant.step(omega)
        self.sched.k += 1
        self.counts["steps"] = self.sched.k
        self.publish_step()

    def republish(self) -> None:
        self.counts["republished"] += 1
        self.io.republish()
        self.last_pub_wall = time.monotonic()

    # ------------------------------------------------------------ inputs
    def on_command(self, j: int, omega: list) -> None:
        """The command stamped step ``j`` (decoded)."""
        if self.lockstep:
            accepted, omega = self.sched.on_command(j, omega)
            if accepted:
                self.latency.append(time.perf_counter() - self.t_pub)
            if omega is not None:
                self._advance(omega)
            return
        first = self.sched.on_command(j, omega, time.monotonic())  # realtime: the tick integrates it
        if first is not None:
            self.latency.append(time.perf_counter() - self.sched.published_at[first])

    def on_release(self) -> None:
        """The step gate may have released step k (the node calls this on an acknowledgement)."""
        omega = self.sched.release()
        if omega is not None:
            self._advance(omega)

    def gate_gone(self) -> bool:
        """Lockstep with a gate whose party is no longer there: stop waiting for it (warned, counted; the
        held command is integrated now). True if that happened now."""
        gate = self.sched.gate if self.lockstep else None
        if gate is None or gate.present():
            return False
        self.log.warning(f"{gate.what} is gone at step {self.sched.k}: no longer waiting for it")
        omega = self.sched.ungate()
        if omega is not None:
            self._advance(omega)
        return True

    def _advance(self, omega) -> None:
        """Lockstep: integrate step k with its command, publish step k+1 (in a subscription callback:
        a diverged vehicle is kept for the run loop to raise)."""
        try:
            self.step(omega)
        except DivergedError as err:
            self.diverged = err
            self.sched.finished = True
            self.spinner.finish()
            return
        if self.sched.k >= self.steps:
            self.sched.finished = True
            self.spinner.finish()

    # ------------------------------------------------------------ the run
    def wait_for_graph(self, ready: Callable[[], bool]) -> bool:
        """Spin until ``ready()`` (every topic matched), then :data:`GRAPH_SETTLE` s; False if stopped first."""
        self.log.info(f"{'lockstep' if self.lockstep else 'realtime'}: {self.steps} steps at {self.rate:g} Hz; "
                      "waiting for the observer and controller")
        while not self.spinner.spin_until(ready, 5.0):
            if not self.spinner.running():
                return False
            self.log.info("still waiting for pose subscribers / rotor_speeds publisher ...")
        self.spinner.spin_until(lambda: False, GRAPH_SETTLE)
        self.log.info("all topics matched: starting")
        return True

    def run(self) -> None:
        """The run, from the graph's match; returns when it is done or the process is stopping."""
        self.wall_start = time.monotonic()
        self.cpu_start = time.process_time()
        if self.lockstep:
            self.run_lockstep()
        else:
            self.run_realtime()
        self.wall = time.monotonic() - self.wall_start

    def run_lockstep(self) -> None:
        io, spinner, lock = self.io, self.spinner, self.sched
        self.publish_step()
        while spinner.running() and not lock.finished:
            spinner.spin(0.1)
            if lock.held is not None:  # waiting for the gate, not for a lost command
                self.gate_gone()
            elif time.monotonic() - self.last_pub_wall > self.resend_after and not lock.finished:
                io.warn(f"no rotor_speeds for step {lock.k} after {self.resend_after:g} s: publishing its pose "
                        "again")
                self.republish()
            io.refresh_diagnostics()
        if self.diverged is not None:
            raise self.diverged

    def run_realtime(self) -> None:
        # arming: step 0 is a lockstep handshake, so every connection has carried one message (the
        # first one over a new connection can take tens of ms) before the wall-clock schedule starts
        io, spinner, rt = self.io, self.spinner, self.sched
        self.publish_step()
        while spinner.running() and rt.cmd_k < 0:
            spinner.spin_once(0.1)
            if time.monotonic() - self.last_pub_wall > self.resend_after:
                self.republish()
        start = self.wall_start = rt.cmd_wall = time.monotonic()
        self.cpu_start = time.process_time()
        while spinner.running() and rt.k < self.steps:
            deadline = rt.deadline(start)
            now = time.monotonic()
            while now < deadline:
                spinner.spin(deadline - now)
                now = time.monotonic()
            wd = self.watchdog_params()
            omega, event = self.watchdog.select(rt.tick(now - deadline), now - rt.cmd_wall, wd.timeout, wd.action)
            if event == "tripped":
                self.log.warning(f"watchdog: no fresh command for {wd.timeout:g} s at step {rt.k}: {wd.action}")
            elif event == "recovered":
                self.log.info(f"watchdog: commands are back at step {rt.k}")
            self.step(omega)
            io.refresh_diagnostics()
        self.counts["missing"] = rt.missing(self.steps)

    def finish(self) -> None:
        """Let the final messages (and the last reference) reach their readers; the gate's release of step N."""
        if self.trace is not None:
            self.spinner.spin_until(self.trace.complete, 1.0)
        if self.lockstep and self.sched.gate is not None:  # the release of the final step (its command too)
            gate = self.sched.gate
            self.spinner.spin_until(lambda: gate.released(self.steps) or self.gate_gone(), GATE_FINAL_WAIT)

    # ------------------------------------------------------------ report
    def report(self, **node_fields) -> dict:
        """The report of the steps run so far (``node_fields``: the node's counters, after ``counts``)."""
        steps = self.sched.k
        self.counts["steps"] = steps
        rep = dict(node="plant", timing="lockstep" if self.lockstep else "realtime", rate=self.rate, steps=steps,
                   wall_s=self.wall, cpu_s=time.process_time() - self.cpu_start,
                   cycles_per_s=steps / self.wall if self.wall > 0 else math.nan,
                   latency_ms=percentiles(self.latency), counts=dict(self.counts), **node_fields)
        if not self.lockstep:
            rep["lateness_ms"] = percentiles([max(v, 0.0) for v in self.sched.lateness])
        return rep

    def stopped(self) -> None:
        """Stopped by a signal: the clocks and counters of the partial run (for :meth:`report`)."""
        if self.wall is None:
            self.wall = time.monotonic() - self.wall_start if self.wall_start is not None else 0.0
        if self.cpu_start is None:
            self.cpu_start = time.process_time()
        if not self.lockstep:
            self.counts["missing"] = self.sched.missing(self.sched.k)

    def end(self, rep: dict, trace_path: str) -> str:
        """Write the trace (if any; the latency of each step only in lockstep: in real time they do not pair one
        to one); the log line of the finished run."""
        if self.trace is not None:
            self.trace.write(trace_path, self.rate, self.latency if self.lockstep else ())
        return self.done_line(rep)

    def interrupted_line(self, why: str) -> str:
        k, c = self.sched.k, self.counts
        return (f"{why}: interrupted at step {k} of {self.steps} ({k / self.rate:g} s of {self.steps / self.rate:g} "
                f"s simulated, {self.wall:.2f} s wall); watchdog ticks {c['watchdog_ticks']}, missed deadlines "
                f"{c['missed_deadlines']}, late {c['late']}, missing {c['missing']}, rejected {c['rejected']}")

    def done_line(self, rep: dict) -> str:
        lat, c = rep["latency_ms"], self.counts
        extra = f"; watchdog ticks {c['watchdog_ticks']}"
        if not self.lockstep:
            extra += (f", missed deadlines {c['missed_deadlines']}, late {c['late']}, missing "
                      f"{c['missing']}, stale ticks {c['stale_ticks']}")
        elif self.gated:
            extra += f", steps held by the gate {c['recorder_waits']}"
        return (f"done: {rep['steps']} steps in {rep['wall_s']:.2f} s wall, {rep['cycles_per_s']:.0f} cycles/s; "
                f"pose->rotor_speeds latency p50 {lat['p50']:.3f} ms, p99 {lat['p99']:.3f} ms{extra}")
