"""The recorder's count is a verdict (issue 22, item 6): what the launcher computes from the nodes' reports.

No ROS: :func:`missed_messages`, :func:`recorder_verdict` and :func:`summary_line` on hand-made reports (the
full recorded runs, where ``missed == {}``, are in test_traffic_nodes.py and the Ctrl-C test).
"""

from __future__ import annotations

import pytest

from quad_sim.launch.summary import missed_messages, recorder_verdict, summary_line

NODES = ("plant", "observer", "controller")


def _reports(written_pose: int, with_observer: bool = True) -> dict:
    reports = {
        "plant": {"steps": 1000, "wall_s": 1.0, "cycles_per_s": 1000.0, "counts": {},
                  "published": {"/quad/pose": 1000, "/quad/diagnostics": 3}},
        "controller": {"counts": {"commands": 1000}, "published": {"/quad/rotor_speeds": 1000}},
        "recorder": {"messages": written_pose + 1000, "counts": {"/quad/pose": written_pose,
                                                                "/quad/rotor_speeds": 1000,
                                                                "/quad/diagnostics": 1}},
    }
    if with_observer:
        reports["observer"] = {"counts": {"estimates": 1000}, "published": {}}
    return reports


def test_a_recorder_that_wrote_everything_missed_nothing():
    missed = missed_messages(_reports(1000), NODES)
    assert missed == {}  # (diagnostics excluded: each node publishes a last one as it stops)
    assert recorder_verdict(missed, lossless=True) is None
    assert "recorder 2000 messages, missed 0" in summary_line(_reports(1000), missed, None)


def test_one_message_lost_in_a_thousand_is_named():
    missed = missed_messages(_reports(999), NODES)
    assert missed == {"/quad/pose": 1}
    line = summary_line(_reports(999), missed, None)
    assert "missed 1 (/quad/pose 1)" in line, line


@pytest.mark.parametrize("lossless, head", [(True, "error: "), (False, "warning: ")])
def test_a_loss_fails_a_lockstep_run_and_is_reported_in_real_time(lossless, head):
    line = recorder_verdict({"/quad/pose": 1}, lossless)
    assert line == head + ("the recorder did not write every message of the lockstep run: " if lossless else
                           "the recorder did not write every message of the run: ") + "it missed 1 (/quad/pose 1)"


def test_a_missing_report_is_no_pass():
    assert missed_messages(_reports(1000, with_observer=False), NODES) is None
    assert missed_messages({k: v for k, v in _reports(1000).items() if k != "recorder"}, NODES) is None
    assert recorder_verdict(None, lossless=True).startswith("error: ")
    assert "missed ? (a node's report is missing)" in summary_line(_reports(1000), None, None)
