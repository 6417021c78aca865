"""``quad-gpebo``: the project's command line.

Every subcommand is a function ``run(args) -> int`` with its own ``--help``;
expected failures (bad parameters, unreadable bags) print one ``error:`` line
and exit 2, never a traceback.

Subcommands living in other modules are registered in :data:`COMMANDS` as
``name -> (module, add_arguments, run, help)`` and imported only when used.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import time
from pathlib import Path

from quad_gpebo_control.blas import single_threaded_blas
from quad_gpebo_control.errors import ConfigError, QuadGpeboError

COMMANDS: dict[str, tuple[str, str, str, str]] = {
    "experiment": (__name__, "add_experiment_arguments", "run_experiment",
                   "run the paper's experiment (three schemes) and print ISE/IAE beside the paper"),
    "bench": (__name__, "add_bench_arguments", "run_bench", "time the schemes offline and through the nodes"),
    "vehicle": (__name__, "add_vehicle_arguments", "run_vehicle",
                "a vehicle's derived numbers: hover speed, headroom, the scaled disturbance, restart_period auto"),
    "params": (__name__, "add_params_arguments", "run_params",
               "print every node parameter (name, default, unit, allowed values, meaning) as Markdown"),
    "launch": ("quad_sim.launch.commands", "add_launch_arguments", "run_launch",
               "start plant, observer and controller nodes as separate processes"),
    "evaluate": ("quad_sim.bag.evaluate", "add_evaluate_arguments", "run_evaluate",
                 "metrics and figures from recorded bags alone"),
    "reestimate": ("quad_sim.bag.evaluate", "add_reestimate_arguments", "run_reestimate",
                   "run an observer offline over a bag and evaluate it against the bag's truth"),
    "play": ("quad_gpebo_control.bag.commands", "add_play_arguments", "run_play",
             "republish a bag's topics with their original timing"),
    "bag": ("quad_gpebo_control.bag.commands", "add_bag_arguments", "run_bag", "bag info / repair"),
    "sweep": ("quad_sim.montecarlo.commands", "add_sweep_arguments", "run_sweep",
              "Monte Carlo robustness study of every scheme"),
    "tune": ("quad_sim.montecarlo.commands", "add_tune_arguments", "run_tune",
             "pick each observer's bandwidth by one rule and compare fairly"),
}


def _config_argument(parser: argparse.ArgumentParser) -> None:
    from quad_gpebo_control.params import default_config_path

    parser.add_argument("--config", type=Path, nargs="+", default=None, metavar="FILE",
                        help="ROS 2 params file(s), layered: a later file wins (default: the paper scenario, "
                             f"{default_config_path()})")
    parser.add_argument("--vehicle", default=None, metavar="NAME",
                        help="fly a shipped vehicle: config/vehicles/NAME.yaml layered over --config (its helix, "
                             "disturbance scaled to its authority, limited rotors; docs/vehicles.md)")


def config_files(args) -> list[Path]:
    """The params files of ``--config`` and ``--vehicle``, first to last (an unknown vehicle: ConfigError)."""
    from quad_gpebo_control.params import default_config_path, vehicle_path

    files = list(args.config or [default_config_path()])
    if getattr(args, "vehicle", None):
        files.append(vehicle_path(args.vehicle))
    return files


def _load(args):
    from quad_gpebo_control.params import load_scenario

    return load_scenario(config_files(args))


# ---------------------------------------------------------------- experiment

def add_experiment_arguments(parser: argparse.ArgumentParser) -> None:
    from quad_gpebo_control.params import (ACTUATOR_MODES, FILTER_SCHEMES, FILTER_STARTS, PLANT_BACKENDS, SCHEMES,
                                           SMOOTHING_KINDS)

    _config_argument(parser)
    parser.add_argument("--schemes", nargs="+", default=list(SCHEMES), choices=list(SCHEMES),
                        help="scheme ids (default: all three)")
    parser.add_argument("--duration", type=float, default=None, help="seconds (default: the scenario's)")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    parser.add_argument("--figures", type=Path, default=Path("results/figures"),
                        help="directory for the PNG figures (default: results/figures)")
    parser.add_argument("--no-figures", action="store_true", help="skip the figures")
    parser.add_argument("--via-nodes", action="store_true",
                        help="run every scheme through the three ROS 2 nodes (lockstep over DDS), recorded to bags")
    parser.add_argument("--bags", type=Path, default=Path("bags"),
                        help="with --via-nodes: where the bags go (default: bags/<scheme>-<UTC time>)")
    parser.add_argument("--no-record", action="store_true", help="with --via-nodes: no bags (and no figures)")
    parser.add_argument("--eso-sweep", nargs="*", type=float, default=None, metavar="W",
                        help="also sweep the ESO bandwidth [rad/s] (no values: a default grid)")
    parser.add_argument("--actuator", choices=ACTUATOR_MODES, default=None,
                        help="override actuator.mode (limited: real rotors, w in [0, rotor_speed_max])")
    parser.add_argument("--loop", choices=("continuous", "sampled"), default=None,
                        help="override plant.loop: 'sampled' (the nodes' loop, default) or 'continuous' "
                             "(the paper-style reference, quad_sim/offline/continuous.py)")
    parser.add_argument("--filter-start", choices=FILTER_STARTS, default=None,
                        help="override command_filter.start (where phi_d, theta_d start)")
    parser.add_argument("--filter-scheme", choices=FILTER_SCHEMES, default=None,
                        help="override command_filter.scheme (the sampled loop's filter discretisation)")
    parser.add_argument("--smoothing", choices=SMOOTHING_KINDS, default=None,
                        help="override controller.smoothing.kind (the shaping term's remedy, docs/smoothness.md)")
    parser.add_argument("--smoothing-width", type=float, default=None, metavar="W",
                        help="override controller.smoothing.width (in units of the resolution width w_h)")
    parser.add_argument("--ranges", action="store_true",
                        help="also CNFTSM+ARGPEBO at the 8 corners of the paper's gamma, a1, b1 ranges, both loops")
    parser.add_argument("--discretisation", action="store_true",
                        help="also swap one discretised part at a time (continuous -> sampled loop), ARGPEBO")
    parser.add_argument("--plant", choices=PLANT_BACKENDS, default=None,
                        help="override plant.backend: 'numba' (the paper's model) or 'rotorpy' (RotorPy's "
                             "Multirotor, an optional extra); a backend other than numba also flies the same "
                             "vehicle on numba and prints both side by side")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


def with_actuator(scenario, mode: str | None):
    """The scenario with ``actuator.mode`` replaced in the plant and the controller."""
    import dataclasses

    if mode is None:
        return scenario
    plant = dataclasses.replace(scenario.plant, actuator=dataclasses.replace(scenario.plant.actuator, mode=mode))
    controller = dataclasses.replace(scenario.controller,
                                     actuator=dataclasses.replace(scenario.controller.actuator, mode=mode))
    return dataclasses.replace(scenario, plant=plant, controller=controller)


def run_experiment_via_nodes(args, scenario, duration: float) -> tuple[dict, dict]:
    """Each scheme through the three nodes (lockstep over DDS), recorded to a bag under ``--bags``.

    The table uses the live metrics (the plant's trace); the figures come from
    the bags, and the metrics recomputed from each bag are checked against
    the live ones (same samples: equal to rounding).
    """
    from datetime import datetime, timezone

    from ..bag.evaluate import load_run
    from ..offline.experiment import metrics_of
    from ..launch.via_nodes import run_via_nodes
    from quad_gpebo_control.params import one_params_file

    import tempfile

    results, logs = {}, {}
    tmp = tempfile.TemporaryDirectory(prefix="quad_gpebo_config_")
    config = one_params_file(config_files(args), tmp.name)
    for scheme in args.schemes:
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        bag = args.bags / f"{scheme}-{stamp}"
        print(f"{scheme}: running plant, observer, controller{', recorder' if not args.no_record else ''} ...",
              flush=True)
        record = None if args.no_record else {"bag_path": str(bag)}
        extra = {"plant": {"backend": args.plant}} if args.plant else None
        try:
            run = run_via_nodes(config, [scheme], duration=duration, record=record, extra_params=extra)
        except KeyboardInterrupt:  # the nodes are stopped: the schemes done so far, then the partial run
            if results:
                from ..offline.experiment import format_table

                print(format_table(results), flush=True)
            print(f"{scheme}: interrupted" + ("" if args.no_record else f", bag {bag} (partial)"), flush=True)
            raise
        results[scheme] = run["schemes"][scheme]
        report = run["runs"][scheme] or {}
        print(f"{scheme}: {report.get('steps', '?')} steps, {report.get('cycles_per_s', float('nan')):.0f} "
              f"cycles/s" + ("" if args.no_record else f", bag {bag}"), flush=True)
        if record is not None:
            missed = run.get("missed", {}).get(scheme)
            lost = "?" if missed is None else sum(missed.values())
            print(f"{scheme}: recorder missed {lost} of the messages the nodes "
                  "published (lockstep: the recorder gates the plant)", flush=True)
            logs[scheme] = load_run(bag)
            from_bag = metrics_of(logs[scheme], model=scenario.plant.model)
            results[scheme]["smoothness"] = from_bag["smoothness"]  # the plant's trace has no rotor speeds
            worst = max(abs(from_bag[m][a] - results[scheme][m][a]) / abs(results[scheme][m][a])
                        for m in ("ISE", "IAE") for a in "xyz")
            print(f"{scheme}: metrics recomputed from the bag alone differ from the live ones by {worst:.1e} "
                  "(relative, worst axis)", flush=True)
    tmp.cleanup()
    return results, logs


def _with_smoothing(scenario, kind: str | None, width: float | None, via_nodes: bool):
    """The scenario with ``controller.smoothing`` overridden (offline runner only), validated as from a file."""
    import dataclasses

    from quad_gpebo_control.params import SmoothingParams, build

    if via_nodes:
        raise ConfigError("smoothing", "--smoothing/--smoothing-width are for the offline runner; "
                          "set them in the params file")
    sm = scenario.controller.smoothing
    sm = build(SmoothingParams, {"smoothing.kind": sm.kind if kind is None else kind,
                                 "smoothing.width": sm.width if width is None else width}, "smoothing.")
    return dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, smoothing=sm))


def run_experiment(args) -> int:
    from tqdm import tqdm

    from ..offline.experiment import LOOPS, PAPER_TABLE, actuator_metrics, discretisation_study, eso_sweep, \
        format_actuator, format_backends, format_discretisation, format_ranges, format_smoothness, format_sweep, \
        format_table, metrics_of, ordering_holds, ranges, run_schemes, with_backend, with_loop, write_json

    scenario = with_backend(with_loop(with_actuator(_load(args), args.actuator), args.loop), args.plant)
    if scenario.plant.backend == "rotorpy":
        from quad_sim.rotorpy_plant import quad_params, require_rotorpy

        require_rotorpy()
        quad_params(scenario.plant)  # a vehicle RotorPy cannot represent: one line, nothing run
    if args.filter_start or args.filter_scheme:
        import dataclasses

        if args.via_nodes:
            raise ConfigError("command_filter", "--filter-start/--filter-scheme are for the offline runner; "
                              "set them in the params file")
        cf = scenario.controller.command_filter
        cf = dataclasses.replace(cf, start=args.filter_start or cf.start, scheme=args.filter_scheme or cf.scheme)
        scenario = dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller,
                                                                                command_filter=cf))
    if args.smoothing or args.smoothing_width is not None:
        scenario = _with_smoothing(scenario, args.smoothing, args.smoothing_width, args.via_nodes)
    duration = scenario.plant.duration if args.duration is None else args.duration
    if args.via_nodes:
        if args.actuator:
            raise ConfigError("actuator.mode", "--actuator is for the offline runner; set it in the params file")
        if scenario.plant.loop != "sampled":
            raise ConfigError("loop", f"got {scenario.plant.loop!r} with --via-nodes; allowed: 'sampled' "
                              "(the nodes run the sampled loop; 'continuous' is offline only)")
        results, logs = run_experiment_via_nodes(args, scenario, duration)
        payload = {"schemes": results}
    else:
        steps = int(round(duration * scenario.plant.control_rate)) * len(args.schemes)
        with tqdm(total=steps, unit="step", disable=args.no_progress, desc="simulating") as bar:
            logs = run_schemes(scenario, args.schemes, duration, progress=bar.update)
        results = {s: {**metrics_of(log, model=scenario.plant.model), **actuator_metrics(log, scenario)}
                   for s, log in logs.items()}
        payload = {"schemes": results}
        if scenario.plant.backend != "numba":  # the same vehicle on our own plant, for the side-by-side table
            own = with_backend(scenario, "numba")
            with tqdm(total=steps, unit="step", disable=args.no_progress, desc="numba plant") as bar:
                own_logs = run_schemes(own, args.schemes, duration, progress=bar.update)
            payload["numba"] = {s: {**metrics_of(log, model=own.plant.model), **actuator_metrics(log, own)}
                                for s, log in own_logs.items()}
    payload.update(plant=scenario.plant.backend)
    payload.update(paper=PAPER_TABLE, config=str(scenario.source), vehicle=args.vehicle, duration=duration,
                   mode="nodes" if args.via_nodes else "offline", loop=scenario.plant.loop,
                   command_filter={"start": scenario.controller.command_filter.start,
                                   "scheme": scenario.controller.command_filter.scheme})
    print(f"loop: {scenario.plant.loop}, command filter start: {scenario.controller.command_filter.start}, "
          f"scheme: {scenario.controller.command_filter.scheme}")
    print(format_table(results))
    print(format_smoothness(results))
    if any("rotor_speed_range" in m for m in results.values()):
        print(format_actuator(results))
    if "numba" in payload:
        print(f"the same vehicle on plant {scenario.plant.backend!r} and on our own ('numba'):")
        print(format_backends({scenario.plant.backend: results, "numba": payload["numba"]}))
        print()
    if all(s in results for s in ("nftsm", "eso", "gpebo")):
        for metric in ("ISE", "IAE"):
            held = ordering_holds(results, metric)
            print(f"paper's ordering NFTSM > CNFTSM+ESO > CNFTSM+ARGPEBO ({metric}): "
                  + ", ".join(f"{a}: {'holds' if ok else 'does not hold'}" for a, ok in held.items()))
        payload["ordering_holds"] = {m: ordering_holds(results, m) for m in ("ISE", "IAE")}
    if args.eso_sweep is not None:
        grid = args.eso_sweep or [5, 10, 20, 50, 100, 200, 500, 1000]
        steps = int(round(duration * scenario.plant.control_rate)) * len(grid)
        with tqdm(total=steps, unit="step", disable=args.no_progress, desc="ESO sweep") as bar:
            sweep = eso_sweep(scenario, grid, duration, progress=bar.update)
        print()
        print(format_sweep(sweep, results.get("gpebo"), results.get("nftsm")))
        payload["eso_sweep"] = sweep
    if args.ranges:
        steps = int(round(duration * scenario.plant.control_rate)) * 8 * len(LOOPS)
        with tqdm(total=steps, unit="step", disable=args.no_progress, desc="ranges") as bar:
            table = ranges(scenario, LOOPS, duration, progress=bar.update)
        print()
        print("CNFTSM+ARGPEBO at the corners of the paper's ranges (all channels alike):")
        print(format_ranges(table))
        payload["ranges"] = table
    if args.discretisation:
        steps = int(round(duration * scenario.plant.control_rate)) * 8
        with tqdm(total=steps, unit="step", disable=args.no_progress, desc="discretisation") as bar:
            study = discretisation_study(scenario, "gpebo", duration, progress=bar.update)
        print()
        print("CNFTSM+ARGPEBO, one discretised part swapped at a time:")
        print(format_discretisation(study))
        payload["discretisation"] = study
    if logs and not args.no_figures:
        from ..offline.plots import save_figures

        paths = save_figures(logs, args.figures, model=scenario.plant.model)
        print(f"figures: {', '.join(str(p) for p in paths)}")
    if args.json:
        write_json(args.json, payload)
        print(f"results: {args.json}")
    return 0


# ---------------------------------------------------------------- bench

def add_bench_arguments(parser: argparse.ArgumentParser) -> None:
    from quad_gpebo_control.params import SCHEMES

    _config_argument(parser)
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

    scenario = _load(args)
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

        from quad_gpebo_control.ros.stage_bench import format_stage_costs, stage_costs

        with tempfile.TemporaryDirectory(prefix="quad_gpebo_config_") as tmp:
            config = one_params_file(config_files(args), tmp)
            print("\none loop message, stage by stage, in this process (rclpy, loopback DDS; us):")
            print(format_stage_costs(stage_costs(config)))
            reports: dict = {}
            try:
                for loop in args.loops:
                    reports[loop] = bench_nodes(config, duration=duration, realtime_duration=args.realtime_duration,
                                                fused=loop == "fused")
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
    width = max(len(name) for name, _ in rows) + 2
    cols = [max(len(str(v)) for _, vals in rows for v in [vals[i]]) + 2 for i in range(len(loops))]
    cols = [max(c, len(loop) + 2) for c, loop in zip(cols, loops)]
    print(f"{'':>{width}s}" + "".join(f"{loop:>{c}s}" for loop, c in zip(loops, cols)))
    for name, vals in rows:
        print(f"{name:>{width}s}" + "".join(f"{str(v):>{c}s}" for v, c in zip(vals, cols)))
    for loop, r in reports.items():
        if "lockstep_recording" in r:
            print(f"  lockstep with the recorder ({loop}): {r['lockstep_recording']}")


# ---------------------------------------------------------------- vehicle

def add_vehicle_arguments(parser: argparse.ArgumentParser) -> None:
    _config_argument(parser)


def vehicle_report(scenario) -> str:
    """What :mod:`.params.vehicles` derives from a scenario's vehicle, beside what the files set."""
    from quad_gpebo_control.model import RigidBody
    from quad_gpebo_control.params import auto_restart_period, disturbance_gains, hover_headroom

    m, a = scenario.plant.model, scenario.plant.actuator
    body = RigidBody.from_params(m)
    w_h = body.hover_speed()
    lines = [f"vehicle: {scenario.source}",
             f"  mass {m.mass:g} kg, inertia {', '.join(f'{v:g}' for v in m.inertia)} kg m^2, arm {m.arm_length:g} m, "
             f"C_T {m.c_t:g}, C_m {m.c_m:g}, k_t {m.k_t:g}, k_c {m.k_c:g}",
             f"  rotors: {a.mode}, [{a.rotor_speed_min:g}, {a.rotor_speed_max:g}] rad/s, topic order "
             f"{list(scenario.plant.rotors.order)}; hover {w_h:.6g} rad/s, thrust/weight "
             f"{4 * m.c_t * a.rotor_speed_max ** 2 / (m.mass * m.gravity):.3g} (at rotor_speed_max)",
             f"  drag A_i: {', '.join(f'{v + 0.0:.4g}' for v in body.drag)} 1/s"]
    force, torque = disturbance_gains(m, a)
    if a.mode == "limited":
        collective, torques = hover_headroom(m, a)
        lines.append(f"  headroom at hover: collective {collective:.4g} m/s^2, roll/pitch/yaw "
                     f"{', '.join(f'{v:.4g}' for v in torques)} rad/s^2")
    d = scenario.plant.disturbance
    lines += [f"  disturbance gains by the rule: force {', '.join(f'{v:.4g}' for v in force)}, torque "
              f"{', '.join(f'{v:.4g}' for v in torque)}; the files give force "
              f"{', '.join(f'{v:.4g}' for v in d.force.gain)}, torque {', '.join(f'{v:.4g}' for v in d.torque.gain)}",
              f"  restart_period auto: {auto_restart_period(m):.4g} s; the files give "
              f"{scenario.observer.gpebo.restart_period:.4g} s",
              f"  command_filter.start: {scenario.controller.command_filter.start}"]
    return "\n".join(lines)


def run_vehicle(args) -> int:
    print(vehicle_report(_load(args)))
    return 0


# ---------------------------------------------------------------- params

def add_params_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--node", choices=("plant", "observer", "controller", "recorder", "player"), default=None,
                        help="only this node (default: all)")
    parser.add_argument("--write", type=Path, default=None, metavar="FILE",
                        help=f"replace the tables between {TABLE_START}... and {TABLE_END} in FILE "
                             "(docs/parameters.md) instead of printing them")


