"""The paper's experiment: three schemes on one scenario, ISE/IAE beside the paper's table.

Scheme ids (the paper's names):

* ``nftsm`` -- NFTSM without observer (observer kind ``none``: finite-difference
  velocity, no disturbance compensation);
* ``eso``   -- CNFTSM + linear ESO;
* ``gpebo`` -- CNFTSM + ARGPEBO (the paper's proposal).

Loops (``loop`` in the plant section, ``--loop``): ``sampled`` is the nodes'
loop (:func:`~.simulation.simulate`), ``continuous`` the paper-style
continuous-time reference (:func:`~.continuous.simulate_continuous`). A plant
``backend`` other than ``numba`` (``--plant rotorpy``) runs the sampled loop
step by step (:func:`~.stepped.simulate_stepped`, the nodes' arithmetic).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from quad_gpebo_control.errors import ConfigError
from .metrics import AXES, INPUTS, ROTORS, divergence_time, smoothness_metrics, tracking_metrics
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.observers.gpebo import AdaptationHealth
from quad_gpebo_control.params import PLANT_BACKENDS, SCHEMES, ModelParams, Scenario
from .simulation import RunLog, simulate

__all__ = ["PAPER_TABLE", "LOOPS", "scenario_for", "with_loop", "with_backend", "simulate_loop",
           "run_schemes", "metrics_of", "rotor_speed_metrics", "actuator_metrics", "replay_observer",
           "adaptation_health", "scheme_metrics", "format_health", "format_actuator", "format_backends",
           "format_table", "format_smoothness", "ordering_holds", "eso_sweep", "format_sweep", "RANGES", "ranges",
           "format_ranges", "discretisation_study", "format_discretisation", "write_json"]

LOOPS = ("continuous", "sampled")

LABELS = {"nftsm": "NFTSM", "eso": "CNFTSM+ESO", "gpebo": "CNFTSM+ARGPEBO"}

# The paper's Tables ("Simulation Results and Performance Evaluation"), for comparison only.
PAPER_TABLE = {
    "nftsm": {"ISE": {"x": 30.17, "y": 30.94, "z": 33.72}, "IAE": {"x": 27.74, "y": 27.72, "z": 29.57}},
    "eso": {"ISE": {"x": 5.002, "y": 4.362, "z": 7.291}, "IAE": {"x": 9.029, "y": 8.094, "z": 10.19}},
    "gpebo": {"ISE": {"x": 0.7719, "y": 0.09855, "z": 3.041}, "IAE": {"x": 1.968, "y": 1.148, "z": 3.202}},
}


def scenario_for(scenario: Scenario, scheme: str) -> Scenario:
    """The scenario with the observer of ``scheme`` (one of :data:`~quad_gpebo_control.params.SCHEMES`)."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; choose from {', '.join(SCHEMES)}")
    return scenario.with_observer(SCHEMES[scheme])


def with_loop(scenario: Scenario, loop: str | None) -> Scenario:
    """The scenario with ``plant.loop`` replaced (``None``: unchanged)."""
    if loop is None:
        return scenario
    if loop not in LOOPS:
        raise ValueError(f"unknown loop {loop!r}; choose from {', '.join(LOOPS)}")
    return dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant, loop=loop))


def with_backend(scenario: Scenario, backend: str | None) -> Scenario:
    """The scenario with ``plant.backend`` replaced (``None``: unchanged)."""
    if backend is None:
        return scenario
    if backend not in PLANT_BACKENDS:
        raise ConfigError("backend", f"got {backend!r}; allowed: one of {', '.join(PLANT_BACKENDS)}")
    return dataclasses.replace(scenario, plant=dataclasses.replace(scenario.plant, backend=backend))


def simulate_loop(scenario: Scenario, duration: float | None = None,
                  progress: Callable[[int], None] | None = None) -> RunLog:
    """One run of the scenario's loop (``plant.loop``) on its plant (``plant.backend``)."""
    if scenario.plant.backend != "numba":
        if scenario.plant.loop != "sampled":
            raise ConfigError("loop", f"got {scenario.plant.loop!r} with plant.backend {scenario.plant.backend!r}; "
                              "allowed: 'sampled' (the continuous reference integrates the paper's model)")
        from .stepped import simulate_stepped

        return simulate_stepped(scenario, duration, progress=progress)
    if scenario.plant.loop == "continuous":
        from .continuous import simulate_continuous

        log = simulate_continuous(scenario, duration)
        if progress is not None:
            progress(len(log.t))
        return log
    return simulate(scenario, duration, progress=progress)


