"""Pairing messages by step stamp, and the stale-estimate fallback: plain classes, no ROS.

The observer and controller nodes decode a message into ``(k, values)``
(:mod:`.codec`) and hand it here; these classes decide what to compute
for which step and count what they did, exactly as the nodes' callbacks did
when the logic lived in them. They know neither rclpy nor the core: the node
passes callables for the work (``estimate``, ``repeat``, ``reject``, ``warn``).

* :class:`PoseCommandPairing` (observer): the estimate at pose ``k`` needs the
  command stamped ``k - 1`` (and, for ``observer.rotor_speeds: measured``, the rotors'
  measured speeds stamped ``k``); poses wait for them (lockstep) or take the newest
  older ones (realtime, or a lost message).
* :class:`EstimatePairing` (controller): ``estimate/odometry`` and
  ``estimate/disturbance`` of the same step make one control step; with a pose
  time base (realtime) estimates older than ``timeout`` are stale.

The controller's safe behaviours (all counted on ``diagnostics``), decided by
:class:`EstimatePairing` (:meth:`~EstimatePairing.compute`, :meth:`~EstimatePairing.on_pose`):

* A command is never non-finite: if the law yields a non-finite speed, or
  the estimate of a step was unusable (non-finite, wrong frame), the hover
  speed ``sqrt(m g / (4 C_T))`` is sent on all rotors for that step
  (``fallback_steps``). In lockstep this also keeps the loop alive.
* Stale estimates (``timing: realtime``): when a pose arrives and the newest
  estimate is more than ``estimate_timeout`` older (by stamps, i.e. sim
  time), the hover speed is sent for that pose's step (``stale_steps``),
  until estimates return; then the law resumes (its command filter continues
  from where it stopped). Estimates that arrive more than ``estimate_timeout``
  behind the newest pose (a backlog after a stall) are dropped
  (``stale_estimates``). In lockstep the plant waits for every command, so
  estimates cannot go stale.
* A repeated estimate stamp is answered with the cached command and
  reference (idempotent); older stamps are rejected.
"""

from __future__ import annotations

import math
from collections import deque
from typing import Any, Callable, Protocol

__all__ = ["PoseCommandPairing", "EstimatePairing", "ControllerIO", "NEW", "DUPLICATE", "OLD", "classify"]

NEW, DUPLICATE, OLD = "new", "duplicate", "old"


def classify(k: int, last: int | None) -> str:
    """``k`` against the last step handled: :data:`NEW`, :data:`DUPLICATE` (the same) or :data:`OLD`."""
    if last is None or k > last:
        return NEW
    return DUPLICATE if k == last else OLD


