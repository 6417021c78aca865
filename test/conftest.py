"""Test-wide setup: DDS stays on loopback, each test gets its own ROS domain.

At import (before any test module can import rclpy) this forces the loopback
DDS defaults on the pytest process itself, whatever the user's shell says:
tests never talk to a real ROS graph or the network. Child processes get
their environment from the ``ros_env`` fixture.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from quad_gpebo_control.ros import dds, shm
from quad_gpebo_control.ros.domains import DomainLease

REPO_ROOT = Path(__file__).resolve().parents[1]

# Each test's ROS domain: a machine-wide lease (quad_gpebo_control.ros.domains, shared with the CLI's runs),
# so two pytest sessions, xdist workers or a `quad-gpebo launch` beside them never share a domain.


def _force_loopback(environ) -> None:
    environ["QUAD_GPEBO_DDS"] = "loopback"
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                 "RMW_IMPLEMENTATION", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        environ.pop(name, None)
    dds.apply_dds_defaults(environ)
    environ["ROS_DOMAIN_ID"] = str(_SESSION_LEASE.domain_id)


_SESSION_LEASE = DomainLease(f"session:{os.getpid()}")  # the pytest process's own rclpy nodes
_force_loopback(os.environ)


@dataclass(frozen=True)
class RosEnv:
    """What a test needs to start DDS processes in isolation.

    Attributes
    ----------
    domain_id
        ROS domain ID leased to this test alone (no other test or pytest
        session on the machine uses it while the test runs).
    env
        Environment for child processes: loopback DDS defaults, this
        ``ROS_DOMAIN_ID``, ``PYTHONUNBUFFERED=1``, the repository on
        ``PYTHONPATH``.
    killed
        Fast DDS segments of the processes the test SIGKILLed: removed again when the test ends
        (:func:`~quad_gpebo_control.ros.shm.remove_orphaned`), since writers that outlived the kill
        re-create a dead reader's port segment.
    """

    domain_id: int
    env: dict[str, str]
    killed: set = field(default_factory=set)


@pytest.fixture
def ros_env(request):
    """A test-specific ROS domain and the environment for the processes a test starts."""
    lease = DomainLease(request.node.nodeid)
    env = dds.child_environment(lease.domain_id)
    pythonpath = [str(REPO_ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(pythonpath)
    ros = RosEnv(domain_id=lease.domain_id, env=env)
    try:
        yield ros
    finally:
        shm.remove_orphaned(ros.killed)
        lease.release()


def pytest_configure(config) -> None:
    # Also registered in setup.cfg; repeated here so they exist whatever ini file is used.
    config.addinivalue_line("markers", "integration: starts DDS (rclpy) processes")
    config.addinivalue_line("markers", "slow: takes more than a few seconds")
