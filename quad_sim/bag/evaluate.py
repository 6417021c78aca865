"""Offline evaluation from bags alone: ``quad-gpebo evaluate`` and ``quad-gpebo reestimate``.

A bag of a run holds everything evaluation needs: the ground truth
(``ground_truth/odometry``, ``ground_truth/disturbance``), the tracked
``reference``, the observer's ``estimate/*`` and the ``rotor_speeds``.
:func:`load_run` turns a bag into the same :class:`~quad_sim.offline.simulation.RunLog`
the offline runner produces (the raw CDR messages decoded by
:mod:`quad_gpebo_control.ros.codec`'s table, as the nodes decode them, aligned by their stamps), so
the metrics, tables and figures are computed by the same code as offline.

``reestimate`` replays a bag's pose and rotor speeds through any observer
(other kind, other gains) without ROS and scores it against the bag's truth:
the loop for tuning an observer on recorded flights.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from quad_gpebo_control.errors import BagError
from quad_gpebo_control.kernels.stages import ObserverStage
from ..offline.metrics import convergence_time, smoothness_metrics, tracking_metrics
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.params import ModelParams
from quad_gpebo_control.frames import unwrap
from quad_gpebo_control.ros import topics
from ..offline.simulation import RunLog
from quad_gpebo_control.bag.reader import open_bag

__all__ = ["load_run", "observer_errors", "evaluate_bags", "reestimate"]

_NEEDED = (topics.GROUND_TRUTH_ODOMETRY, topics.REFERENCE)


def _topic(namespace: str, topic) -> str:
    return topic.name if topic.name.startswith("/") else f"{namespace.rstrip('/')}/{topic.name}"


def _scheme_of(bag_path: Path, metadata: dict) -> str:
    """The scheme id of a bag (``nftsm`` for observer kind ``none``), from its metadata or its name."""
    custom = metadata.get("custom_data") or {}
    name = str(custom.get("quad_gpebo_control.scheme") or custom.get("scheme") or bag_path.name.split("-")[0])
    return {"none": "nftsm"}.get(name, name)


def load_run(path: str | Path, namespace: str = "/quad") -> RunLog:
    """A bag -> RunLog (batch of 1) on the steps where truth and reference were both recorded.

    The last recorded step is left out: it is the plant's final state,
    published after the last command was applied (a run of N steps records
    N + 1 states), so the log covers the same N samples as the offline runner.
    Series missing from the bag (e.g. no estimate topics) are NaN. Messages
    that do not decode (:class:`~quad_gpebo_control.errors.MessageError`) are skipped.
    """
    path = Path(path)
    names = {topics.GROUND_TRUTH_ODOMETRY: "truth", topics.REFERENCE: "reference", topics.ESTIMATE_ODOMETRY: "estimate",
             topics.ESTIMATE_DISTURBANCE: "estimate_disturbance", topics.GROUND_TRUTH_DISTURBANCE: "disturbance",
             topics.ROTOR_SPEEDS: "omega"}
    readers = {_topic(namespace, t): name for t, name in names.items()}
    series: dict[str, dict[int, tuple]] = {name: {} for name in readers.values()}
    with open_bag(path) as bag:
        metadata = bag.metadata
        present = set(bag.topics)
        for need in _NEEDED:
            if _topic(namespace, need) not in present:
                raise BagError(f"{path}: no {_topic(namespace, need)} topic: cannot evaluate")
        for topic, stamp, values in bag.values([t for t in readers if t in present]):
            series[readers[topic]][stamp] = values
    stamps = sorted(set(series["truth"]) & set(series["reference"]))[:-1]
    if len(stamps) < 2:
        raise BagError(f"{path}: fewer than two steps with both truth and reference")
    t = (np.array(stamps, dtype=np.int64) - stamps[0]) * 1e-9

    def column(name: str, width: int, pick=lambda v: v[0]) -> np.ndarray:  # v: the decoded values
        out = np.full((len(stamps), 1, width), np.nan)
        for i, s in enumerate(stamps):
            if s in series[name]:
                out[i, 0] = pick(series[name][s])
        return out

    state = column("truth", 12, lambda v: list(v[0]) + list(v[1]))
    reference = column("reference", 6)
    for arr, cols in ((state, (3, 4, 5)), (reference, (3, 4, 5))):  # continuous angles
        for c in cols:
            good = np.isfinite(arr[:, 0, c])
            arr[good, 0, c] = np.unwrap(arr[good, 0, c])
    return RunLog(t=t, state=state, reference=reference, reference_rate=column("reference", 6, lambda v: v[1]),
                  velocity_hat=column("estimate", 6, lambda v: v[1]),
                  disturbance_hat=column("estimate_disturbance", 6), disturbance=column("disturbance", 6),
                  u=np.full((len(stamps), 1, 4), np.nan), omega=column("omega", 4),
                  surface=np.full((len(stamps), 1, 6), np.nan), scheme=_scheme_of(path, metadata))


def _change_times(t: np.ndarray, disturbance: np.ndarray, threshold: float = 0.5) -> list[float]:
    """Times where the true disturbance jumps by more than ``threshold`` within one step."""
    jumps = np.abs(np.diff(disturbance, axis=0)).max(axis=1)
    return [float(t[i + 1]) for i in np.nonzero(jumps > threshold)[0]]


def observer_errors(log: RunLog, tolerance: float = 0.05, horizon: float = 5.0) -> dict:
    """RMS velocity and disturbance errors per channel, and settling time after each disturbance jump."""
    names = ("x", "y", "z", "phi", "theta", "psi")
    ve = log.velocity_hat[:, 0] - log.state[:, 0, 6:]
    de = log.disturbance_hat[:, 0] - log.disturbance[:, 0]
    out = {"velocity_rms": dict(zip(names, map(float, np.sqrt(np.nanmean(ve ** 2, axis=0))))),
           "disturbance_rms": dict(zip(names, map(float, np.sqrt(np.nanmean(de ** 2, axis=0)))))}
    if np.isfinite(log.disturbance).all() and np.isfinite(de).all():
        changes = _change_times(log.t, log.disturbance[:, 0])
        out["disturbance_changes"] = changes
        out["convergence_time"] = {n: convergence_time(log.t, de[:, i], changes, tolerance, horizon)
                                   for i, n in enumerate(names)}
    return out


def evaluate_bags(paths, namespace: str = "/quad", model: ModelParams | None = None) -> dict:
    """``{"schemes": {scheme: {...metrics, "smoothness": {...}, "observer": {...}, "bag": path}}}`` for several bags.

    ``smoothness`` (:func:`~quad_sim.offline.metrics.smoothness_metrics`) is of the recorded
    ``rotor_speeds``, U1..U4 through the mixer of ``model`` (default: the paper's model).
    """
    out = {}
    body = RigidBody.from_params(model if model is not None else ModelParams())
    for p in paths:
        log = load_run(p, namespace)
        result = tracking_metrics(log.t, log.position_error[:, 0])
        result["smoothness"] = smoothness_metrics(log.t, log.omega[:, 0], body)
        result["observer"] = observer_errors(log)
        result["bag"] = str(p)
        key = log.scheme if log.scheme not in out else f"{log.scheme}:{Path(p).name}"
        out[key] = result
    return {"schemes": out}


def reestimate(path, scenario, namespace: str = "/quad") -> tuple[RunLog, dict]:
    """Run ``scenario.observer`` over a bag's pose and rotor speeds; score it against the bag's truth."""
    from quad_gpebo_control.model import RigidBody

    from quad_gpebo_control.observers import make_observer

    path = Path(path)
    pose_topic, rotor_topic = _topic(namespace, topics.POSE), _topic(namespace, topics.ROTOR_SPEEDS)
    measured_topic = _topic(namespace, topics.ROTOR_SPEEDS_MEASURED)
    source = scenario.observer.rotor_speeds
    poses, commands, measured = {}, {}, {}
    by_topic = {pose_topic: poses, rotor_topic: commands, measured_topic: measured}
    wanted = [pose_topic, rotor_topic] + ([measured_topic] if source == "measured" else [])
    with open_bag(path) as bag:
        for topic, stamp, (values,) in bag.values(wanted):
            by_topic[topic][stamp] = values
    if len(poses) < 2:
        raise BagError(f"{path}: fewer than two poses: nothing to re-estimate")
    if source == "measured" and not measured:
        raise BagError(f"{path}: observer.rotor_speeds 'measured' needs {measured_topic}, not in the bag")
    nominal = RigidBody.from_params(scenario.observer.model)
    stamps = sorted(poses)
    period = float(np.median(np.diff(stamps))) * 1e-9
    stage = ObserverStage(make_observer(scenario.observer, nominal.drag, period), nominal, source)
    estimates, previous, last_psi = {}, None, None
    for s in stamps:
        y = list(poses[s])
        y[5] = last_psi = unwrap(y[5], last_psi)
        est = stage.step(y, commands.get(previous) if previous is not None else None, measured.get(s))
        estimates[s] = (est.velocity, est.disturbance)
        previous = s
    log = load_run(path, namespace)
    start = stamps[0]
    index = {int(round(t * 1e9)) + start: i for i, t in enumerate(log.t)}
    log.velocity_hat[:] = np.nan
    log.disturbance_hat[:] = np.nan
    for s, (v, d) in estimates.items():
        i = index.get(s)
        if i is not None:
            log.velocity_hat[i, 0] = v
            log.disturbance_hat[i, 0] = d
    log.scheme = scenario.observer.kind
    return log, observer_errors(log)


# ---------------------------------------------------------------- CLI

def add_evaluate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("bags", nargs="+", type=Path, help="bag directories")
    parser.add_argument("--namespace", default="/quad")
    parser.add_argument("--json", type=Path, default=None, help="write the results as JSON here")
    parser.add_argument("--figures", type=Path, default=None, help="write the PNG figures into this directory")
    parser.add_argument("--params", type=Path, default=None,
                        help="ROS 2 params file whose plant model mixes the rotor speeds into U1..U4 "
                             "(default: the paper scenario)")


def _print_observer(name: str, obs: dict) -> None:
    print(f"{name}: observer RMS error  velocity "
          + " ".join(f"{k}={v:.3g}" for k, v in obs["velocity_rms"].items())
          + " | disturbance " + " ".join(f"{k}={v:.3g}" for k, v in obs["disturbance_rms"].items()))
    if obs.get("convergence_time"):
        for t0, times in zip(obs["disturbance_changes"], zip(*obs["convergence_time"].values())):
            print(f"  change at t={t0:.3f} s: disturbance error below 0.05 after "
                  + ", ".join(f"{k}={v:.3g}s" for k, v in zip(obs["convergence_time"], times)))


def run_evaluate(args) -> int:
    from ..offline.experiment import format_smoothness, format_table, write_json
    from quad_gpebo_control.params import default_config_path, load_scenario

    model = load_scenario(args.params or default_config_path()).plant.model
    results = evaluate_bags(args.bags, args.namespace, model)
    schemes = results["schemes"]
    known = {k: v for k, v in schemes.items() if k in ("nftsm", "eso", "gpebo")}
    if known:
        print(format_table(known))
    print(format_smoothness(schemes))
    for name, r in schemes.items():
        print(f"{name} ({r['bag']}): " + "  ".join(
            f"{m} " + " ".join(f"{a}={v:.4g}" for a, v in r[m].items()) for m in ("ISE", "IAE", "RMSE", "peak")))
        _print_observer(name, r["observer"])
    if args.figures:
        from ..offline.plots import save_figures

        logs = {Path(p).name: load_run(p, args.namespace) for p in args.bags}
        logs = {log.scheme if log.scheme not in ("none",) else "nftsm": log for log in logs.values()} \
            if len({log.scheme for log in logs.values()}) == len(logs) else logs
        print("figures: " + ", ".join(str(p) for p in save_figures(logs, args.figures, model=model)))
    if args.json:
        write_json(args.json, results)
        print(f"results: {args.json}")
    return 0


def add_reestimate_arguments(parser: argparse.ArgumentParser) -> None:
    from quad_gpebo_control.observers import OBSERVER_KINDS

    parser.add_argument("bag", type=Path)
    parser.add_argument("--observer", choices=sorted(OBSERVER_KINDS), required=True)
    parser.add_argument("--params", type=Path, default=None,
                        help="ROS 2 params file with the observer's parameters (default: the paper scenario)")
    parser.add_argument("--namespace", default="/quad")
    parser.add_argument("--json", type=Path, default=None)


def run_reestimate(args) -> int:
    from ..offline.experiment import write_json
    from quad_gpebo_control.params import default_config_path, load_scenario

    scenario = load_scenario(args.params or default_config_path()).with_observer(args.observer)
    log, errors = reestimate(args.bag, scenario, args.namespace)
    _print_observer(f"{args.observer} over {args.bag}", errors)
    if args.json:
        write_json(args.json, {"observer": args.observer, "bag": str(args.bag), **errors})
    return 0