TABLE_START = "<!-- PARAMETER TABLE"
TABLE_END = "<!-- END PARAMETER TABLE -->"


def _cell(text: str) -> str:
    """Text safe inside a Markdown table cell."""
    return text.replace("|", "\\|")


def parameter_table(node: str | None = None) -> str:
    """The Markdown parameter tables of docs/parameters.md (generated from the schemas and ``NODE_LOCAL``)."""
    from quad_gpebo_control.params import NODE_LOCAL, NODE_SCHEMAS, parameter_specs

    out = []
    for name in (*NODE_SCHEMAS, *(n for n in NODE_LOCAL if n not in NODE_SCHEMAS)):
        if node and name != node:
            continue
        out += [f"#### `{name}`", "", "| parameter | default | unit | allowed | run-time | meaning |",
                "|---|---|---|---|---|---|"]
        schema_specs = parameter_specs(NODE_SCHEMAS[name]) if name in NODE_SCHEMAS else []
        for spec in [*schema_specs, *NODE_LOCAL.get(name, ())]:
            default = spec.default
            if isinstance(default, tuple) and len(set(default)) == 1 and len(default) > 1:
                default = f"{default[0]!r} x{len(default)}"
            out.append(f"| `{spec.name}` | `{default}` | {spec.unit} | {spec.allowed()} | "
                       f"{'no' if spec.read_only else 'yes'} | {_cell(spec.doc)} |")
        out.append("")
    return "\n".join(out)


