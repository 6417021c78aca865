"""``quad-gpebo sweep`` and ``quad-gpebo tune``: argument parsers and entry points.

::

    quad-gpebo sweep [CONFIG] [--runs N] [--duration S] [--schemes ...] [--workers 2]
                     [--executor process|dask|serial] [--scheduler ADDRESS] [--out DIR] [--figures DIR]
    quad-gpebo sweep [CONFIG] --rerun SEED | --run-index I     # one variant alone, batch=None
    quad-gpebo tune  [--config PARAMS] [--eso-bandwidths W ...] [--lambda-scales F ...]
                     [--position-noise M] [--attitude-noise RAD] [--bound RAD_S]
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

from quad_gpebo_control.errors import ConfigError
from ..offline.experiment import format_table
from quad_gpebo_control.params import SCHEMES, default_config_path
from .runner import BATCH_EXECUTORS

__all__ = ["add_sweep_arguments", "run_sweep", "add_tune_arguments", "run_tune", "default_sweep_path"]


def default_sweep_path() -> Path:
    """``sweep.yaml`` next to the shipped paper scenario."""
    return default_config_path().parent / "sweep.yaml"


def _executor_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    parser.add_argument("--executor", choices=BATCH_EXECUTORS, default="process",
                        help="process: a local process pool (default); dask: a Dask cluster; serial: this process")
    parser.add_argument("--scheduler", default=None, metavar="ADDRESS",
                        help="Dask scheduler address, e.g. tcp://127.0.0.1:8786 (default with --executor dask: "
                             "a loopback LocalCluster of --workers processes)")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")


# ---------------------------------------------------------------- sweep

def add_sweep_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("config", nargs="?", type=Path, default=None, metavar="CONFIG",
                        help=f"sweep file (plain YAML; default {default_sweep_path()})")
    parser.add_argument("--runs", type=int, default=None, help="override the file's runs")
    parser.add_argument("--seed", type=int, default=None, help="override the file's master seed")
    parser.add_argument("--duration", type=float, default=None, help="override the simulated seconds per run")
    parser.add_argument("--schemes", nargs="+", choices=list(SCHEMES), default=None, help="override the schemes")
    parser.add_argument("--batch-size", type=int, default=None, help="override the most runs stepped together")
    parser.add_argument("--vehicle", default=None, metavar="NAME",
                        help="layer config/vehicles/NAME.yaml over the sweep's scenario, with the vehicle's rotors "
                             "in place of the file's actuator list (docs/vehicles.md)")
    _executor_arguments(parser)
    parser.add_argument("--out", type=Path, default=Path("results/sweep"),
                        help="directory for runs.csv, runs.json, summary (default results/sweep)")
    parser.add_argument("--figures", type=Path, default=None,
                        help="directory for mc_box.png, mc_cdf.png (default: --out)")
    parser.add_argument("--no-plots", action="store_true", help="skip the PNG plots")
    parser.add_argument("--smoothness", action="store_true",
                        help="also the commands' smoothness per run (mean |dU_i|, |dw| per step, sign flips, "
                             "effort; after settle): keeps each run's rotor speeds, batches of at most 64")
    one = parser.add_mutually_exclusive_group()
    one.add_argument("--rerun", type=int, default=None, metavar="SEED",
                     help="re-run the variant of this run seed alone (batch=None) and print its metrics")
    one.add_argument("--run-index", type=int, default=None, metavar="I",
                     help="re-run run I of the sweep alone (batch=None) and print its metrics")


def _spec_of(args):
    from .spec import load_sweep

    spec = load_sweep(args.config or default_sweep_path())
    changes = {k: v for k, v in (("runs", args.runs), ("seed", args.seed), ("duration", args.duration),
                                 ("schemes", args.schemes), ("batch_size", args.batch_size)) if v is not None}
    if getattr(args, "vehicle", None):
        from quad_gpebo_control.params import load_scenario, vehicle_path

        vehicle = vehicle_path(args.vehicle)
        # the vehicle's rotors (its actuator.mode), not the sweep file's actuator list (the paper's signed)
        changes.update(scenario=load_scenario([spec.scenario_path, vehicle]),
                       scenario_path=f"{spec.scenario_path} + {vehicle}", actuator=())
    spec = spec.replace(**changes) if changes else spec
    return spec


def _bar(total: int, disabled: bool, desc: str):
    from tqdm import tqdm

    return tqdm(total=total, unit="run-step", unit_scale=True, disable=disabled, desc=desc, smoothing=0.1)


def run_sweep(args) -> int:
    from .report import format_summary, save_plots, summarise, write_csv, write_json
    from .runner import SMOOTH_BATCH, execute, plan_jobs, run_batch, run_batch_smooth
    from .sampling import run_seed, sample_variant, sample_variants

    spec = _spec_of(args)
    if args.rerun is not None or args.run_index is not None:
        if args.run_index is not None:
            if not 0 <= args.run_index < spec.runs:
                raise ConfigError("run_index", f"got {args.run_index}; allowed: 0 .. {spec.runs - 1}")
            variant = sample_variant(spec, run_seed(spec.seed, args.run_index), args.run_index)
        else:
            index = next((i for i in range(spec.runs) if run_seed(spec.seed, i) == args.rerun), -1)
            variant = sample_variant(spec, args.rerun, index)
        return _rerun(spec, variant, args.out)

    variants = sample_variants(spec)
    if args.smoothness and spec.batch_size > SMOOTH_BATCH:
        spec = spec.replace(batch_size=SMOOTH_BATCH)  # which runs share a batch changes no result
    jobs = plan_jobs(spec, variants, workers=1 if args.executor == "serial" else args.workers)
    total = sum(j.run_steps for j in jobs)
    where = args.scheduler or ("local Dask cluster" if args.executor == "dask" else f"{args.workers} processes")
    print(f"{spec.runs} variants x {len(spec.schemes)} schemes, {spec.run_duration:g} s each, in {len(jobs)} "
          f"batches ({args.executor}: {where if args.executor != 'serial' else 'this process'})")
    start = time.perf_counter()
    with _bar(total, args.no_progress, "sweep") as bar:
        batches = execute(jobs, executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                          progress=bar.update, task=run_batch_smooth if args.smoothness else run_batch)
    wall = time.perf_counter() - start
    results = [r for batch in batches for r in batch]
    order = {s: i for i, s in enumerate(spec.schemes)}
    results.sort(key=lambda r: (order[r["scheme"]], r["index"]))
    summary = summarise(results)
    print(format_summary(summary))
    print(f"wall time {wall:.1f} s for {total:,} run-steps ({total / wall:,.0f} run-steps/s)")

    by_seed = {v.seed: v for v in variants}
    out = Path(args.out)
    paths = [write_csv(out / "runs.csv", results, by_seed)]
    sweep_info = {"source": spec.source, "scenario": spec.scenario_path, "runs": spec.runs, "seed": spec.seed,
                  "duration": spec.run_duration, "schemes": list(spec.schemes), "batches": len(jobs),
                  "executor": args.executor, "workers": args.workers, "wall_time": wall, "run_steps": total}
    payload = {"sweep": sweep_info, "summary": summary,
               "runs": [{**r, "variant": by_seed[r["seed"]].flat()} for r in results]}
    paths.append(write_json(out / "runs.json", payload))
    if not args.no_plots:
        paths += save_plots(results, args.figures or out)
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0


def _rerun(spec, variant, out: Path) -> int:
    from .report import compare_runs, format_run, format_variant
    from .runner import run_variant

    print(f"run seed {variant.seed}" + (f" (run index {variant.index} of the sweep)" if variant.index >= 0 else
                                        " (not a run of this sweep)") + ", batch=None")
    print(format_variant(variant))
    stored = {}
    path = Path(out) / "runs.json"
    if path.exists():
        try:
            stored = {(r["scheme"], r["seed"]): r for r in json.loads(path.read_text())["runs"]}
        except (ValueError, KeyError):
            stored = {}
    results = {}
    for scheme in spec.schemes:
        r = run_variant(spec, variant, scheme)
        results[scheme] = {**r, "diverged_at": r["t_diverged"] if r["diverged"] else None}
        print()
        print(format_run(variant, r))
        old = stored.get((scheme, variant.seed))
        if old is not None:
            diff = compare_runs(old, r)
            print(f"  batched sweep ({path}): " + ("identical" if diff == 0.0 else
                                                  f"max relative difference {diff:.3g}"))
    print()
    print(format_table(results))
    return 0


# ---------------------------------------------------------------- tune

def add_tune_arguments(parser: argparse.ArgumentParser) -> None:
    from .tune import DEFAULT_ESO_BANDWIDTHS, DEFAULT_LAMBDA_SCALES

    parser.add_argument("--config", type=Path, default=None,
                        help=f"ROS 2 params file (default: the paper scenario, {default_config_path()})")
    parser.add_argument("--duration", type=float, default=None, help="simulated seconds (default: the scenario's)")
    parser.add_argument("--eso-bandwidths", nargs="+", type=float, default=list(DEFAULT_ESO_BANDWIDTHS),
                        metavar="W", help="ESO bandwidths w_o [rad/s] to try")
    parser.add_argument("--lambda-scales", nargs="+", type=float, default=list(DEFAULT_LAMBDA_SCALES),
                        metavar="F", help="GPEBO filter-bandwidth factors to try (lambda, b_1, b_2, a_1, a_2 "
                        "scaled together; 1 = the paper)")
    parser.add_argument("--position-noise", type=float, default=1e-3, help="pose noise std [m] (default 1 mm)")
    parser.add_argument("--attitude-noise", type=float, default=1e-3, help="pose noise std [rad] (default 1 mrad)")
    parser.add_argument("--bound", type=float, default=None, metavar="RAD_S",
                        help="command-noise bound [rad/s] (default: the command noise of the paper's ARGPEBO)")
    parser.add_argument("--noise-seed", type=int, default=1, help="seed of the pose noise (same for every setting)")
    parser.add_argument("--out", type=Path, default=Path("results/tune"),
                        help="directory for tune.json and mc_tune.png (default results/tune)")
    parser.add_argument("--figures", type=Path, default=None, help="directory for mc_tune.png (default: --out)")
    _executor_arguments(parser)


def run_tune(args) -> int:
    from quad_gpebo_control.params import load_scenario
    from .report import write_json
    from .tune import format_tune, plan_tune, run_tune_jobs, save_tune_plot, select

    scenario = load_scenario(args.config or default_config_path())
    for name in ("position_noise", "attitude_noise"):
        v = getattr(args, name)
        if not (math.isfinite(v) and v >= 0.0):
            raise ConfigError(name, f"got {v!r}; allowed: a number >= 0")
    if args.bound is not None and not args.bound > 0:
        raise ConfigError("bound", f"got {args.bound!r}; allowed: a number > 0")
    plan = plan_tune(scenario, eso_bandwidths=args.eso_bandwidths, lambda_scales=args.lambda_scales,
                     position_noise=args.position_noise, attitude_noise=args.attitude_noise,
                     duration=args.duration, noise_seed=args.noise_seed)
    print(f"{len(plan.settings)} settings x 2 runs (noise-free and noisy), {plan.duration:g} s each "
          f"({args.executor}, {args.workers} workers)")
    start = time.perf_counter()
    with _bar(plan.run_steps, args.no_progress, "tune") as bar:
        rows = run_tune_jobs(plan, executor=args.executor, workers=args.workers, scheduler=args.scheduler,
                             progress=bar.update)
    wall = time.perf_counter() - start
    choice = select(rows, args.bound)
    print(format_tune(rows, choice))
    print(f"wall time {wall:.1f} s")
    out = Path(args.out)
    paths = [write_json(out / "tune.json", {"noise": {"position": args.position_noise,
                                                       "attitude": args.attitude_noise, "seed": args.noise_seed},
                                             "duration": plan.duration, "rows": rows, "choice": choice,
                                             "wall_time": wall})]
    paths.append(save_tune_plot(rows, choice, args.figures or out))
    print("wrote " + ", ".join(str(p) for p in paths))
    return 0