class PoseCommandPairing:
    """The observer's pairing of pose ``k`` with the command held before it (stamped ``k - 1``).

    Parameters
    ----------
    lockstep : wait for the exact command (else: process at once with the newest older one).
    estimate : ``estimate(k, y, omega, measured)``: run the observer on pose ``k`` (``omega`` None resets it;
        ``measured`` the rotors' speeds stamped ``k``, None unless ``measured``).
    repeat : called for a repeat of the last processed pose (answer with the cached estimate).
    reject : ``reject(reason, text)`` for an out-of-order pose.
    warn : ``warn(text)`` for a lost command in lockstep (the caller throttles it).
    counts : the node's counters; ``duplicates``, ``held_commands``, ``gaps`` are counted here.
    command_memory : commands kept; max_pending : poses waiting before the oldest one's command is taken as lost.
    measured : pose ``k`` also waits for the measured rotor speeds stamped ``k`` (:meth:`on_measured`); a lost
        one is replaced by the newest older one, or the command (``held_measured``).
    """

    def __init__(self, lockstep: bool, estimate: Callable, repeat: Callable[[], None],
                 reject: Callable[[str, str], None], warn: Callable[[str], None], counts: dict, *,
                 command_memory: int = 64, max_pending: int = 32, measured: bool = False):
        self.lockstep = lockstep
        self.estimate, self.repeat, self.reject, self.warn = estimate, repeat, reject, warn
        self.counts = counts
        self.command_memory = command_memory
        self.max_pending = max_pending
        self.last_k: int | None = None  # last pose processed
        # lockstep: poses waiting for the command held before them, oldest first. With the plant
        # at most one waits; a replayed bag may deliver pose k+1 before command k-1 arrives
        self.pending: deque[tuple[int, list]] = deque()
        self.commands: dict[int, list] = {}
        self.wants_measured = measured
        self.measured: dict[int, list] = {}

    def on_pose(self, k: int, y: list, unwrap: Callable[[list], None]) -> None:
        """Pose ``k`` (already decoded); ``unwrap(y)`` makes its yaw continuous once it is accepted."""
        last = self.last_k
        kind = classify(k, last)
        if kind == DUPLICATE:
            self.counts["duplicates"] += 1
            self.repeat()
            return
        if kind == OLD:
            self.reject("out_of_order", f"pose {k}: already at {last}")
            return
        pending = self.pending
        if pending and k == pending[-1][0]:  # the plant republished: the command we wait for was lost
            while pending:
                self._process(*pending.popleft(), hold=True)
            return
        if pending and k < pending[-1][0]:
            self.reject("out_of_order", f"pose {k}: pose {pending[-1][0]} is waiting")
            return
        unwrap(y)
        if self.last_k is None and not pending:
            self._process(k, y, hold=False)
        elif not self.lockstep:
            self._process(k, y, hold=True)
        else:
            pending.append((k, y))
            self._drain()
            while len(pending) > self.max_pending:  # the oldest pose's command was lost
                self._process(*pending.popleft(), hold=True)
                self._drain()

    def on_command(self, j: int, omega: list) -> None:
        """Command ``j`` (already decoded): remember it, estimate the poses it completes."""
        self._remember(self.commands, j, omega)

    def on_measured(self, j: int, speeds: list) -> None:
        """The rotors' measured speeds stamped ``j`` (already decoded): remember them, estimate what they complete."""
        self._remember(self.measured, j, speeds)

    def _remember(self, store: dict, j: int, values: list) -> None:
        """``store[j] = values`` (the oldest half dropped beyond ``command_memory``), then :meth:`_drain`."""
        store[j] = values
        if len(store) > self.command_memory:
            for old in sorted(store)[:-self.command_memory // 2]:
                del store[old]
        self._drain()

    def _drain(self) -> None:
        """Estimate, in order, every waiting pose whose held command (and measured speeds) have arrived."""
        pending = self.pending
        while pending:
            k = pending[0][0]
            omega = self.commands.get(k - 1)
            if omega is None or (self.wants_measured and k not in self.measured):
                return
            k, y = pending.popleft()
            self._process(k, y, omega=omega)

    def _held(self, k: int):
        older = [j for j in self.commands if j < k]
        return self.commands[max(older)] if older else None

    def _process(self, k: int, y: list, *, omega=None, hold: bool = False) -> None:
        if hold and self.last_k is not None:
            omega = self.commands.get(k - 1)
            if omega is None:
                omega = self._held(k)
                self.counts["held_commands"] += 1
                if self.lockstep:  # in realtime a late command is routine
                    self.warn(f"no command for step {k - 1}: using the newest older one"
                              if omega is not None else f"no command before step {k}: observer reset")
        measured = None
        if self.wants_measured and omega is not None:
            measured = self.measured.get(k)
            if measured is None:  # lost or late: the newest older report, else the command
                older = [j for j in self.measured if j < k]
                measured = self.measured[max(older)] if older else omega
                self.counts["held_measured"] = self.counts.get("held_measured", 0) + 1
            for old in [j for j in self.measured if j < k]:
                del self.measured[old]
        if self.last_k is not None and k != self.last_k + 1:
            self.counts["gaps"] += 1
        self.estimate(k, y, omega, measured)
        self.commands.pop(k - 2, None)
        self.last_k = k


class ControllerIO(Protocol):
    """What :class:`EstimatePairing` needs from the controller node to act (:meth:`EstimatePairing.compute`)."""

    def law(self, k: int, y: list, velocity: list, disturbance: list) -> Any:
        """The control law at step k: its output (``.omega``, the rotor speeds)."""

    def send(self, k: int, omega: list, out: Any) -> None:
        """Publish the command of step k (``out`` None: a hover command, no reference)."""

    def repeat(self) -> None:
        """Publish the cached command and reference again."""

    def reject(self, reason: str, text: str) -> None:
        """Count a refused message (throttled warning)."""

    def error(self, text: str) -> None:
        """A throttled error line."""

    def count_step(self) -> None:
        """One more command computed."""


class EstimatePairing:
    """The controller's pairing of odometry and disturbance estimates by step, and the stale check.

    Parameters
    ----------
    period : control period [s] (sim time of one step).
    timeout : ``estimate_timeout`` [s] (read on every check: a run-time change applies at once).
    counts : the node's counters; ``stale_steps`` and ``stale_estimates`` are counted here (and, with
        ``io``, ``duplicates`` and ``fallback_steps``).
    io, log, hover, realtime : to act, not only decide: the node (:class:`ControllerIO`), its logger,
        the hover speeds, the timing.

    The node asks :meth:`accept` about every estimate's step, stores the decoded
    values with :meth:`odometry` / :meth:`disturbance` (None if unusable): each returns the step to
    compute when the pair is complete (:meth:`compute`). :meth:`pose` / :meth:`on_pose` (realtime
    only) are the stale-estimate time base.
    """

    def __init__(self, period: float, timeout: Callable[[], float], counts: dict, *, io: ControllerIO | None = None,
                 log=None, hover: list | None = None, realtime: bool = False):
        self.h = period
        self.timeout = timeout
        self.counts = counts
        self.io, self.log, self.hover, self.realtime = io, log, hover, realtime
        self.yaw: float | None = None  # the yaw of the last estimate the law used (to unwrap the next one)
        self.last_k: int | None = None  # last step a command was computed for
        self.odom_k, self.odom = -1, None  # (y, velocity) or None if unusable
        self.dist_k, self.dist = -1, None
        self.first_pose_k: int | None = None
        self.latest_pose_k = -1
        self.stale = False
        self.stale_k = -1

    def odometry(self, k: int, value) -> int | None:
        self.odom_k, self.odom = k, value
        return k if self.dist_k == k else None

    def disturbance(self, k: int, value) -> int | None:
        self.dist_k, self.dist = k, value
        return k if self.odom_k == k else None

    def pose(self, k: int) -> bool:
        """A valid pose ``k`` arrived: True if the estimates are stale at it (send the hover speed for ``k``)."""
        if self.first_pose_k is None:
            self.first_pose_k = k
        self.latest_pose_k = max(self.latest_pose_k, k)
        since = self.last_k if self.last_k is not None else self.first_pose_k
        if (k - since) * self.h > self.timeout() and k > self.stale_k:
            self.stale_k = k
            self.counts["stale_steps"] += 1
            return True
        return False

    def too_old(self, k: int) -> bool:
        """Realtime: the estimates of step ``k`` are a backlog after a stall, too old to act on (counted)."""
        if (self.latest_pose_k - k) * self.h > self.timeout():
            self.counts["stale_estimates"] += 1
            return True
        return False

    def computed(self, k: int) -> bool:
        """The command of step ``k`` was computed: True if it is to be sent (no hover sent for ``k`` yet)."""
        self.last_k = k
        return k > self.stale_k

    # ------------------------------------------------------------ acting (with ``io``)
    def accept(self, k: int, topic: str) -> bool:
        """An estimate of step ``k`` on ``topic``: True if new; an older one is rejected, a repeated
        odometry answered with the cached command (once per pair: the disturbance's repeat is ignored)."""
        kind = classify(k, self.last_k)
        if kind == OLD:
            self.io.reject("out_of_order", f"{topic} {k}: already at {self.last_k}")
        elif kind == DUPLICATE and topic == "estimate/odometry":  # the observer repeats a step: repeat our answer
            self.counts["duplicates"] += 1
            self.io.repeat()
        return kind == NEW

    def compute(self, k: int) -> None:
        """The pair of step ``k`` is complete: send the law's command, or the hover speed (counted)."""
        if self.realtime and self.too_old(k):  # a backlog after a stall: too old to act on
            return
        out, odom, dist = None, self.odom, self.dist
        if odom is not None and dist is not None:
            y, velocity = odom
            out = self.io.law(k, y, velocity, dist)
            omega = out.omega
            if not all(math.isfinite(w) for w in omega):
                out = None
                self.io.error(f"non-finite rotor speeds at step {k}: sending hover speed")
        if out is None:
            omega = self.hover
            self.counts["fallback_steps"] += 1
        else:
            self.yaw = odom[0][5]
        send = self.computed(k)
        if self.stale:
            self.stale = False
            self.log.info(f"estimates are back at step {k}: control resumed")
        if send:
            self.io.send(k, omega, out)
        self.io.count_step()

    def on_pose(self, k: int) -> None:
        """A valid pose ``k`` (realtime): the hover speed for it if the estimates are stale (warned once)."""
        if self.pose(k):
            if not self.stale:
                self.stale = True
                self.log.warning(f"estimates stale at step {k} (newest: {self.last_k}): hovering")
            self.io.send(k, self.hover, None)
