"""ROS domains leased machine-wide: runs started at once on one machine never share a DDS graph.

A run (``quad-gpebo launch``, ``experiment --via-nodes``, ``bench``, a test) that was not given a domain
(``--domain-id``, ``ROS_DOMAIN_ID``) takes a :class:`DomainLease`: an exclusive ``flock`` on
``LEASE_DIR/<domain>.lock``, held for the run's life and gone with its process (a crash frees it). Two
holders never get the same domain; a domain whose DDS ports are already bound by someone who holds no
lease (a run started by hand with ``ROS_DOMAIN_ID``) is skipped as well.

Fast DDS's well-known ports (RTPS spec, default port parameters): domain ``d`` uses UDP ports
``7400 + 250 d`` .. ``7400 + 250 d + 249`` (discovery multicast at the base, then two unicast ports per
participant from ``+10``); under ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` every participant binds its
unicast ports on loopback, so ``/proc/net/udp`` shows a domain in use. No ROS import.
"""

from __future__ import annotations

import fcntl
import tempfile
import zlib
from pathlib import Path

from quad_gpebo_control.errors import ConfigError

from . import shm

__all__ = ["DomainLease", "LEASE_DIR", "DOMAIN_FIRST", "DOMAIN_COUNT", "domain_ports", "bound_udp_ports",
           "domain_in_use"]

# 10..99: inside 0..101, whose ports stay clear of Linux's ephemeral ports (101 is the launch checker's
# default); 0..9 are left to users. The directory's name predates the CLI's use of it: kept, so that
# test sessions of older checkouts on the same machine share the leases.
DOMAIN_FIRST = 10
DOMAIN_COUNT = 90
LEASE_DIR = Path(tempfile.gettempdir()) / "quad_gpebo_test_domains"

_PORT_BASE, _DOMAIN_GAIN = 7400, 250


def domain_ports(domain: int) -> range:
    """The UDP ports of ROS domain ``domain`` (Fast DDS default port parameters)."""
    return range(_PORT_BASE + _DOMAIN_GAIN * domain, _PORT_BASE + _DOMAIN_GAIN * (domain + 1))


def bound_udp_ports(tables=("/proc/net/udp", "/proc/net/udp6")) -> set[int]:
    """Local ports of every UDP socket on the machine (``/proc/net/udp*``; empty where unreadable)."""
    ports: set[int] = set()
    for table in tables:
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            fields = line.split()
            if len(fields) > 1 and ":" in fields[1]:
                ports.add(int(fields[1].rsplit(":", 1)[1], 16))
    return ports


def domain_in_use(domain: int, ports: set[int] | None = None) -> bool:
    """True if a socket is bound to one of ``domain``'s ports (``ports``: :func:`bound_udp_ports` by default)."""
    ports = bound_udp_ports() if ports is None else ports
    r = domain_ports(domain)
    return any(p in r for p in ports)


class DomainLease:
    """A ROS domain ID held exclusively by this process, machine-wide, until :meth:`release` (or ``with``).

    Parameters
    ----------
    key
        Where the search starts (crc32 of it modulo :data:`DOMAIN_COUNT`), so holders spread over the
        range instead of reusing the domain the last one just left (a test id, ``launch:<pid>``).
    skip_busy
        Also skip domains whose ports are bound (:func:`domain_in_use`) by processes without a lease.

    Raises
    ------
    ConfigError
        If every domain of :data:`DOMAIN_FIRST` .. is leased or in use.
    """

    def __init__(self, key: str, *, skip_busy: bool = True, lease_dir: Path | None = None):
        lease_dir = LEASE_DIR if lease_dir is None else Path(lease_dir)
        lease_dir.mkdir(parents=True, exist_ok=True)
        start = zlib.crc32(key.encode()) % DOMAIN_COUNT
        ports = bound_udp_ports() if skip_busy else set()
        for offset in range(DOMAIN_COUNT):
            domain = DOMAIN_FIRST + (start + offset) % DOMAIN_COUNT
            if domain_in_use(domain, ports):
                continue
            handle = open(lease_dir / f"{domain}.lock", "a")  # noqa: SIM115 - held for the lease's life
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                handle.close()
                continue
            self.domain_id, self._handle = domain, handle
            return
        last = DOMAIN_FIRST + DOMAIN_COUNT - 1
        raise ConfigError("ROS_DOMAIN_ID", f"all {DOMAIN_COUNT} domains {DOMAIN_FIRST}..{last} are leased or in use "
                          "on this machine; set ROS_DOMAIN_ID to choose one")

    def release(self) -> None:
        """Give the domain back (idempotent). First, while the domain is still ours, remove its port segments
        that no process owns, maps or holds open: ports the run's writers re-created after their readers left
        (:mod:`.shm`)."""
        if not self._handle.closed:
            try:
                shm.remove_orphaned(shm.port_segments(domain_ports(self.domain_id)))
            finally:
                self._handle.close()

    def __enter__(self) -> "DomainLease":
        return self

    def __exit__(self, *exc) -> None:
        self.release()
