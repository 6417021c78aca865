"""Removing a killed process's Fast DDS segments (quad_gpebo_control/ros/shm.py): a port segment a writer
re-created after the removal (segment and mutex, no lock file) goes once nobody maps or holds it open, and a
domain lease takes its domain's orphaned port segments with it when released."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from quad_gpebo_control.ros import shm

pytestmark = pytest.mark.skipif(not shm.SHM_DIR.is_dir() or not os.path.isdir("/proc"), reason="needs /dev/shm")


def _port(tag: str) -> tuple[str, list]:
    name = f"fastrtps_port{tag}{os.getpid()}"
    files = [shm.SHM_DIR / name, shm.SHM_DIR / f"sem.{name}_mutex"]
    for f in files:
        f.write_bytes(b"\0" * 64)
    return name, files


def test_a_recreated_port_segment_goes_once_nobody_holds_it():
    name, files = _port("9")
    holder = subprocess.Popen([sys.executable, "-c", f"import sys; f = open({str(files[0])!r}, 'rb'); "
                               "sys.stdout.write('open\\n'); sys.stdout.flush(); sys.stdin.read()"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        try:
            assert holder.stdout.readline() == "open\n"
            assert shm.remove_orphaned([name]) == [] and all(f.exists() for f in files)  # held open: kept
        finally:
            holder.communicate("", timeout=10)
        assert shm.remove_orphaned([name]) == [name] and not any(f.exists() for f in files)
        assert shm.remove_orphaned([name]) == []  # gone: nothing to do
    finally:
        for f in files:
            f.unlink(missing_ok=True)


def test_a_released_domain_lease_takes_its_domains_orphaned_port_segments_with_it(request):
    from quad_gpebo_control.ros.domains import DomainLease, domain_ports

    lease = DomainLease(request.node.nodeid)  # machine-wide: no other run is on this domain
    ports = domain_ports(lease.domain_id)
    # the last: a port of no ROS domain (above domain 232's), so no other run's segment is touched
    left, held, other = f"fastrtps_port{ports[0] + 11}", f"fastrtps_port{ports[0] + 13}", "fastrtps_port65531"
    files = {n: [shm.SHM_DIR / n, shm.SHM_DIR / f"sem.{n}_mutex"] for n in (left, held, other)}
    for f in (f for pair in files.values() for f in pair):
        f.write_bytes(b"\0" * 64)
    holder = subprocess.Popen([sys.executable, "-c", f"import sys; f = open({str(files[held][0])!r}, 'rb'); "
                               "sys.stdout.write('open\\n'); sys.stdout.flush(); sys.stdin.read()"],
                              stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline() == "open\n"
        assert shm.port_segments(ports) == sorted([left, held])
        lease.release()
        assert not any(f.exists() for f in files[left])  # nobody's: gone with the lease
        assert all(f.exists() for f in files[held] + files[other])  # held open / no domain's: kept
    finally:
        holder.communicate("", timeout=10)
        lease.release()
        for f in (f for pair in files.values() for f in pair):
            f.unlink(missing_ok=True)
