"""The network rule: with our defaults no DDS packet leaves loopback.

Two rclpy processes (test/helpers/dds_pubsub.py) talk for a few seconds while
test/helpers/dds_traffic_probe.py counts RTPS frames on every interface other
than ``lo`` with AF_PACKET sockets (root or CAP_NET_RAW needed; skipped
otherwise).

The control experiment, which shows that the capture does see DDS when the
defaults are off, runs in a private network namespace with a veth pair, so
that even then no packet reaches the machine's real interfaces.
"""

from __future__ import annotations

import json
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest

from quad_gpebo_control.ros import dds

pytestmark = pytest.mark.integration

PROBE = Path(__file__).resolve().parents[1] / "helpers" / "dds_traffic_probe.py"
DURATION_S = 3.0
OUR_VARIABLES = (dds.MODE_VARIABLE, "FASTRTPS_DEFAULT_PROFILES_FILE",
                 "ROS_AUTOMATIC_DISCOVERY_RANGE", "RMW_IMPLEMENTATION")

# Runs inside `unshare -n`: a fresh network namespace with lo and a veth pair
# (10.251.0.1/24, link up, multicast capable) that exists only in there.
NETNS_SETUP = (
    "set -e; ip link set lo up; "
    "ip link add qv0 type veth peer name qv1; "
    "ip addr add 10.251.0.1/24 dev qv0; "
    "ip link set qv0 up; ip link set qv1 up; "
    'exec "$@"'
)


def _require_packet_capture() -> None:
    try:
        socket.socket(socket.AF_PACKET, socket.SOCK_RAW, socket.ntohs(0x0003)).close()
    except (PermissionError, AttributeError, OSError) as exc:
        pytest.skip(f"packet capture needs root or CAP_NET_RAW (AF_PACKET): {exc}")


def _without_our_variables(env: dict[str, str]) -> dict[str, str]:
    return {k: v for k, v in env.items() if k not in OUR_VARIABLES}


def _probe(env: dict[str, str], *args: str, netns: bool = False, duration: float = DURATION_S) -> dict:
    cmd = [sys.executable, str(PROBE), "--duration", str(duration), *args]
    if netns:
        cmd = ["unshare", "-n", "sh", "-c", NETNS_SETUP, "sh", *cmd]
    proc = subprocess.run(cmd, check=False, env=env, capture_output=True, text=True,
                          timeout=duration + 30)
    if proc.returncode == 77:
        pytest.skip(proc.stderr.strip())
    assert proc.returncode == 0, f"probe failed ({proc.returncode}):\n{proc.stderr}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


@pytest.fixture
def netns_available():
    _require_packet_capture()
    if shutil.which("unshare") is None or shutil.which("ip") is None:
        pytest.skip("needs unshare and ip (iproute2) for a private network namespace")
    probe = subprocess.run(["unshare", "-n", "sh", "-c", NETNS_SETUP, "sh", "true"],
                           check=False, capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot create a network namespace with a veth pair: {probe.stderr.strip()}")


def test_defaults_send_no_dds_packet_off_loopback(ros_env):
    """Real interfaces of this machine: zero RTPS frames, and the messages still arrive.

    Both mechanisms are exercised from an environment without our variables:
    the publisher calls apply_dds_defaults() on os.environ inside its own
    process before rclpy.init(); the subscriber is started with
    child_environment().
    """
    _require_packet_capture()
    import importlib.util

    spec = importlib.util.spec_from_file_location("dds_traffic_probe", PROBE)
    probe_module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(probe_module)
    if not probe_module.interfaces():  # as test_traffic_nodes does: zero packets there would prove nothing
        pytest.skip("no interface other than lo: nothing to capture")
    base = _without_our_variables(ros_env.env)
    result = _probe(base, "--pub-apply", "--sub-env", "child")
    assert result["interfaces"], result  # the capture watched at least one real interface

    assert result["returncodes"] == [0, 0], result
    assert result["received"] > 0, f"the subscriber got nothing over loopback: {result}"
    assert result["rtps_out"] == 0, f"DDS packets left loopback: {result['interfaces']}"
    assert result["igmp_dds_out"] == 0, f"DDS joined a multicast group: {result['interfaces']}"


@pytest.mark.parametrize("mode", ["network", "loopback"])
def test_capture_sees_dds_only_when_defaults_are_off(ros_env, netns_available, mode):
    """Private network namespace: QUAD_GPEBO_DDS=network sends RTPS on the veth, the default does not."""
    env = _without_our_variables(ros_env.env)
    env[dds.MODE_VARIABLE] = mode
    # multicast discovery without our profile can take seconds on a loaded machine: give it time
    result = _probe(env, "--pub-apply", "--sub-apply", netns=True,
                    duration=3 * DURATION_S if mode == "network" else DURATION_S)

    assert result["returncodes"] == [0, 0], result
    assert result["received"] > 0, result
    if mode == "network":
        assert result["rtps_out"] > 0, f"capture saw no DDS without our defaults: {result}"
    else:
        assert result["rtps_out"] == 0, f"DDS packets left loopback: {result['interfaces']}"
        assert result["igmp_dds_out"] == 0, result
