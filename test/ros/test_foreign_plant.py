"""A plant that shares no code with ours drives the observer and controller nodes by the README's contract.

test/helpers/foreign_plant.py (plain rclpy + numpy, its own vehicle model) publishes poses and waits for
each command in lockstep, mapping the rotors by name with the README's layout table; the observer and
controller run as their own processes with the shipped paper scenario.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import pytest

from helpers.procs import stop_process

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"
PLANT = REPO / "test" / "helpers" / "foreign_plant.py"


def _fly(ros_env, tmp_path, *plant_args, steps=1200, params=(CONFIG,), node_args=()):
    files = [arg for path in params for arg in ("--params-file", str(path))]
    nodes = [subprocess.Popen([sys.executable, "-m", f"quad_gpebo_control.ros.{name}_node", "--ros-args",
                               "-r", "__ns:=/quad", *files, *node_args],
                              env=ros_env.env, cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
             for name in ("observer", "controller")]
    out = tmp_path / "plant.json"
    try:
        subprocess.run([sys.executable, str(PLANT), "--out", str(out), "--steps", str(steps), *plant_args],
                       env=ros_env.env, cwd=REPO, check=True, timeout=180)
    finally:
        for proc in nodes:
            stop_process(proc)
    got = json.loads(out.read_text())
    got["controller_output"] = nodes[1].stdout.read() if nodes[1].stdout else ""
    return got


@pytest.mark.integration
def test_a_foreign_plant_flies_the_helix_by_the_readme_contract(ros_env, tmp_path):
    got = _fly(ros_env, tmp_path, "--resend-at", "700", node_args=("-p", "wrench:=true"))
    assert got["steps"] == 1200
    assert got["names"] == ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
    assert got["stamps_match"]  # every command carried the stamp of the pose it answers
    assert got["repeat_equal"] is True  # a pose sent twice is answered with the same command
    assert got["max_tilt_deg"] < 30.0  # the paper scenario engages with the filter at the attitude (~12 deg)
    assert got["max_error_after_1s"] < 0.05
    # the achieved wrench is what this stack's own mixer makes of the commands (a stack with its own mixer)
    assert got["wrenches"] >= 1000 and got["wrench_max_error"] < 1e-9


@pytest.mark.integration
def test_a_wrong_rotor_order_is_reported_within_a_fraction_of_a_second(ros_env, tmp_path):
    """The plant's bridge swaps rotor_1 and rotor_2: the vehicle answers roll and pitch commands backwards.
    The controller says so (an error line naming the rotor order, within 0.5 s of flight) before it crashes."""
    hummingbird = REPO / "config" / "vehicles" / "hummingbird.yaml"
    got = _fly(ros_env, tmp_path, "--vehicle", "hummingbird", "--swap", steps=1000, params=(CONFIG, hummingbird),
               node_args=("-p", "rotors.order:=[1, 2, 3, 4]"))
    lines = [line for line in got["controller_output"].splitlines() if "rotor order" in line]
    assert lines, got["controller_output"][-2000:]
    step = int(re.search(r"step (\d+):", lines[0]).group(1))
    assert step < 500


@pytest.mark.integration
def test_the_right_rotor_order_raises_no_alarm(ros_env, tmp_path):
    hummingbird = REPO / "config" / "vehicles" / "hummingbird.yaml"
    got = _fly(ros_env, tmp_path, "--vehicle", "hummingbird", steps=1200, params=(CONFIG, hummingbird),
               node_args=("-p", "rotors.order:=[1, 2, 3, 4]"))
    assert got["steps"] == 1200 and got["max_tilt_deg"] < 30.0
    assert "rotor order" not in got["controller_output"]
