"""``quad-gpebo bench``'s cost tables (quad_sim/ros/stage_bench.py): what they measure runs and counts."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

from quad_sim.ros.stage_bench import RING_LOOPS, format_ring_costs, ring_costs

REPO = Path(__file__).resolve().parents[2]
CONFIG = REPO / "config" / "paper.yaml"


def test_callback_costs_times_each_nodes_callbacks(ros_env):
    code = ("import json; from quad_sim.ros.stage_bench import callback_costs; "
            f"print('COSTS', json.dumps(callback_costs({str(CONFIG)!r}, n=60)))")
    done = subprocess.run([sys.executable, "-c", code], env=ros_env.env, capture_output=True, text=True, timeout=180)
    assert done.returncode == 0, done.stderr[-2000:]
    line = [x for x in done.stdout.splitlines() if x.startswith("COSTS ")][-1]
    costs = json.loads(line[len("COSTS "):])
    assert set(costs) == {"observer callbacks", "controller callbacks", "fused callback",
                          "fused callback, publish stubbed"}
    assert all(math.isfinite(v) and 0 < v < 1e5 for v in costs.values()), costs
    assert "rejected" not in done.stderr  # every pose was taken in order, each node computed every step


def test_bare_ring_passes_every_message_with_each_loop(ros_env):
    ring = ring_costs(n=200, domain_id=ros_env.domain_id)
    assert list(ring) == ["events, reliable", "waitset, reliable", "events, best effort"] == \
        [f"{e}, {r}" for e, r in RING_LOOPS]
    for loop, r in ring.items():
        assert r["messages"] == 200, (loop, r)
        assert r["cycles_per_s"] > 0 and r["cpu_us"] > 0
        assert r["threads_us"]["main"] > 0
    assert format_ring_costs(ring).count("\n") == len(RING_LOOPS)


def _run(late: int, p99: float) -> dict:
    return dict(steps=1000, missed_deadlines=0, late=late, missing=1, stale_ticks=late + 1, out_of_order=0,
                watchdog_ticks=0, latency_ms={"p50": 0.2, "p99": p99, "max": 2 * p99},
                lateness_ms={"p50": 0.01, "p99": 0.1, "max": 0.3}, node_cpu_us={"observer": "100"})


def test_bench_prints_every_real_time_run(capsys):
    from quad_sim.cli.bench import print_node_bench

    runs = [_run(4, 0.41), {"error": "bench realtime run failed"}, _run(19, 1.25)]
    report = {"lockstep": {"cycles_per_s": 1234.0, "latency_ms": {"p50": 0.2, "p99": 0.5, "max": 1.0},
                           "node_cpu_us": {"observer": "100"}},
              "realtime": {"1000": dict(runs[0], runs=runs)}}
    print_node_bench({"fused": report})
    out = capsys.readouterr().out
    late = next(line for line in out.splitlines() if "late+missing % per run" in line)
    assert late.split()[-3:] == ["0.50", "x", "2.00"], late  # (late + missing) / steps, a failed run as x
    p99 = next(line for line in out.splitlines() if "p99 ms per run" in line)
    assert p99.split()[-3:] == ["0.41", "x", "1.25"], p99
    assert "1,234" in out


def test_bench_refuses_fewer_than_one_real_time_run():
    done = subprocess.run([sys.executable, "-m", "quad_sim.cli", "bench", "--realtime-runs", "0"],
                          capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["error: parameter '--realtime-runs': must be at least 1, got 0"]