def metrics_of(log: RunLog, run: int = 0, model: ModelParams | None = None) -> dict:
    """ISE, IAE (whole run), RMSE, peak (after 5 s) of one run's position error, and when it diverged.

    Also ``smoothness``: :func:`~quad_sim.offline.metrics.smoothness_metrics` of the
    commanded rotor speeds after 5 s, U1..U4 through the mixer of ``model``
    (default: the paper's model, :class:`~quad_gpebo_control.params.ModelParams`).
    """
    out = tracking_metrics(log.t, log.position_error[:, run])
    out["diverged_at"] = divergence_time(log.t, log.state[:, run], log.reference[:, run])
    body = RigidBody.from_params(model if model is not None else ModelParams())
    out["smoothness"] = smoothness_metrics(log.t, log.omega[:, run], body)
    return out


def rotor_speed_metrics(log: RunLog, scenario: Scenario, run: int = 0) -> dict:
    """What the commanded rotor speeds alone say (also from a bag, which holds no demanded U):
    ``rotor_speed_range`` [rad/s], ``within_limits_fraction`` (steps whose four speeds are in
    ``[rotor_speed_min, rotor_speed_max]``), ``beyond_limits_steps`` (the others), ``limits`` and
    ``actuator_mode``."""
    a = scenario.controller.actuator
    omega = np.asarray(log.omega[:, run])
    lo, hi = a.rotor_speed_min, a.rotor_speed_max
    within = np.all((omega >= lo) & (omega <= hi), axis=1)
    return {"rotor_speed_range": [float(omega.min()), float(omega.max())],
            "within_limits_fraction": float(within.mean()), "beyond_limits_steps": int((~within).sum()),
            "limits": [lo, hi], "actuator_mode": a.mode}


def actuator_metrics(log: RunLog, scenario: Scenario, run: int = 0, after: float = 1.0) -> dict:
    """The rotor commands of one run against the vehicle's limits ``[rotor_speed_min, rotor_speed_max]``.

    ``rotor_speed_range``: the smallest and largest commanded speed [rad/s] (whole run);
    ``within_limits_fraction``: steps whose four commanded speeds are all within the limits;
    ``saturated_fraction``: steps after ``after`` seconds on which the allocation's demand
    ``w_i^2`` (:func:`~quad_gpebo_control.control.allocation.squared_speeds` of the demanded U, the
    controller's nominal model) is outside ``[w_min^2, w_max^2]`` for some rotor -- in ``limited``
    mode the steps the rotors saturate on, in ``signed`` mode the steps limited rotors could not
    follow; ``saturated_fraction_per_rotor`` the same per core rotor (1..4);
    ``saturated_steps`` and ``saturated_steps_per_rotor`` the counts; ``beyond_limits_steps``: steps
    with a commanded speed outside the limits (whole run; 0 in ``limited`` mode, the allocation keeps
    them in); the demanded U against the achieved one (the mixer of the commanded speeds) after
    ``after`` seconds: ``wrench_deficit_mean``, ``wrench_deficit_max`` per U1..U4 of
    ``|U_demanded - U_achieved|`` [N, N m].
    """
    from quad_gpebo_control.control.allocation import squared_speeds
    from quad_gpebo_control.model import mixer

    a = scenario.controller.actuator
    omega = np.asarray(log.omega[:, run])
    u = np.asarray(log.u[:, run])
    lo, hi = a.rotor_speed_min, a.rotor_speed_max
    w2 = np.stack(squared_speeds([u[:, i] for i in range(4)], RigidBody.from_params(scenario.controller.model)),
                  axis=1)
    late = np.asarray(log.t) >= after
    beyond = ((w2 < lo * lo) | (w2 > hi * hi))[late]
    n = max(int(late.sum()), 1)
    body = RigidBody.from_params(scenario.controller.model)
    achieved = np.stack(mixer([omega[:, i] for i in range(4)], body), axis=1)
    deficit = np.abs(u - achieved)[late]
    return {**rotor_speed_metrics(log, scenario, run),
            "saturated_fraction": float(np.any(beyond, axis=1).sum() / n),
            "saturated_fraction_per_rotor": [float(v) / n for v in beyond.sum(axis=0)],
            "saturated_steps": int(np.any(beyond, axis=1).sum()),
            "saturated_steps_per_rotor": [int(v) for v in beyond.sum(axis=0)],
            "wrench_deficit_mean": [float(v) for v in (deficit.mean(axis=0) if len(deficit) else np.zeros(4))],
            "wrench_deficit_max": [float(v) for v in (deficit.max(axis=0) if len(deficit) else np.zeros(4))],
            }


