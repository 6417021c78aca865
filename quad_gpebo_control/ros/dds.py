"""DDS defaults that keep every process of the project on loopback.

The network rule: by default no DDS packet leaves the machine. Every node's
``main()`` calls :func:`apply_dds_defaults` before ``rclpy.init()``, and every
launcher or test that starts processes gives them :func:`child_environment`.
Fast DDS reads these variables when the participant is created (at
``rclpy.init()``), so setting them in ``os.environ`` of the running process
is enough.

What the defaults set, each only if the variable is not already set:

- ``FASTRTPS_DEFAULT_PROFILES_FILE`` = the packaged ``fastdds_loopback.xml``
  (UDPv4 whitelisted to 127.0.0.1 plus shared memory, builtin transports off);
- ``ROS_AUTOMATIC_DISCOVERY_RANGE`` = ``LOCALHOST``;
- ``RMW_IMPLEMENTATION`` = ``rmw_fastrtps_cpp`` (the profile is Fast DDS's).

Opt out (a real network with several machines): ``QUAD_GPEBO_DDS=network``.
Then nothing is changed and ROS 2's own defaults (multicast discovery on
every interface) apply.

This module does not import rclpy.
"""

from __future__ import annotations

import os
from collections.abc import Mapping, MutableMapping
from pathlib import Path

from quad_gpebo_control.errors import ConfigError

MODE_VARIABLE = "QUAD_GPEBO_DDS"
"""Environment variable that selects the DDS mode: ``loopback`` (default) or ``network``."""

MODES = ("loopback", "network")

LOOPBACK_PROFILE = Path(__file__).with_name("fastdds_loopback.xml")
"""The Fast DDS XML profile installed with the package."""

_MAX_DOMAIN_ID = 232  # highest ROS_DOMAIN_ID whose ports fit in 16 bits on Linux


def dds_mode(environ: Mapping[str, str] = os.environ) -> str:
    """Return the DDS mode selected by ``QUAD_GPEBO_DDS`` (empty or unset: ``loopback``).

    Raises
    ------
    ConfigError
        If the variable holds anything other than ``loopback`` or ``network``.
    """
    mode = environ.get(MODE_VARIABLE, "").strip().lower() or "loopback"
    if mode not in MODES:
        raise ConfigError(MODE_VARIABLE, f"must be one of {', '.join(MODES)}, got {mode!r}")
    return mode


def apply_dds_defaults(environ: MutableMapping[str, str] = os.environ) -> None:
    """Set the loopback DDS defaults in ``environ`` unless ``QUAD_GPEBO_DDS=network``.

    Variables already set are left as they are, so a user's own profile file,
    discovery range or RMW wins. Call it before ``rclpy.init()``.

    Raises
    ------
    ConfigError
        If ``QUAD_GPEBO_DDS`` holds an unknown mode.
    """
    if dds_mode(environ) == "network":
        return
    environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(LOOPBACK_PROFILE))
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    environ.setdefault("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp")


def child_environment(
    domain_id: int | None = None, base: Mapping[str, str] = os.environ
) -> dict[str, str]:
    """Return the environment for a child process (a node started by a launcher or a test).

    A copy of ``base`` with :func:`apply_dds_defaults` applied,
    ``PYTHONUNBUFFERED=1`` (so logs arrive as they are written) and, when
    ``domain_id`` is given, ``ROS_DOMAIN_ID``. ``base`` is not modified.

    Parameters
    ----------
    domain_id
        ROS domain ID, 0-232 (0-101 avoids the ephemeral port range), or None
        to keep the one in ``base``.
    base
        Environment to start from.

    Raises
    ------
    ConfigError
        If ``domain_id`` is out of range or ``QUAD_GPEBO_DDS`` is unknown.
    """
    env = dict(base)
    apply_dds_defaults(env)
    env["PYTHONUNBUFFERED"] = "1"
    if domain_id is not None:
        if isinstance(domain_id, bool) or not isinstance(domain_id, int):
            raise ConfigError("ROS_DOMAIN_ID", f"must be an integer, got {domain_id!r}")
        if not 0 <= domain_id <= _MAX_DOMAIN_ID:
            raise ConfigError("ROS_DOMAIN_ID", f"must be in 0..{_MAX_DOMAIN_ID}, got {domain_id}")
        env["ROS_DOMAIN_ID"] = str(domain_id)
    return env
