"""The plant's real-time ticks wait with a 1 us timer slack (quad_gpebo_control/ros/spin.py, ``tight_timer_slack``)."""

from __future__ import annotations

import subprocess
import sys

import pytest


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="PR_SET_TIMERSLACK is Linux's")
def test_tight_timer_slack_sets_the_threads_slack():
    code = ("from quad_gpebo_control.ros.spin import tight_timer_slack\n"
            "before = open('/proc/self/timerslack_ns').read().strip()\n"
            "ok = tight_timer_slack(2000)\n"
            "print(before, ok, open('/proc/self/timerslack_ns').read().strip())")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True, timeout=60)
    before, ok, after = out.stdout.split()
    assert ok == "True" and after == "2000" and before != "2000"
