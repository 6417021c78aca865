"""Where a loop process runs (quad_gpebo_control/ros/sched.py): ``cpu_affinity`` and, in real time,
``thread_priority`` (SCHED_FIFO), ros2_control's parameters."""

from __future__ import annotations

import os
import subprocess
import sys

import pytest

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.ros.sched import cpu_set, real_time_policy

linux = pytest.mark.skipif(not hasattr(os, "sched_getaffinity"), reason="CPU affinity is Linux's")


@linux
def test_cpu_set_takes_every_cpu_or_cpus_this_process_may_use():
    assert cpu_set([-1]) is None
    first = min(os.sched_getaffinity(0))
    assert cpu_set([first]) == {first}
    with pytest.raises(ConfigError, match=r"parameter 'cpu_affinity': CPU \[4096\] is not available"):
        cpu_set([first, 4096])
    with pytest.raises(ConfigError, match="parameter 'cpu_affinity': got \\[-1, 0\\]"):
        cpu_set([-1, 0])


def test_priority_zero_keeps_the_normal_policy():
    assert real_time_policy(0) == (False, "thread_priority 0: the normal scheduling policy")


@linux
def test_the_policy_reaches_every_thread_or_is_refused_with_what_to_do():
    """In a child: every thread (one started before, one after) is SCHED_FIFO at 7, or the refusal says how."""
    code = (
        "import os, threading, time\n"
        "from quad_gpebo_control.ros.sched import real_time_policy\n"
        "ev = threading.Event()\n"
        "t = threading.Thread(target=ev.wait, daemon=True); t.start()\n"
        "done, what = real_time_policy(7)\n"
        "t2 = threading.Thread(target=ev.wait, daemon=True); t2.start(); time.sleep(0.05)\n"
        "pol = {os.sched_getscheduler(int(x)) for x in os.listdir('/proc/self/task')} if done else set()\n"
        "print(done, pol == {os.SCHED_FIFO}, what)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    done, all_fifo, what = out.stdout.split(" ", 2)
    if done == "True":
        assert all_fifo == "True" and "SCHED_FIFO priority 7 on 2 threads" in what
    else:
        assert "refused" in what and "ulimit -r" in what
