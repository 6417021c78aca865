"""A plant that shares no code with ours drives the observer and controller nodes by the README's contract.

test/helpers/foreign_plant.py (plain rclpy + numpy, its own vehicle model) publishes poses and waits for
each command in lockstep, mapping the rotors by name with the README's layout table; the observer and
controller run as their own processes with the shipped paper scenario.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from helpers.procs import stop_process

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"
PLANT = REPO / "test" / "helpers" / "foreign_plant.py"


def _fly(ros_env, tmp_path, *plant_args, steps=1200):
    nodes = [subprocess.Popen([sys.executable, "-m", f"quad_gpebo_control.ros.{name}_node", "--ros-args",
                               "-r", "__ns:=/quad", "--params-file", str(CONFIG)],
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
    print({k: v for k, v in got.items() if k != "commands"})
    return got


@pytest.mark.integration
def test_a_foreign_plant_flies_the_helix_by_the_readme_contract(ros_env, tmp_path):
    got = _fly(ros_env, tmp_path, "--resend-at", "700")
    assert got["steps"] == 1200
    assert got["names"] == ["rotor_1", "rotor_2", "rotor_3", "rotor_4"]
    assert got["stamps_match"]  # every command carried the stamp of the pose it answers
    assert got["repeat_equal"] is True  # a pose sent twice is answered with the same command
    assert got["max_tilt_deg"] < 30.0  # the paper scenario engages with the filter at the attitude (~12 deg)
    assert got["max_error_after_1s"] < 0.05