def replay_observer(scenario: Scenario, log: RunLog, speeds=None, run: int = 0,
                    health: AdaptationHealth | None = None) -> np.ndarray:
    """The estimates (steps, 12) of a fresh observer stage (the observer node's) fed the run's poses, as a
    node reads them, and ``speeds[k - 1]`` (default: the commanded speeds ``log.omega``) as the node is fed
    its commands: through ``observer.rotor_speeds`` (``modelled``: the motor model of them). ``measured``
    is replayed as ``modelled`` (a log holds no measured speeds; on our plant, whose motors are the model's,
    the two agree). ``health`` counts its ``gamma Delta^2`` at every step."""
    from quad_gpebo_control.kernels.stages import ObserverStage
    from quad_gpebo_control.observers import make_observer
    from .stepped import pose_as_read

    speeds = np.asarray(log.omega[:, run] if speeds is None else speeds)
    body = RigidBody.from_params(scenario.observer.model)
    source = "modelled" if scenario.observer.rotor_speeds == "measured" else scenario.observer.rotor_speeds
    stage = ObserverStage(make_observer(scenario.observer, body.drag), body, source)
    out, yaw = np.empty((len(log.t), 12)), None
    for k in range(len(log.t)):
        y = pose_as_read(log.state[k, run, :6].tolist(), yaw)
        yaw = y[5]
        est = stage.step(y, None if k == 0 else speeds[k - 1].tolist())
        out[k, :6], out[k, 6:] = est.velocity, est.disturbance
        if health is not None:
            health.update(stage.adaptation_rates(), stage.lowest_rate)
    return out


def adaptation_health(scenario: Scenario, log: RunLog, run: int = 0) -> dict | None:
    """The ARGPEBO's adaptation health over one run: :meth:`AdaptationHealth.report
    <quad_gpebo_control.observers.gpebo.AdaptationHealth.report>` (threshold ``gpebo.health_threshold``)
    of a replay of its observer (:func:`replay_observer`), plus ``first_below`` [s] (None: never) and
    ``fraction_below`` (steps on which some channel was below / steps); ``None`` for the other observers."""
    if scenario.observer.kind != "gpebo":
        return None
    health = AdaptationHealth(scenario.observer.gpebo.health_threshold)
    replay_observer(scenario, log, run=run, health=health)
    out = health.report()
    first = out["first_below_step"]
    out.update(first_below=None if first is None else float(log.t[first]),
               fraction_below=out["steps_any_below"] / max(health.count, 1))
    return out


def scheme_metrics(scenario: Scenario, scheme: str, log: RunLog) -> dict:
    """Everything the experiment reports of one scheme's run: :func:`metrics_of`, :func:`actuator_metrics`
    and, for the ARGPEBO, ``adaptation_health`` (:func:`adaptation_health`)."""
    out = {**metrics_of(log, model=scenario.plant.model), **actuator_metrics(log, scenario)}
    health = adaptation_health(scenario_for(scenario, scheme), log)
    if health is not None:
        out["adaptation_health"] = health
    return out


def format_health(results: dict[str, dict]) -> str:
    """One line per scheme with an adaptation-health record: below the threshold since when, how often."""
    lines = []
    for s in SCHEMES:
        h = results.get(s, {}).get("adaptation_health")
        if h is None:
            continue
        state = ("adapting on every step (gamma Delta^2 >= {:g} 1/s once reached)".format(h["threshold"])
                 if h["first_below"] is None else
                 f"WARNING: stopped adapting at t = {h['first_below']:.3f} s (gamma Delta^2 < {h['threshold']:g} 1/s "
                 f"on {100 * h['fraction_below']:.3g} % of steps; per channel {h['steps_below']})")
        lines.append(f"{LABELS[s]:>15s}: {state}")
    return "\n".join(lines)


def format_actuator(results: dict[str, dict]) -> str:
    """One line per scheme: rotor speed range, steps within the limits, saturated steps after 1 s."""
    lines = []
    for s in SCHEMES:
        m = results.get(s, {})
        if "rotor_speed_range" not in m:
            continue
        lo, hi = m["rotor_speed_range"]
        lines.append(f"{LABELS[s]:>15s}: rotor speeds [{lo:.5g}, {hi:.5g}] rad/s ({m['actuator_mode']}, limits "
                     f"[{m['limits'][0]:g}, {m['limits'][1]:g}]), within the limits on "
                     f"{100 * m['within_limits_fraction']:.4g} % of steps"
                     + (f", demand beyond them on {100 * m['saturated_fraction']:.3g} % after 1 s"
                        if "saturated_fraction" in m else "")
                     + (f"; WARNING: {m['beyond_limits_steps']} steps commanded beyond the limits"
                        if m.get("beyond_limits_steps") and m["actuator_mode"] == "limited" else ""))
    return "\n".join(lines)


