"""``quad-gpebo bench``'s cost tables (quad_gpebo_control/ros/stage_bench.py): what they measure runs and counts."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from quad_gpebo_control.ros.stage_bench import RING_EXECUTORS, format_ring_costs, ring_costs

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"


def test_callback_costs_times_each_nodes_callbacks(ros_env):
    code = ("import json; from quad_gpebo_control.ros.stage_bench import callback_costs; "
            f"print('COSTS', json.dumps(callback_costs({str(CONFIG)!r}, n=60)))")
    done = subprocess.run([sys.executable, "-c", code], env=ros_env.env, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    line = [x for x in done.stdout.splitlines() if x.startswith("COSTS ")][-1]
    costs = json.loads(line[len("COSTS "):])
    assert set(costs) == {"observer callbacks", "controller callbacks", "fused callback",
                          "fused callback, publish stubbed"}
    assert all(math.isfinite(v) and 0 < v < 1e5 for v in costs.values()), costs
    assert "rejected" not in done.stderr  # every pose was taken in order, each node computed every step


def test_bare_ring_passes_every_message_with_each_executor(ros_env):
    ring = ring_costs(n=200, domain_id=ros_env.domain_id)
    assert list(ring) == list(RING_EXECUTORS)
    for executor, r in ring.items():
        assert r["messages"] == 200, (executor, r)
        assert r["cycles_per_s"] > 0 and r["cpu_us"] > 0
        assert r["threads_us"]["main"] > 0
    assert format_ring_costs(ring).count("\n") == len(RING_EXECUTORS)
