"""The network rule for the whole node set: a launched, recorded run sends no DDS packet off loopback.

Injected: nothing but a normal run with the project defaults -- plant, observer, controller and
recorder started by :func:`~quad_sim.launch.launch` (each with
:func:`~quad_gpebo_control.ros.dds.child_environment`, from an environment without any of our DDS
variables, so the launcher's own defaults are what keeps it on loopback), 3 s of lockstep
simulation plus start-up, discovery and shutdown.

Captured: every frame on every interface other than ``lo`` (AF_PACKET, the classifier of
``helpers/dds_traffic_probe.py``), from before the first process starts until after the last ends.
Must not happen: an RTPS frame sent from this machine, or an IGMP join of the DDS discovery group.
Must happen: the run completes and the bag holds the loop's messages (the nodes did talk, over
loopback). Skipped if packet capture is not permitted (needs root or CAP_NET_RAW).
"""

from __future__ import annotations

import importlib.util
import select
import socket
import threading
import time
from pathlib import Path

import pytest

from quad_gpebo_control.ros import dds
from quad_sim.launch import launch

pytestmark = pytest.mark.integration

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"
PROBE_PATH = Path(__file__).resolve().parents[1] / "helpers" / "dds_traffic_probe.py"
OUR_VARIABLES = (dds.MODE_VARIABLE, "FASTRTPS_DEFAULT_PROFILES_FILE", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                 "RMW_IMPLEMENTATION", "ROS_LOCALHOST_ONLY", "ROS_STATIC_PEERS")


def _probe_module():
    spec = importlib.util.spec_from_file_location("dds_traffic_probe", PROBE_PATH)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class _Capture:
    """Counts frames per interface (as dds_traffic_probe.main does) in a thread until stopped."""

    def __init__(self, probe):
        self.probe = probe
        self.names = probe.interfaces()
        if not self.names:
            pytest.skip("no interface other than lo: nothing to capture")
        try:
            self.sockets = probe.open_sockets(self.names)
        except PermissionError as exc:
            pytest.skip(f"packet capture needs root or CAP_NET_RAW (AF_PACKET): {exc}")
        self.ours = probe.local_addresses(self.names)
        self.stats = {n: {"frames": 0, "rtps_out": 0, "rtps_foreign": 0, "igmp_dds_out": 0} for n in self.names}
        self.stop = threading.Event()
        self.error: BaseException | None = None
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()

    def _run(self) -> None:
        try:
            while not self.stop.is_set():
                readable, _, _ = select.select(list(self.sockets), [], [], 0.05)
                for sock in readable:
                    self._drain(sock)
            for sock in self.sockets:  # what is still queued
                self._drain(sock)
        except BaseException as exc:  # noqa: BLE001 - reported by close()
            self.error = exc

    def _drain(self, sock: socket.socket) -> None:
        self.probe.drain(sock, self.stats[self.sockets[sock]], self.ours)

    def close(self, tail: float = 0.5) -> dict:
        time.sleep(tail)  # the last frames in flight
        self.stop.set()
        self.thread.join(10)
        for sock in self.sockets:
            sock.close()
        if self.error is not None:
            raise self.error
        return self.stats


def test_launched_nodes_and_recorder_send_no_dds_packet_off_loopback(ros_env, tmp_path, monkeypatch):
    from quad_gpebo_control.bag import open_bag

    for name in OUR_VARIABLES:  # the project defaults, as a user's plain shell has them
        monkeypatch.delenv(name, raising=False)
    bag = tmp_path / "bag"
    capture = _Capture(_probe_module())
    try:
        result = launch(CONFIG, "gpebo", domain_id=ros_env.domain_id, duration=3.0, quiet=True, timeout=90,
                        record={"bag_path": str(bag)})
    finally:
        stats = capture.close()

    assert result.returncode == 0, "\n".join(result.output[-30:])
    assert result.report["steps"] == 3000
    assert result.returncodes == {"recorder": 0, "observer": 0, "controller": 0, "plant": 0}, result.returncodes
    assert result.missed == {}, result.summary  # the recorder wrote every message the nodes published
    with open_bag(bag) as b:
        counts = {name: t.count for name, t in b.topics.items()}
    for topic in ("/quad/pose", "/quad/rotor_speeds", "/quad/estimate/odometry", "/quad/reference"):
        assert counts.get(topic, 0) >= 3000, counts  # the nodes talked (over loopback)

    rtps_out = sum(s["rtps_out"] for s in stats.values())
    igmp_out = sum(s["igmp_dds_out"] for s in stats.values())
    assert rtps_out == 0, f"DDS packets left loopback: {stats}"
    assert igmp_out == 0, f"DDS joined its multicast group off loopback: {stats}"