def run_schemes(scenario: Scenario, schemes: Iterable[str] = SCHEMES, duration: float | None = None,
                progress: Callable[[int], None] | None = None) -> dict[str, RunLog]:
    """Run each scheme offline in the scenario's loop; returns the logs by scheme id."""
    return {s: simulate_loop(scenario_for(scenario, s), duration, progress=progress) for s in schemes}


def format_table(results: dict[str, dict], paper: dict = PAPER_TABLE) -> str:
    """The paper's two tables with our value and the paper's side by side."""
    schemes = [s for s in SCHEMES if s in results]
    lines = []
    for metric in ("ISE", "IAE"):
        head = f"{'':8s}" + "".join(f"{LABELS[s]:>26s}" for s in schemes)
        lines += [head, f"{'':8s}" + "".join(f"{'ours':>13s}{'paper':>13s}" for _ in schemes)]
        for axis in AXES:
            row = f"{axis.upper() + ' ' + metric:8s}"
            for s in schemes:
                ref = paper.get(s, {}).get(metric, {}).get(axis)
                row += f"{results[s][metric][axis]:13.4g}" + (f"{ref:13.4g}" if ref is not None else f"{'-':>13s}")
            lines.append(row)
        lines.append("")
    for s in schemes:
        if results[s].get("diverged_at") is not None:
            lines.append(f"{LABELS[s]} diverged at t = {results[s]['diverged_at']:.3f} s "
                         "(tilt > 80 deg or position error > 10 m)")
    return "\n".join(lines)


SMOOTHNESS_ROWS = (
    [("U", "mean_abs", k, f"mean |{k}|") for k in INPUTS]
    + [("U", "mean_abs_step", k, f"mean |d{k}| /step") for k in INPUTS]
    + [("U", "tv_rate", k, f"TV {k} /s") for k in INPUTS]
    + [("U", "sign_flips", k, f"d{k} flips %") for k in INPUTS]
    + [("omega", "mean_abs_step", k, f"mean |d{k}| /step") for k in ROTORS]
    + [("omega", "sign_flips", k, f"d{k} flips %") for k in ROTORS])


def format_smoothness(results: dict[str, dict]) -> str:
    """The commands' smoothness after 5 s (``results[s]["smoothness"]``), one column per scheme.

    U in N (U1) and N m, rotor speeds w in rad/s; sign flips in % of the step changes.
    """
    schemes = [s for s in results if results[s].get("smoothness")]
    if not schemes:
        return ""
    lines = ["commands after 5 s (U1 N, U2..U4 N m, w rad/s; per 1 control step; TV = total variation)",
             f"{'':18s}" + "".join(f"{LABELS.get(s, s):>16s}" for s in schemes)]
    for group, stat, key, label in SMOOTHNESS_ROWS:
        scale = 100.0 if stat == "sign_flips" else 1.0
        lines.append(f"{label:18s}" + "".join(f"{results[s]['smoothness'][group][stat][key] * scale:16.4g}"
                                                for s in schemes))
    lines.append(f"{'effort int|U|^2':18s}" + "".join(f"{results[s]['smoothness']['effort']:16.4g}"
                                                      for s in schemes))
    return "\n".join(lines)


def format_backends(by_backend: dict[str, dict[str, dict]]) -> str:
    """Position RMSE after 5 s per scheme and axis, one column per plant backend (the same vehicle)."""
    backends = list(by_backend)
    schemes = [s for s in SCHEMES if all(s in r for r in by_backend.values())]
    lines = [f"{'RMSE after 5 s [m]':<20s}" + "".join(f"{b:>12s}" for b in backends)]
    for s in schemes:
        for axis in AXES:
            lines.append(f"{LABELS[s] + ' ' + axis:<20s}"
                         + "".join(f"{by_backend[b][s]['RMSE'][axis]:12.4g}" for b in backends))
        lines += [f"{LABELS[s]} on {b} diverged at t = {by_backend[b][s]['diverged_at']:.3f} s"
                  for b in backends if by_backend[b][s].get("diverged_at") is not None]
    return "\n".join(lines)