def tables_in(text: str, name: str = "the page") -> tuple[int, int]:
    """Start and end offsets of the generated block of ``text`` (between the two markers)."""
    start = text.find(TABLE_START)
    end = text.find(TABLE_END, start + 1) if start >= 0 else -1
    if end < 0:
        raise ConfigError("--write", f"{name} has no {TABLE_START} ... --> and {TABLE_END} markers")
    return text.index("-->", start) + 3, end


def run_params(args) -> int:
    table = parameter_table(args.node)
    if args.write is None:
        print(table)
        return 0
    try:
        text = args.write.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError("--write", f"cannot read {args.write}: {err.strerror}") from None
    start, end = tables_in(text, str(args.write))
    args.write.write_text(f"{text[:start]}\n\n{table.strip()}\n{text[end:]}", encoding="utf-8")
    print(f"params: tables written to {args.write}")
    return 0


# ---------------------------------------------------------------- main

def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="quad-gpebo",
        description="ARGPEBO + CNFTSM quadcopter control: the paper's experiment, ROS 2 nodes, bags, studies.")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, (module, add, run, help_text) in COMMANDS.items():
        try:
            mod = importlib.import_module(module)
        except ModuleNotFoundError as err:
            if err.name and module.startswith(err.name):
                continue  # a part not written or not installed
            raise
        if not hasattr(mod, add):
            continue
        p = sub.add_parser(name, help=help_text, description=help_text)
        getattr(mod, add)(p)
        p.set_defaults(_run=getattr(mod, run))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Parse ``argv``, run the subcommand; exit code (2: an ``error:`` line; 130: SIGINT or SIGTERM).

    SIGTERM raises KeyboardInterrupt as Ctrl-C does (:func:`~.launch.supervisor.sigterm_interrupts`), so
    every command stops what it started (nodes, sweep workers) and prints its partial report.
    """
    from ..launch.supervisor import sigterm_interrupts

    args = build_parser().parse_args(argv)
    single_threaded_blas()  # numpy's BLAS threads only spin on the cores our kernels need (blas.py)
    try:
        with sigterm_interrupts():
            return int(args._run(args) or 0)
    except QuadGpeboError as err:
        print(f"error: {err}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as err:
        if str(err):  # the partial report (RunInterrupted: the launcher's summary line)
            print(str(err), file=sys.stderr)
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
