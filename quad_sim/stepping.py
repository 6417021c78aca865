"""When the plant integrates which command: the lockstep and real-time schedulers and the watchdog.

Plain classes, no ROS and no clock of their own (the caller passes the times),
used by the plant's run (:mod:`quad_sim.plant_loop`, which the plant node
``quad_sim/ros/plant_node.py`` drives) and testable alone. Each counts what it
did into the ``counts`` dict it is given (the node's report and diagnostics).

* :class:`Lockstep`: integrate step k with the command stamped k, optionally
  only once a :class:`StepGate` has released step k (lossless recording).
* :class:`Realtime`: remember the newest command; a wall-clock schedule of
  ticks integrates whatever is held (:meth:`Realtime.tick`).
* :class:`Watchdog`: no fresh command for ``timeout`` s -> ``hold``, ``hover`` or ``cut``.
* :class:`Trace`: the run as the plant integrated it, written to a ``.npz`` for evaluation without a bag.

A :class:`StepGate` holds the steps back for someone downstream who must have taken step k before the plant
integrates past it (a lossless recorder; its acknowledgements are
:class:`quad_gpebo_control.ros.gate.AckGate`, which the plant node hands in). The plant waits for the gate's
party before it starts, integrates past step k only once the gate released it (the command of step k is held
meanwhile: ``recorder_waits`` counts those steps) and at the end waits for the release of step N. If the party
is no longer there the plant stops waiting for it (warning, ``recorder_lost``). The two counters keep the names
of the report the launcher reads.

``realtime``: after an arming handshake (pose 0 is answered by command 0
before the clock starts: the first message over a new connection can take
tens of milliseconds), a wall-clock schedule at ``control_rate`` (tick k+1
at ``start + (k+1)/control_rate``; a late tick runs at once, so sim time
never slips against the schedule); at each tick the last received command
is held over the period. Counted: ``missed_deadlines`` (ticks run more than one period
late), ``late`` (commands that arrived after their period had been
integrated), ``missing`` (steps whose command never arrived), ``stale_ticks``
(periods integrated with an older command), ``out_of_order``. Watchdog: no
fresh command for ``watchdog.timeout`` s -> ``watchdog.action`` (``hold`` the
last command, ``hover`` speed on all rotors, or ``cut`` = zero) until
commands return.
"""

from __future__ import annotations

from array import array
from typing import Protocol, Sequence

import numpy as np

__all__ = ["StepGate", "Lockstep", "Realtime", "Watchdog", "Trace", "COUNTS"]

COUNTS = (  # the plant's counters, in report order (one layout for both timings)
    "steps", "republished", "duplicate_commands", "future_commands", "rejected", "late", "missing",
    "stale_ticks", "out_of_order", "missed_deadlines", "watchdog_ticks", "recorder_waits",
    "recorder_lost")


class StepGate(Protocol):
    """Who must have taken step k before the plant integrates past it (the lossless recorder's acks)."""

    what: str  # who it waits for, in the plant's log lines

    def released(self, k: int) -> bool: ...  # step k may be integrated past
    def present(self) -> bool: ...  # the party is still there (False: stop waiting for it)


class Lockstep:
    """Lockstep: step ``k`` is integrated with the command stamped ``k``, nothing else.

    Parameters
    ----------
    steps : steps of the run (it ends after integrating step ``steps - 1``).
    gate : a :class:`StepGate`: integrate past step k only once it released k (:meth:`release`); None: no gate.
    counts : the node's counters.

    Attributes
    ----------
    k : the step whose pose was published last (whose command is awaited); the caller advances it.
    finished : the last step was integrated (or the run was stopped); set by the caller.
    held : a command of step k accepted but waiting for the gate to release k.
    """

    def __init__(self, steps: int, gate: StepGate | None, counts: dict):
        self.steps = steps
        self.gate = gate
        self.counts = counts
        self.k = 0
        self.finished = False
        self.held: list | None = None

    def on_command(self, j: int, omega: list) -> tuple[bool, list | None]:
        """Command ``j``: ``(accepted, omega to integrate now or None)`` (held for the gate: None)."""
        if self.finished and j == self.k:  # the answer to the final pose: nothing left to integrate
            return False, None
        if j != self.k or self.finished or self.held is not None:
            self.counts["duplicate_commands" if j <= self.k else "future_commands"] += 1
            return False, None
        if self.gate is not None and not self.gate.released(j):  # not yet taken downstream
            self.held = omega
            self.counts["recorder_waits"] += 1
            return True, None
        return True, omega

    def release(self) -> list | None:
        """The gate may have moved: the held command, if step k is released now."""
        if self.held is not None and (self.gate is None or self.gate.released(self.k)):
            omega, self.held = self.held, None
            return omega
        return None

    def ungate(self) -> list | None:
        """The gate's party is gone: stop gating (counted); the held command, to integrate now."""
        self.counts["recorder_lost"] += 1
        self.gate = None
        omega, self.held = self.held, None
        return omega


