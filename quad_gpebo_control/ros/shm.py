"""Fast DDS shared-memory segments of one process: find them, and remove them once it was killed.

Under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` rmw_fastrtps gives every
participant a shared-memory transport (it replaces the transports of our XML
profile; measured: a UDP-only profile still gets ``/dev/shm/fastrtps_*``
segments). A participant owns its segments -- ``fastrtps_<id>`` (its data)
and ``fastrtps_port<N>`` (its listening port) -- through an exclusive
``flock`` on the companion file ``<segment>_el``, which it keeps open. A clean
exit removes them; SIGKILL leaves them behind (``fastdds shm clean`` would
remove every orphan on the machine, including those of processes we did not
start).

So the launcher and the tests snapshot the segments a child owns
(:func:`owned_segments`, from ``/proc/PID/fd``) while it runs, and after it
was killed remove exactly those, and only if nobody holds their lock
(:func:`remove_orphaned`): a segment that a new participant has taken over is
left alone. A writer that still sends to a killed reader's port re-creates that port's segment and mutex
(not its lock file) after the removal; such a segment, with no ``_el``, is removed only once no process maps
or holds it open (:func:`remove_orphaned` looks in ``/proc``), so a sweep after the run ends finds it. That
happens after clean exits too (a process still sending to a port that just left), so a domain lease sweeps
its domain's port segments when it is released (:func:`port_segments`,
:meth:`~.domains.DomainLease.release`). No ROS import.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterable
from pathlib import Path

__all__ = ["SHM_DIR", "owned_segments", "port_segments", "remove_orphaned"]

SHM_DIR = Path("/dev/shm")
_PREFIX = "fastrtps_"
_PORT_PREFIX = _PREFIX + "port"  # a listening port's segment: fastrtps_port<N>
_LOCK_SUFFIX = "_el"


def owned_segments(pid: int) -> set[str]:
    """Names of the Fast DDS segments process ``pid`` owns now (it holds their ``_el`` lock file open)."""
    out = set()
    try:
        fds = os.listdir(f"/proc/{pid}/fd")
    except OSError:
        return out
    for fd in fds:
        try:
            target = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        path = Path(target)
        if path.parent == SHM_DIR and path.name.startswith(_PREFIX) and path.name.endswith(_LOCK_SUFFIX):
            out.add(path.name[: -len(_LOCK_SUFFIX)])
    return out


def port_segments(ports: Iterable[int]) -> list[str]:
    """Names of the Fast DDS port segments in ``/dev/shm`` (``fastrtps_port<N>``) whose port ``N`` is in
    ``ports`` (a ROS domain's, :func:`~.domains.domain_ports`)."""
    wanted = set(ports)
    out = []
    try:
        entries = os.listdir(SHM_DIR)
    except OSError:
        return out
    for entry in entries:
        tail = entry[len(_PORT_PREFIX):] if entry.startswith(_PORT_PREFIX) else ""
        if tail.isdigit() and int(tail) in wanted:
            out.append(entry)
    return sorted(out)


def remove_orphaned(names: Iterable[str]) -> list[str]:
    """Remove each segment of ``names`` (its file, ``_el`` lock file and port mutex) that no process owns.

    Ownership is tested the way Fast DDS does it: an exclusive, non-blocking
    ``flock`` on ``<name>_el`` succeeds only if no live participant holds it.
    The files are unlinked while we hold that lock. A segment without its lock file (a port a writer
    re-created) is removed if no process maps or holds it open (:func:`_held`, read once per call).
    Returns the names removed.
    """
    removed = []
    held: set[str] | None = None
    for name in sorted(set(names)):
        if not name.startswith(_PREFIX) or "/" in name:
            continue
        segment, lock_path, mutex = SHM_DIR / name, SHM_DIR / (name + _LOCK_SUFFIX), SHM_DIR / f"sem.{name}_mutex"
        try:
            fd = os.open(lock_path, os.O_RDONLY)
        except OSError:  # no lock file: gone already, or re-created by a writer (a port segment and its mutex)
            if segment.exists():
                held = _held() if held is None else held
                if str(segment) not in held:
                    _unlink(segment, mutex)
                    removed.append(name)
            continue
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # owned by a live participant
            _unlink(segment, lock_path, mutex)
            removed.append(name)
        finally:
            os.close(fd)
    return removed


def _unlink(*paths: Path) -> None:
    for path in paths:
        path.unlink(missing_ok=True)


def _held() -> set[str]:
    """The ``/dev/shm`` files some process we can inspect maps or holds open (``/proc/*/maps`` and ``fd``).
    Processes whose entries cannot be read (another user's, or a container's init) are skipped: the names
    :func:`remove_orphaned` is given come from processes we started and killed, whose ports only the runs of
    their leased domain write to."""
    prefix = f"{SHM_DIR}/"
    out: set[str] = set()
    for pid in os.listdir("/proc"):
        if not pid.isdigit():
            continue
        try:
            with open(f"/proc/{pid}/maps") as maps:
                out.update(part for line in maps if prefix in line for part in line.split() if part.startswith(prefix))
            fds = os.listdir(f"/proc/{pid}/fd")
        except OSError:  # ended meanwhile, or not ours to read
            continue
        for fd in fds:
            try:
                target = os.readlink(f"/proc/{pid}/fd/{fd}")
            except OSError:
                continue
            if target.startswith(prefix):
                out.add(target)
    return out
