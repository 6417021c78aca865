"""``quad-gpebo bench``: the schemes timed offline and through the nodes."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .config import config_argument, config_files, load_config


def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    from quad_gpebo_control.params import SCHEMES

    config_argument(parser)
    parser.add_argument("--schemes", nargs="+", default=list(SCHEMES), choices=list(SCHEMES))
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds per run (default 50)")
    parser.add_argument("--skip-nodes", action="store_true", help="only the offline core")
    parser.add_argument("--skip-batch", action="store_true", help="skip the batched Monte Carlo figure")
    parser.add_argument("--skip-compile", action="store_true",
                        help="skip timing numba's first compile (a fresh cache; ~20-40 s)")
    parser.add_argument("--realtime-duration", type=float, default=10.0,
                        help="seconds of each real-time node run (default 10)")
    parser.add_argument("--loops", nargs="+", choices=("separate", "fused"), default=["separate", "fused"],
                        help="node loops to time, side by side (default: both)")
    parser.add_argument("--realtime-runs", type=int, default=1,
                        help="real-time runs at each rate and loop (default 1; the targets ask for 5)")


_WARM = ("import time; t = time.perf_counter(); from quad_sim.cli.warm import warm; "
         "warm(verbose=False); print(time.perf_counter() - t)")


def bench_compile(skip_first: bool = False) -> dict:
    """Seconds to get the kernels ready in a new process: from numba's cache, and compiled afresh."""
    import os
    import subprocess
    import tempfile

    out = {}

    def timed(env) -> float:
        done = subprocess.run([sys.executable, "-c", _WARM], env=env, capture_output=True, text=True, check=True)
        return float(done.stdout.strip().splitlines()[-1])

    if not skip_first:
        with tempfile.TemporaryDirectory(prefix="quad_gpebo_numba_") as tmp:
            out["first_compile_s"] = timed({**os.environ, "NUMBA_CACHE_DIR": tmp})
    out["cache_load_s"] = timed(dict(os.environ))
    return out


def bench_experiment_wall(config) -> float:
    """Wall seconds of ``quad-gpebo experiment`` (3 schemes, no figures) including process start."""
    import subprocess

    cmd = [sys.executable, "-m", "quad_sim.cli", "experiment", "--no-figures", "--no-progress"]
    if config:
        cmd += ["--config", *(str(c) for c in config)]
    start = time.perf_counter()
    subprocess.run(cmd, capture_output=True, check=True)
    return time.perf_counter() - start


def run_bench(args) -> int:
    from ..offline.experiment import scenario_for
    from ..offline.simulation import simulate

    if args.realtime_runs < 1:
        from quad_gpebo_control.errors import ConfigError

        raise ConfigError("--realtime-runs", f"must be at least 1, got {args.realtime_runs}")
    scenario = load_config(args)
    duration = scenario.plant.duration if args.duration is None else args.duration
    c = bench_compile(args.skip_compile)
    print("numba kernels, a new process (import + warm-up of every kernel):")
    if "first_compile_s" in c:
        print(f"  first compile (empty cache): {c['first_compile_s']:.1f} s")
    print(f"  from the cache:              {c['cache_load_s']:.2f} s")
    simulate(scenario_for(scenario, args.schemes[0]), 0.01)  # this process: load the kernels once
    print(f"offline core, {duration:g} s simulated at {scenario.plant.control_rate:g} Hz, one run (compiled kernel):")
    print("(set-up included; CPU: this process's CPU time, less sensitive to other load than wall time)")
    print(f"{'scheme':>8s}{'wall [s]':>10s}{'x real time':>13s}{'us/step':>10s}{'CPU us/step':>13s}")
    for scheme in args.schemes:
        start, cpu = time.perf_counter(), time.process_time()
        simulate(scenario_for(scenario, scheme), duration)
        wall, cpu = time.perf_counter() - start, time.process_time() - cpu
        steps = duration * scenario.plant.control_rate
        print(f"{scheme:>8s}{wall:10.3f}{duration / wall:13.1f}{wall / steps * 1e6:10.2f}{cpu / steps * 1e6:13.2f}")
    print(f"the 3-scheme experiment (quad-gpebo experiment --no-figures), incl. process start: "
          f"{bench_experiment_wall(config_files(args)):.2f} s wall")
    if not args.skip_batch:
        try:
            from ..montecarlo.bench import print_batch_bench
        except ImportError:
            pass
        else:
            print_batch_bench(scenario)
    if not args.skip_nodes:
        from ..launch.via_nodes import bench_nodes
        from quad_gpebo_control.params import one_params_file

        import tempfile

        from quad_sim.ros.stage_bench import callback_costs, format_ring_costs, format_stage_costs, \
            ring_costs, stage_costs

        with tempfile.TemporaryDirectory(prefix="quad_gpebo_config_") as tmp:
            config = one_params_file(config_files(args), tmp)
            print("\none loop message, stage by stage, in this process (rclpy, loopback DDS; us):")
            print(format_stage_costs(stage_costs(config)))
            print("\nthe nodes' own callbacks per pose, fed in this process, no DDS delivery (CPU us, lowest "
                  "median of 5 blocks):")
            print(format_stage_costs(callback_costs(config)))
            print("\na bare rclpy ring of 3 processes (raw pose bytes; the floor of rclpy + Fast DDS; "
                  "CPU per message per process):")
            print(format_ring_costs(ring_costs()))
            reports: dict = {}
            try:
                for loop in args.loops:
                    reports[loop] = bench_nodes(config, duration=duration, realtime_duration=args.realtime_duration,
                                                fused=loop == "fused", realtime_runs=args.realtime_runs)
                reports[args.loops[0]]["lockstep_recording"] = bench_recording(config, duration)
            except KeyboardInterrupt as err:  # the nodes are stopped: the node figures measured so far
                if getattr(err, "partial", None):
                    reports["interrupted"] = err.partial
                print_node_bench(reports, partial=True)
                raise
        print_node_bench(reports)
    return 0


