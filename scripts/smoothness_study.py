"""Why the 1 kHz CNFTSM+ARGPEBO yaw torque alternates: switch one thing at a time, print a table.

Usage: python scripts/smoothness_study.py [--duration 50] [--json out.json] [--rows key ...]

Every row is the paper scenario (config/paper.yaml), CNFTSM+ARGPEBO, with one
piece changed; the figures are :func:`quad_sim.offline.metrics.smoothness_metrics`
after 5 s (mean |dU4| per step, dU4 sign flips, mean |dw| per step over the
four rotors) and the total ISE / IAE over x, y, z. Two kinds of rows:

* kernel rows: the compiled loop (:func:`~quad_sim.offline.simulation.simulate`
  with ``roundtrip=False``, the readable classes' arithmetic) or the
  continuous loop, with a parameter changed (control rate, observer
  substeps, boundary layer);
* readable rows: the same sampled loop stepped in pure Python (the readable
  classes: :class:`~quad_sim.plant.Plant`, the observer classes,
  :class:`~quad_gpebo_control.control.cnftsm.Cnftsm`), where the compiled
  kernel cannot switch the piece: the controller given the true velocity or
  the true lumped disturbance instead of the estimate, or a term of the law
  changed. A law term is changed by replacing ``odd_power`` in
  :mod:`quad_gpebo_control.control.cnftsm`'s namespace for the exponents
  concerned: ``2 - p/q`` (< 1: ``e'^{1/3}`` in attitude, ``e'^{11/13}`` in
  position) is the only odd power of the law below 1, ``p/q`` the surface's
  ``e'^{p/q}``. Row ``readable`` checks that this loop is the kernel's
  (equal figures).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "test" / "helpers"))

from quad_gpebo_control import numerics  # noqa: E402
from quad_gpebo_control.control import cnftsm  # noqa: E402
from quad_gpebo_control.control.cnftsm import Cnftsm  # noqa: E402
from quad_sim.offline.experiment import metrics_of, scenario_for  # noqa: E402
from quad_gpebo_control.model import RigidBody  # noqa: E402
from quad_gpebo_control.observers import Estimate, make_observer  # noqa: E402
from quad_gpebo_control.params import default_config_path, load_scenario  # noqa: E402
from quad_sim.offline.simulation import RunLog, simulate  # noqa: E402
from quad_sim.disturbances import external_disturbance  # noqa: E402
from quad_sim.plant import Plant  # noqa: E402
from reference_loop import PythonObserverStage  # noqa: E402  (test/helpers: the pure-Python observer stage)


def readable_run(scenario, duration: float, *, true_velocity: bool = False,
                 true_disturbance: bool = False) -> RunLog:
    """The sampled loop with the readable classes; the controller optionally sees the truth instead of estimates."""
    p = scenario.plant
    rate = p.control_rate
    plant = Plant(RigidBody.from_params(p.model), external_disturbance(p.disturbance), 1.0 / rate,
                  p.integration_substeps, p.initial_state, None, None, compiled=False)
    nominal = RigidBody.from_params(scenario.observer.model)
    stage = PythonObserverStage(make_observer(scenario.observer, nominal.drag), nominal)
    controller = Cnftsm(scenario.controller, RigidBody.from_params(scenario.controller.model))
    steps = int(round(duration * rate))
    state, reference, omega_log = np.zeros((steps, 12)), np.zeros((steps, 6)), np.zeros((steps, 4))
    omega = None
    for k in range(steps):
        y = list(plant.pose())
        est = stage.step(y, omega)
        velocity = list(plant.state[6:]) if true_velocity else list(est.velocity)
        disturbance = plant.lumped_disturbance() if true_disturbance else list(est.disturbance)
        out = controller.update(k / rate, y, Estimate(velocity=velocity, disturbance=disturbance))
        state[k], reference[k], omega_log[k] = plant.state, out.reference, out.omega
        omega = out.omega
        plant.step(omega)
    n = np.full((steps, 1, 6), np.nan)
    return RunLog(t=np.arange(steps) / rate, state=state[:, None], reference=reference[:, None],
                  reference_rate=n, velocity_hat=n, disturbance_hat=n, disturbance=n,
                  u=np.full((steps, 1, 4), np.nan), omega=omega_log[:, None], surface=n, scheme="gpebo")


class PowerSwap:
    """Within the block, ``cnftsm.odd_power(v, r)`` for ``r`` in ``exponents`` is ``replacement(v, r)``."""

    def __init__(self, exponents, replacement):
        self.exponents = {float(r) for r in exponents}
        self.replacement = replacement

    def __enter__(self):
        original = numerics.odd_power

        def swapped(v, r):
            return self.replacement(v, r) if r in self.exponents else original(v, r)

        cnftsm.odd_power = swapped
        return self

    def __exit__(self, *exc):
        cnftsm.odd_power = numerics.odd_power
        return False


def _linear(v, r):
    return v


def _zero(v, r):
    return 0.0 * v


def _regularised(width: float):
    """``sign(v)|v|^r`` for ``|v| >= width``, its secant ``v width^(r-1)`` inside (a finite slope at 0)."""
    def power(v, r):
        return numerics.odd_power(v, r) if abs(v) >= width else v * width ** (r - 1.0)
    return power


def _exponents(scenario, which: str) -> list[float]:
    c = scenario.controller
    out = []
    for g in (c.position, c.attitude):
        for p, q in zip(g.p, g.q):
            out.append(numerics.RealPower(2 * q - p, q).exponent if which == "2-p/q" else
                       numerics.RealPower(p, q).exponent)
    return out


def _replace_controller(scenario, **changes):
    return dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, **changes))


def _smoothing(scenario, kind: str, width: float = 100.0):
    sm = dataclasses.replace(scenario.controller.smoothing, kind=kind, width=width)
    return _replace_controller(scenario, smoothing=sm)


def _with_rate(scenario, rate: float):
    rep = dataclasses.replace
    return rep(scenario, plant=rep(scenario.plant, control_rate=rate),
               controller=rep(scenario.controller, control_rate=rate),
               observer=rep(scenario.observer, control_rate=rate))


def _with_substeps(scenario, n: int):
    o = scenario.observer
    return dataclasses.replace(scenario, observer=dataclasses.replace(o, gpebo=dataclasses.replace(o.gpebo,
                                                                                                  substeps=n)))


def _continuous(scenario, duration, hold=False):
    from quad_sim.offline.continuous import simulate_continuous

    return simulate_continuous(scenario, duration, hold=hold)


ROWS = {
    # key: (what, run(scenario, duration) -> RunLog)
    "kernel": ("sampled 1 kHz, paper law (kernel)", lambda sc, d: simulate(sc, d, roundtrip=False)),
    "readable": ("sampled 1 kHz, paper law (readable classes)", lambda sc, d: readable_run(sc, d)),
    "true-velocity": ("controller sees the true x2, not x2_hat", lambda sc, d: readable_run(sc, d, true_velocity=True)),
    "true-disturbance": ("controller sees the true eta2, not eta2_hat",
                         lambda sc, d: readable_run(sc, d, true_disturbance=True)),
    "true-both": ("controller sees the true x2 and eta2 (no observer in the loop)",
                  lambda sc, d: readable_run(sc, d, true_velocity=True, true_disturbance=True)),
    "shaping-linear": ("e'^{2-p/q} -> e' (finite slope 1)", "2-p/q", _linear),
    **{f"shaping-regularised-{w:g}": (f"e'^{{2-p/q}} regularised, width {w:g} (secant slope inside)", "2-p/q",
                                      _regularised(w)) for w in (1e-3, 1e-2, 1e-1)},
    "shaping-off": ("e'^{2-p/q} term dropped", "2-p/q", _zero),
    "surface-linear": ("e'^{p/q} in S -> e'", "p/q", _linear),
    "layer-x10": ("boundary layer d = 2 (paper 0.2)", lambda sc, d: simulate(_replace_controller(
        sc, boundary_layer=2.0), d, roundtrip=False)),
    "substeps-8": ("observer DREM substeps 8 (paper 1)", lambda sc, d: simulate(_with_substeps(sc, 8), d,
                                                                              roundtrip=False)),
    "rate-4k": ("sampled 4 kHz", lambda sc, d: simulate(_with_rate(sc, 4000.0), d, roundtrip=False)),
    "hold": ("law sampled at t_k, rotor speeds held; filter, observer continuous",
             lambda sc, d: _continuous(sc, d, hold=True)),
    "continuous": ("continuous loop (law at every RK4 stage)", lambda sc, d: _continuous(sc, d)),
    # the remedies as controller options (controller.smoothing), compiled
    **{f"remedy-regularised-x{f:g}": (f"smoothing regularised, width {f:g} w_h", lambda sc, d, f=f: simulate(
        _smoothing(sc, "regularised", f), d, roundtrip=False)) for f in (1, 10, 30, 100, 300, 1000)},
    "remedy-implicit": ("smoothing implicit", lambda sc, d: simulate(_smoothing(sc, "implicit"), d,
                                                                     roundtrip=False)),
    "remedy-regularised-x100-layer-x10": ("smoothing regularised 100 w_h, boundary layer d = 2",
                                          lambda sc, d: simulate(_replace_controller(
                                              _smoothing(sc, "regularised", 100.0), boundary_layer=2.0), d,
                                              roundtrip=False)),
    "remedy-regularised-x100-4k": ("smoothing regularised 100 w_h, sampled 4 kHz", lambda sc, d: simulate(
        _with_rate(_smoothing(sc, "regularised", 100.0), 4000.0), d, roundtrip=False)),
    "remedy-regularised-x100-continuous": ("smoothing regularised 100 w_h, continuous loop",
                                           lambda sc, d: _continuous(_smoothing(sc, "regularised", 100.0), d)),
    "remedy-implicit-continuous": ("smoothing implicit, continuous loop",
                                   lambda sc, d: _continuous(_smoothing(sc, "implicit"), d)),
}


def run_row(key: str, scenario, duration: float) -> dict:
    spec = ROWS[key]
    if len(spec) == 3:
        _, which, replacement = spec
        with PowerSwap(_exponents(scenario, which), replacement):
            log = readable_run(scenario, duration)
    else:
        log = spec[1](scenario, duration)
    m = metrics_of(log, model=scenario.plant.model)
    sm = m["smoothness"]
    rate = 1.0 / (log.t[1] - log.t[0])
    return {"what": spec[0], "rate": rate, "dU4": sm["U"]["mean_abs_step"]["U4"],
            "flips_U4": sm["U"]["sign_flips"]["U4"], "dU2": sm["U"]["mean_abs_step"]["U2"],
            "dU3": sm["U"]["mean_abs_step"]["U3"],
            "dw": float(np.mean(list(sm["omega"]["mean_abs_step"].values()))),
            "tv_U4": sm["U"]["tv_rate"]["U4"], "ISE": sum(m["ISE"].values()), "IAE": sum(m["IAE"].values()),
            "ISE_axes": m["ISE"], "IAE_axes": m["IAE"]}


def format_rows(rows: dict[str, dict]) -> str:
    lines = ["| row | what | mean abs dU2 / dU3 / dU4 per step [N m] | TV U4 [N m/s] | dU4 flips | "
             "mean abs dw per step [rad/s] | ISE x+y+z | IAE x+y+z |", "|---|---|---|---|---|---|---|---|"]
    for key, r in rows.items():
        lines.append(f"| {key} | {r['what']} | {r['dU2']:.3g} / {r['dU3']:.3g} / {r['dU4']:.3g} | "
                     f"{r['tv_U4']:.4g} | {100 * r['flips_U4']:.1f} % | {r['dw']:.3g} | {r['ISE']:.4g} | "
                     f"{r['IAE']:.4g} |")
    return "\n".join(lines)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=50.0)
    parser.add_argument("--rows", nargs="+", choices=list(ROWS), default=list(ROWS))
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args()
    scenario = scenario_for(load_scenario(default_config_path()), "gpebo")
    rows = {}
    for key in args.rows:
        t0 = time.perf_counter()
        rows[key] = run_row(key, scenario, args.duration)
        print(f"{key}: {time.perf_counter() - t0:.1f} s", file=sys.stderr, flush=True)
    print(format_rows(rows))
    if args.json:
        args.json.write_text(json.dumps(rows, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