class Realtime:
    """Real time: commands are remembered as they come; :meth:`tick` integrates the held one.

    Parameters
    ----------
    steps : steps of the run; period : the control period [s]; hover : the hover speeds (4).
    counts : the node's counters.

    Attributes
    ----------
    k : the step whose pose was published last; cmd, cmd_k, cmd_wall : the newest command, its
    step and its arrival (monotonic s, None before the first); received : per step, 1 once its
    command arrived; published_at : per step, when its pose was published (perf_counter s);
    lateness : per tick, how late it ran [s].
    """

    def __init__(self, steps: int, period: float, hover: Sequence[float], counts: dict):
        self.steps = steps
        self.h = period
        self.counts = counts
        self.k = 0
        self.cmd = list(hover)
        self.cmd_k = -1
        self.cmd_wall: float | None = None
        self.received = bytearray(steps + 1)
        self.published_at = array("d", bytes(8 * (steps + 1)))
        self.lateness: list[float] = []

    def on_command(self, j: int, omega: list, now: float) -> int | None:
        """Command ``j`` at monotonic time ``now``. Returns ``j`` if it is the first answer to an
        already published pose (the caller measures its latency from ``published_at[j]``), else None."""
        first = None
        if 0 <= j < len(self.received):
            if not self.received[j] and j <= self.k:
                first = j
            self.received[j] = 1
        if j <= self.cmd_k:
            self.counts["out_of_order" if j < self.cmd_k else "duplicate_commands"] += 1
            return first
        if j < self.k:
            self.counts["late"] += 1
        elif j > self.k:
            self.counts["future_commands"] += 1
            return first
        self.cmd, self.cmd_k, self.cmd_wall = omega, j, now
        return first

    def deadline(self, start: float) -> float:
        """Monotonic time of the tick that integrates step k (schedule started at ``start``)."""
        return start + (self.k + 1) * self.h

    def tick(self, late_by: float) -> list:
        """A tick ran ``late_by`` s after its deadline: counts it, returns the held command."""
        self.lateness.append(late_by)
        if late_by > self.h:
            self.counts["missed_deadlines"] += 1
        if self.cmd_k != self.k:
            self.counts["stale_ticks"] += 1
        return self.cmd

    def missing(self, upto: int) -> int:
        """Steps before ``upto`` whose command never arrived."""
        return sum(1 for b in self.received[:upto] if not b)


class Watchdog:
    """No fresh command for ``timeout`` s: ``hold`` the last one, ``hover`` speed on all rotors, or ``cut``.

    :meth:`select` returns the speeds to integrate and an event for the log: ``"tripped"`` on the
    first tick without commands, ``"recovered"`` on the first tick with them again, else None.
    """

    def __init__(self, hover: Sequence[float], counts: dict):
        self.hover = list(hover)
        self.counts = counts
        self.active = False

    def select(self, omega: list, since_command: float, timeout: float, action: str) -> tuple[list, str | None]:
        if since_command > timeout:
            self.counts["watchdog_ticks"] += 1
            event = None
            if not self.active:
                self.active = True
                event = "tripped"
            if action == "hover":
                omega = self.hover
            elif action == "cut":
                omega = [0.0] * 4
            return omega, event
        if self.active:
            self.active = False
            return omega, "recovered"
        return omega, None


class Trace:
    """The run for evaluation without a bag (the plant's ``trace_path``), written by :meth:`write`.

    Arrays: ``t`` (N), ``state`` (N+1, 12), ``reference`` (N, 6; NaN where none arrived), ``omega``
    (N, 4, the speeds integrated), ``disturbance`` (N+1, 6, true eta_2), ``latency`` (N, s; lockstep
    only, NaN in real time) and ``rate``.
    """

    def __init__(self, steps: int, state: Sequence[float], disturbance: Sequence[float]):
        self.steps = steps
        self.states = [list(state)]
        self.disturbances = [disturbance]
        self.omega: list = []
        self.reference = np.full((steps, 6), np.nan)

    def step(self, state: Sequence[float], disturbance: Sequence[float]) -> None:
        """The state and true disturbance of the next step."""
        self.states.append(state)
        self.disturbances.append(disturbance)

    def add_reference(self, j: int, reference: Sequence[float]) -> None:
        if 0 <= j < self.steps:
            self.reference[j] = reference

    def complete(self) -> bool:
        """The reference of the last step has arrived."""
        return not np.isnan(self.reference[-1, 0]) if self.steps else True

    def write(self, path, rate: float, latency: Sequence[float] = ()) -> None:
        n = self.steps
        omega = np.full((n, 4), np.nan)
        if self.omega:
            omega[:len(self.omega)] = self.omega
        lat = np.full(n, np.nan)
        if len(latency):
            lat[:len(latency)] = latency
        np.savez(path, t=np.arange(n) / rate, state=np.asarray(self.states, dtype=float), reference=self.reference,
                 omega=omega, disturbance=np.asarray(self.disturbances, dtype=float), latency=lat,
                 rate=np.float64(rate))
