"""The fused estimator-controller (issue 22, item 1): observer and controller in one process, one callback per
pose, the separate nodes' messages byte for byte in lockstep.

A recorded lockstep run through plant + ``estimator_controller_node`` and one through the three separate
nodes: every ``estimate/odometry``, ``estimate/disturbance``, ``rotor_speeds`` and ``reference`` message is
the same CDR bytes at the same stamp, and the plant's traces (true state, references) are equal.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from quad_gpebo_control.bag.reader import read_messages
from quad_sim.launch import launch

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"
TOPICS = ("/quad/estimate/odometry", "/quad/estimate/disturbance", "/quad/rotor_speeds", "/quad/reference")

pytestmark = pytest.mark.integration


def _run(ros_env, tmp_path: Path, fused: bool):
    name = "fused" if fused else "separate"
    result = launch(CONFIG, "gpebo", domain_id=ros_env.domain_id, duration=3.0, quiet=True, timeout=120,
                    record={"bag_path": str(tmp_path / name)}, trace_path=tmp_path / f"{name}.npz", fused=fused)
    assert result.returncode == 0, "\n".join(result.output[-30:])
    assert result.missed == {}, result.summary
    messages: dict[str, dict[int, bytes]] = {t: {} for t in TOPICS}
    for m in read_messages(tmp_path / name, TOPICS, raw=True):
        messages[m.topic].setdefault(m.t_ns, bytes(m.msg))  # (a resend under load: the same)
    return result, messages, np.load(tmp_path / f"{name}.npz")


def test_fused_node_publishes_the_separate_nodes_bytes_in_lockstep(ros_env, tmp_path):
    sep, sep_msgs, sep_trace = _run(ros_env, tmp_path, fused=False)
    fus, fus_msgs, fus_trace = _run(ros_env, tmp_path, fused=True)
    assert fus.report["steps"] == sep.report["steps"] == 3000
    assert set(fus.reports) == {"plant", "observer", "controller", "recorder"}, set(fus.reports)
    assert fus.returncodes == {"recorder": 0, "estimator_controller": 0, "plant": 0}, fus.returncodes
    for topic in TOPICS:
        assert len(sep_msgs[topic]) >= 3000, topic
        assert fus_msgs[topic] == sep_msgs[topic], topic  # same stamps, same CDR bytes
    for key in ("t", "state", "reference"):
        assert np.array_equal(fus_trace[key], sep_trace[key], equal_nan=True), key
    for node, count in (("observer", "estimates"), ("controller", "commands")):
        assert fus.reports[node]["counts"][count] == sep.reports[node]["counts"][count], node
