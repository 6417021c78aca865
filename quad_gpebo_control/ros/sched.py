"""Where and how a loop process runs: its CPUs (node-local ``cpu_affinity``) and, in real time, its
scheduling policy (``thread_priority``). Both are ros2_control's ``ros2_control_node`` parameters of the same
names, with the same defaults (every CPU; ``SCHED_FIFO`` at 50).

``cpu_affinity`` (``[-1]``: every CPU, the default) binds every thread of the process to those CPUs, in
lockstep and in real time alike. A CPU this process may not use is refused at start-up, naming the parameter.
Nothing pins by default: on the 2-core VM the project is measured on, the plant on one vCPU and the
estimator-controller on the other gave the best 1 kHz runs but bursts of late commands at 500 Hz in 6 of 14
runs (docs/realtime.md).

``thread_priority``: a node in ``timing: realtime`` has a deadline every period; on a normal Linux kernel
under the normal policy (``SCHED_OTHER``) its wake-ups wait behind whatever else the scheduler runs. As
ros2_control's controller manager does for its update loop, the loop nodes therefore ask for
``SCHED_FIFO`` at ``thread_priority`` (default 50; 0: keep the normal policy) when they start a real-time
run -- for every thread of the process (the executor's and Fast DDS's, whose receive thread is on the
pose -> command path), and for the threads they create later (which inherit it).

Without the permission (no ``CAP_SYS_NICE``, no ``rtprio`` limit: ``ulimit -r``) the node warns once with
what to do and runs under the normal policy. The kernel's real-time throttling (``sched_rt_runtime_us``,
95 % of each second by default) keeps a runaway loop from taking a core entirely. Lockstep runs never
change policy: they run flat out, and a real-time policy would take the cores from the rest of the
machine.
"""

from __future__ import annotations

import os
import sys
from typing import Sequence

from quad_gpebo_control.errors import ConfigError

__all__ = ["real_time_policy", "cpu_set", "pin_threads", "HOW_TO_ALLOW", "EVERY_CPU"]

EVERY_CPU = (-1,)  # cpu_affinity's default: not bound

HOW_TO_ALLOW = ("allow it with an rtprio limit (ulimit -r; /etc/security/limits.conf, as for ros2_control) "
                "or CAP_SYS_NICE (docker --cap-add=sys_nice --ulimit rtprio=99), or set thread_priority:=0")


def _threads() -> list[int]:
    try:
        return [int(t) for t in os.listdir("/proc/self/task")]
    except OSError:  # no procfs: this thread only
        return [0]


def real_time_policy(priority: int) -> tuple[bool, str]:
    """Put every thread of this process under ``SCHED_FIFO`` at ``priority`` (1..99).

    Returns ``(True, what was done)`` or ``(False, why not)``; never raises. A refusal comes at the first
    thread (the main one, first in ``/proc/self/task``), so it leaves every thread under its policy.
    ``priority`` 0 changes nothing (``(False, "...")``).
    """
    if priority <= 0:
        return False, "thread_priority 0: the normal scheduling policy"
    if not sys.platform.startswith("linux") or not hasattr(os, "sched_setscheduler"):
        return False, f"SCHED_FIFO is not available on {sys.platform}"
    param = os.sched_param(priority)
    done = 0
    for tid in _threads():
        try:
            os.sched_setscheduler(tid, os.SCHED_FIFO, param)
            done += 1
        except ProcessLookupError:  # the thread ended meanwhile
            continue
        except PermissionError:
            return False, f"SCHED_FIFO priority {priority} refused (no permission): {HOW_TO_ALLOW}"
        except OSError as err:
            return False, f"SCHED_FIFO priority {priority} refused: {err}"
    return True, f"SCHED_FIFO priority {priority} on {done} threads"


def cpu_set(values: Sequence[int], parameter: str = "cpu_affinity") -> frozenset[int] | None:
    """The CPUs of ``cpu_affinity`` (None: ``[-1]``, every CPU). ConfigError naming ``parameter`` for a CPU this
    process may not run on (``os.sched_getaffinity``), a negative id beside others, or no id at all."""
    ids = [int(v) for v in values]
    if ids == list(EVERY_CPU):
        return None
    allowed = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    if not ids or any(i < 0 for i in ids):
        raise ConfigError(parameter, f"got {ids}; give CPU ids (e.g. [1]) or [-1] for every CPU")
    if allowed is not None and not set(ids) <= set(allowed):
        raise ConfigError(parameter, f"CPU {sorted(set(ids) - set(allowed))} is not available to this process "
                          f"(available: {allowed})")
    return frozenset(ids)


def pin_threads(cpus: frozenset[int]) -> str:
    """Bind every thread of this process (and the threads it starts later, which inherit it) to ``cpus``."""
    done = 0
    for tid in _threads():
        try:
            os.sched_setaffinity(tid, cpus)
            done += 1
        except ProcessLookupError:
            continue
    return f"CPU {', '.join(str(c) for c in sorted(cpus))} for {done} threads"
