"""``quad-gpebo experiment``: the paper's experiment, offline or through the nodes."""

from __future__ import annotations

import argparse
from pathlib import Path

from quad_gpebo_control.errors import ConfigError

from .config import config_argument, config_files, load_config


def add_experiment_arguments(parser: argparse.ArgumentParser) -> None:
    from quad_gpebo_control.params import (ACTUATOR_MODES, FILTER_SCHEMES, FILTER_STARTS, PLANT_BACKENDS, SCHEMES,
                                           SMOOTHING_KINDS)

    config_argument(parser)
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
                        help="override actuator.mode (limited: real rotors, w in [rotor_speed_min, rotor_speed_max])")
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
    from ..offline.experiment import adaptation_health, metrics_of, rotor_speed_metrics, scenario_for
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
            # the rotor speeds' range and limits, and the ARGPEBO's adaptation health, from the bag as offline;
            # the saturated steps (which need the demanded U) are the controller's counters in its report
            results[scheme].update(rotor_speed_metrics(logs[scheme], scenario))
            health = adaptation_health(scenario_for(scenario, scheme), logs[scheme])
            if health is not None:
                results[scheme]["adaptation_health"] = health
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

    from ..offline.experiment import LOOPS, PAPER_TABLE, discretisation_study, eso_sweep, format_actuator, \
        format_backends, format_discretisation, format_health, format_ranges, format_smoothness, format_sweep, \
        format_table, ordering_holds, ranges, run_schemes, scheme_metrics, with_backend, with_loop, write_json

    scenario = with_backend(with_loop(with_actuator(load_config(args), args.actuator), args.loop), args.plant)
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
        results = {s: scheme_metrics(scenario, s, log) for s, log in logs.items()}
        payload = {"schemes": results}
        if scenario.plant.backend != "numba":  # the same vehicle on our own plant, for the side-by-side table
            own = with_backend(scenario, "numba")
            with tqdm(total=steps, unit="step", disable=args.no_progress, desc="numba plant") as bar:
                own_logs = run_schemes(own, args.schemes, duration, progress=bar.update)
            payload["numba"] = {s: scheme_metrics(own, s, log) for s, log in own_logs.items()}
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
    if any("adaptation_health" in m for m in results.values()):
        print(format_health(results))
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
