"""Test-wide setup: DDS stays on loopback, each test gets its own ROS domain.

At import (before any test module can import rclpy) this forces the loopback
DDS defaults on the pytest process itself, whatever the user's shell says:
tests never talk to a real ROS graph or the network. Child processes get
their environment from the ``ros_env`` fixture.
"""

from __future__ import annotations

import os
import zlib
from dataclasses import dataclass
from pathlib import Path

import pytest

from quad_gpebo_control.ros import dds

REPO_ROOT = Path(__file__).resolve().parents[1]

# ROS domain IDs used by tests: 10..99, inside the 0..101 range whose ports stay
# clear of Linux's ephemeral ports. Split between pytest-xdist workers, if any.
DOMAIN_FIRST = 10
DOMAIN_COUNT = 90


def _worker() -> tuple[int, int]:
    """(index, count) of this pytest-xdist worker; (0, 1) without xdist."""
    name = os.environ.get("PYTEST_XDIST_WORKER", "")  # "gw0", "gw1", ...
    count = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    index = int(name[2:]) if name.startswith("gw") and name[2:].isdigit() else 0
    count = max(1, min(count, DOMAIN_COUNT))
    return index % count, count


def domain_id_for(key: str) -> int:
    """A ROS domain ID for ``key`` (a test node id) in this worker's share of the range."""
    index, count = _worker()
    share = DOMAIN_COUNT // count
    return DOMAIN_FIRST + index * share + zlib.crc32(key.encode()) % share


def _force_loopback(environ) -> None:
    environ["QUAD_GPEBO_DDS"] = "loopback"
    for name in ("FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                 "RMW_IMPLEMENTATION", "ROS_STATIC_PEERS", "ROS_LOCALHOST_ONLY"):
        environ.pop(name, None)
    dds.apply_dds_defaults(environ)
    environ["ROS_DOMAIN_ID"] = str(domain_id_for(f"session:{os.getpid()}"))


_force_loopback(os.environ)


@dataclass(frozen=True)
class RosEnv:
    """What a test needs to start DDS processes in isolation.

    Attributes
    ----------
    domain_id
        ROS domain ID unique to this test (per xdist worker).
    env
        Environment for child processes: loopback DDS defaults, this
        ``ROS_DOMAIN_ID``, ``PYTHONUNBUFFERED=1``, the repository on
        ``PYTHONPATH``.
    """

    domain_id: int
    env: dict[str, str]


@pytest.fixture
def ros_env(request) -> RosEnv:
    """A test-specific ROS domain and the environment for the processes a test starts."""
    domain_id = domain_id_for(request.node.nodeid)
    env = dds.child_environment(domain_id)
    pythonpath = [str(REPO_ROOT)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p]
    env["PYTHONPATH"] = os.pathsep.join(pythonpath)
    return RosEnv(domain_id=domain_id, env=env)


def pytest_configure(config) -> None:
    # Also registered in setup.cfg; repeated here so they exist whatever ini file is used.
    config.addinivalue_line("markers", "integration: starts DDS (rclpy) processes")
    config.addinivalue_line("markers", "slow: takes more than a few seconds")