def ordering_holds(results: dict[str, dict], metric: str = "ISE") -> dict[str, bool]:
    """Per axis: does NFTSM > CNFTSM+ESO > CNFTSM+ARGPEBO (the paper's ordering) hold?"""
    return {a: results["nftsm"][metric][a] > results["eso"][metric][a] > results["gpebo"][metric][a]
            for a in AXES}


def eso_sweep(scenario: Scenario, bandwidths: Iterable[float], duration: float | None = None,
              progress: Callable[[int], None] | None = None) -> dict[float, dict]:
    """ISE/IAE of CNFTSM+ESO for each bandwidth (rad/s, all channels alike)."""
    out = {}
    for w in bandwidths:
        eso = dataclasses.replace(scenario.observer.eso, bandwidth=(float(w),) * 6)
        sc = dataclasses.replace(scenario_for(scenario, "eso"),
                                 observer=dataclasses.replace(scenario.observer, kind="eso", eso=eso))
        out[float(w)] = metrics_of(simulate_loop(sc, duration, progress=progress), model=sc.plant.model)
    return out


def format_sweep(sweep: dict[float, dict], gpebo: dict | None = None, nftsm: dict | None = None) -> str:
    """One line per bandwidth; total ISE over x, y, z, and where ESO first matches ARGPEBO.

    With both ``gpebo`` and ``nftsm``: per bandwidth, the axes on which the
    paper's ordering NFTSM > CNFTSM+ESO > CNFTSM+ARGPEBO holds (ISE / IAE).
    """
    both = gpebo is not None and nftsm is not None
    lines = [f"{'w_o [rad/s]':>12s}" + "".join(f"{'ISE ' + a:>11s}" for a in AXES) + f"{'ISE sum':>11s}"
             + ("  ordering holds (ISE | IAE)" if both else "")]
    for w, m in sweep.items():
        row = f"{w:12g}" + "".join(f"{m['ISE'][a]:11.4g}" for a in AXES) + f"{sum(m['ISE'].values()):11.4g}"
        if both:
            held = [ordering_holds({"nftsm": nftsm, "eso": m, "gpebo": gpebo}, k) for k in ("ISE", "IAE")]
            row += "  " + " | ".join("".join(a if ok else "-" for a, ok in h.items()) for h in held)
        lines.append(row)
    if gpebo is not None:
        target = sum(gpebo["ISE"].values())
        lines.append(f"{'ARGPEBO':>12s}" + "".join(f"{gpebo['ISE'][a]:11.4g}" for a in AXES) + f"{target:11.4g}")
        match = [w for w, m in sweep.items() if sum(m["ISE"].values()) <= target]
        lines.append(f"ESO matches ARGPEBO's total ISE from w_o = {min(match):g} rad/s" if match
                     else "ESO does not reach ARGPEBO's total ISE at any swept bandwidth")
    return "\n".join(lines)


RANGES = {"gamma": (0.40, 0.48), "a1": (70000.0, 300000.0), "b1": (4.5, 11.0)}
"""The paper's ranges of the ARGPEBO's open gains (all channels alike)."""


def ranges(scenario: Scenario, loops: Iterable[str] = LOOPS, duration: float | None = None,
           progress: Callable[[int], None] | None = None) -> dict[str, dict[str, dict]]:
    """CNFTSM+ARGPEBO ISE/IAE at the 8 corners of :data:`RANGES`, per loop: ``{loop: {"g=..,a1=..,b1=..": m}}``."""
    out: dict[str, dict[str, dict]] = {}
    base = scenario_for(scenario, "gpebo")
    for loop in loops:
        rows = {}
        for gamma in RANGES["gamma"]:
            for a1 in RANGES["a1"]:
                for b1 in RANGES["b1"]:
                    gp = dataclasses.replace(base.observer.gpebo, gamma=(gamma,) * 6, a1=(a1,) * 6, b1=(b1,) * 6)
                    sc = dataclasses.replace(with_loop(base, loop),
                                             observer=dataclasses.replace(base.observer, gpebo=gp))
                    m = metrics_of(simulate_loop(sc, duration, progress=progress), model=sc.plant.model)
                    m.update(gamma=gamma, a1=a1, b1=b1)
                    rows[f"gamma={gamma:g},a1={a1:g},b1={b1:g}"] = m
        out[loop] = rows
    return out