def bench_recording(config, duration: float) -> dict:
    """The lockstep loop with the recorder running: cycles/s, bag size and bytes per second of run."""
    import tempfile

    from ..launch.supervisor import RunInterrupted, launch

    with tempfile.TemporaryDirectory(prefix="quad_gpebo_bench_") as tmp:
        bag = Path(tmp) / "bench"
        result = launch(config, "gpebo", duration=duration, record={"bag_path": str(bag)}, quiet=True)
        if result.failed == "interrupted":
            raise RunInterrupted(result)
        size = sum(f.stat().st_size for f in bag.glob("*") if f.is_file()) if bag.exists() else 0
    report = result.report or {}
    return {"cycles_per_s": report.get("cycles_per_s"), "latency_ms": report.get("latency_ms"),
            "bag_MB": size / 1e6, "bytes_per_s": size / duration, "returncode": result.returncode}


def _late_percent(run: dict) -> str:
    """One real-time run's late + missing commands in % of its steps (``x`` for a run that failed)."""
    if "error" in run:
        return "x"
    return f"{(run['late'] + run['missing']) / max(1, run['steps']) * 100:.2f}"


def print_node_bench(reports: dict, partial: bool = False) -> None:
    """The node figures, one column per loop (``separate``: three processes; ``fused``: plant +
    estimator_controller_node), measured one after the other in this run."""
    print("\nthrough the nodes (processes over DDS, loopback), one column per loop"
          + (", interrupted: the runs done" if partial else "") + ":", flush=partial)
    loops = list(reports)
    rows: list[tuple[str, list]] = []

    def row(name: str, get) -> None:
        values = []
        for loop in loops:
            try:
                values.append(get(reports[loop]))
            except (KeyError, TypeError):
                values.append("-")
        rows.append((name, values))

    row("lockstep cycles/s", lambda r: f"{r['lockstep']['cycles_per_s']:,.0f}")
    row("lockstep pose->command p50/p99 ms", lambda r: "{p50:.3f} / {p99:.3f}".format(**r["lockstep"]["latency_ms"]))
    row("lockstep CPU us/message per node", lambda r: ", ".join(f"{k} {v}" for k, v in
                                                                 r["lockstep"]["node_cpu_us"].items()))
    rates = sorted({rate for r in reports.values() for rate in r.get("realtime", {})}, key=float)
    for rate in rates:
        def rt(r, key, rate=rate):
            return r["realtime"][rate][key]
        row(f"real time {rate} Hz: late / missing of steps", lambda r, rt=rt: (
            f"{rt(r, 'late')} / {rt(r, 'missing')} of {rt(r, 'steps')} "
            f"({(rt(r, 'late') + rt(r, 'missing')) / max(1, rt(r, 'steps')) * 100:.2f} %)"))
        row(f"real time {rate} Hz: missed deadlines", lambda r, rt=rt: rt(r, "missed_deadlines"))
        row(f"real time {rate} Hz: pose->command p50/p99 ms",
            lambda r, rt=rt: "{p50:.3f} / {p99:.3f}".format(**rt(r, "latency_ms")))
        row(f"real time {rate} Hz: tick lateness p99/max ms",
            lambda r, rt=rt: "{p99:.3f} / {max:.3f}".format(**rt(r, "lateness_ms")) if rt(r, "lateness_ms") else "-")
        row(f"real time {rate} Hz: CPU us/message per node",
            lambda r, rt=rt: ", ".join(f"{k} {v}" for k, v in rt(r, "node_cpu_us").items()))
        row(f"real time {rate} Hz: late+missing % per run",
            lambda r, rt=rt: " ".join(_late_percent(run) for run in rt(r, "runs")))
        row(f"real time {rate} Hz: pose->command p99 ms per run",
            lambda r, rt=rt: " ".join("x" if "error" in run else f"{run['latency_ms']['p99']:.2f}"
                                      for run in rt(r, "runs")))
    width = max(len(name) for name, _ in rows) + 2
    cols = [max(len(str(v)) for _, vals in rows for v in [vals[i]]) + 2 for i in range(len(loops))]
    cols = [max(c, len(loop) + 2) for c, loop in zip(cols, loops)]
    print(f"{'':>{width}s}" + "".join(f"{loop:>{c}s}" for loop, c in zip(loops, cols)))
    for name, vals in rows:
        print(f"{name:>{width}s}" + "".join(f"{str(v):>{c}s}" for v, c in zip(vals, cols)))
    for loop, r in reports.items():
        if "lockstep_recording" in r:
            print(f"  lockstep with the recorder ({loop}): {r['lockstep_recording']}")
