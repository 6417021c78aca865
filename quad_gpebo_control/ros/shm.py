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
left alone. No ROS import.
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterable
from pathlib import Path

__all__ = ["SHM_DIR", "owned_segments", "remove_orphaned"]

SHM_DIR = Path("/dev/shm")
_PREFIX = "fastrtps_"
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


def remove_orphaned(names: Iterable[str]) -> list[str]:
    """Remove each segment of ``names`` (its file, ``_el`` lock file and port mutex) that no process owns.

    Ownership is tested the way Fast DDS does it: an exclusive, non-blocking
    ``flock`` on ``<name>_el`` succeeds only if no live participant holds it.
    The files are unlinked while we hold that lock. Returns the names removed.
    """
    removed = []
    for name in sorted(set(names)):
        if not name.startswith(_PREFIX) or "/" in name:
            continue
        lock_path = SHM_DIR / (name + _LOCK_SUFFIX)
        try:
            fd = os.open(lock_path, os.O_RDONLY)
        except OSError:
            continue  # gone already
        try:
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except OSError:
                continue  # owned by a live participant
            for path in (SHM_DIR / name, lock_path, SHM_DIR / f"sem.{name}_mutex"):
                try:
                    path.unlink()
                except FileNotFoundError:
                    pass
            removed.append(name)
        finally:
            os.close(fd)
    return removed