def format_ranges(table: dict[str, dict[str, dict]], paper: dict = PAPER_TABLE) -> str:
    """One line per loop and corner; the paper's ARGPEBO row, and each metric's envelope per loop."""
    ref = paper["gpebo"]
    cols = [(m, a) for m in ("ISE", "IAE") for a in AXES]
    head = f"{'loop':>10s}{'gamma':>7s}{'a1':>8s}{'b1':>6s}" + "".join(f"{m + ' ' + a:>9s}" for m, a in cols)
    lines = [head, f"{'paper':>10s}{'':21s}" + "".join(f"{ref[m][a]:9.4g}" for m, a in cols)]
    for loop, rows in table.items():
        for m in rows.values():
            lines.append(f"{loop:>10s}{m['gamma']:7g}{m['a1']:8g}{m['b1']:6g}"
                         + "".join(f"{m[k][a]:9.4g}" for k, a in cols))
        lo = [min(m[k][a] for m in rows.values()) for k, a in cols]
        hi = [max(m[k][a] for m in rows.values()) for k, a in cols]
        inside = ["yes" if lo_ <= ref[k][a] <= hi_ else "no" for (k, a), lo_, hi_ in zip(cols, lo, hi)]
        lines.append(f"{loop + ' min':>31s}" + "".join(f"{v:9.4g}" for v in lo))
        lines.append(f"{loop + ' max':>31s}" + "".join(f"{v:9.4g}" for v in hi))
        lines.append(f"{'paper inside':>31s}" + "".join(f"{v:>9s}" for v in inside))
    return "\n".join(lines)


DISCRETISATION_ROWS = (
    ("continuous", "continuous: law, filter, observer at every RK4 stage"),
    ("hold", "law at t_k, rotor speeds held; filter, observer continuous"),
    ("hold+zoh", "as hold, filter = sampled zoh map"),
    ("hold+foh", "as hold, filter = sampled foh map"),
    ("hold+implicit", "as hold, filter = sampled implicit map"),
    ("sampled+zoh", "sampled loop (nodes), filter zoh"),
    ("sampled+foh", "sampled loop (nodes), filter foh"),
    ("sampled+implicit", "sampled loop (nodes), filter implicit"),
)


def discretisation_study(scenario: Scenario, scheme: str = "gpebo", duration: float | None = None,
                         progress: Callable[[int], None] | None = None) -> dict[str, dict]:
    """Swap one discretised part at a time, from the continuous loop to the sampled loop (:data:`DISCRETISATION_ROWS`).

    ``hold+X`` vs ``sampled+X`` isolates the sampled observer (and the order
    of updates), ``hold`` vs ``hold+X`` the command filter's discretisation,
    ``continuous`` vs ``hold`` sampling the law and holding the rotor speeds.
    """
    from quad_gpebo_control.control.command_filter import filter_map
    from .continuous import simulate_continuous

    base = scenario_for(scenario, scheme)
    cf = base.controller.command_filter
    h = 1.0 / base.controller.control_rate
    out = {}
    for key, _ in DISCRETISATION_ROWS:
        kind, _, fs = key.partition("+")
        if kind == "sampled":
            sc = dataclasses.replace(base, controller=dataclasses.replace(
                base.controller, command_filter=dataclasses.replace(cf, scheme=fs)))
            log = simulate(sc, duration, progress=progress)
        else:
            fmap = filter_map(cf.natural_frequency, cf.damping, h, fs) if fs else None
            log = simulate_continuous(base, duration, hold=kind == "hold", filter_map=fmap)
            if progress is not None:
                progress(len(log.t))
        out[key] = metrics_of(log, model=base.plant.model)
    return out


def format_discretisation(study: dict[str, dict]) -> str:
    """ISE/IAE per row and the ratio to the continuous loop."""
    ref = study["continuous"]
    cols = [(m, a) for m in ("ISE", "IAE") for a in AXES]
    lines = [f"{'variant':>18s}" + "".join(f"{m + ' ' + a:>9s}" for m, a in cols)
             + "  ratio to continuous (same order)"]
    for key, what in DISCRETISATION_ROWS:
        m = study[key]
        lines.append(f"{key:>18s}" + "".join(f"{m[k][a]:9.4g}" for k, a in cols) + "  "
                     + " ".join(f"{m[k][a] / ref[k][a]:5.2f}" for k, a in cols) + f"  {what}")
    return "\n".join(lines)


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (np.floating, np.integer)):
        return obj.item()
    return obj


def write_json(path: str | Path, payload: dict) -> None:
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(json.dumps(_jsonable(payload), indent=2) + "\n")
