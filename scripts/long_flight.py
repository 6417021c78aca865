#!/usr/bin/env python3
"""A 10-minute closed-loop flight: does the ARGPEBO still follow disturbance changes at minute 10?

The paper scenario (helix, paper gains, 1 kHz), flown for ``--duration``
seconds with a disturbance that changes every ``--change-every`` seconds
(constant, ramp and sine pieces of the grammar in
:mod:`quad_sim.disturbances`), twice: with the plain ARGPEBO (the paper) and
with :class:`~quad_gpebo_control.observers.restarting.RestartingGpebo`
(``gpebo.restart_period``, ``gpebo.handover``). The two runs go in parallel
processes (about 2-3 minutes of CPU each at 1 kHz).

Printed per disturbance change: the settling time of the disturbance
estimate error ``|eta_hat - eta|`` on x, y, z (seconds until it stays below
``--tolerance`` m/s^2, :func:`quad_sim.offline.metrics.convergence_time`;
``nan``: not within the change interval), and the RMS position error over
the interval. Then the torque smoothness: max ``|U_j(t_k) - U_j(t_{k-1})|``
per step (j = 2, 3, 4) in the hand-over windows, right after disturbance
changes, and elsewhere.

    .venv/bin/python scripts/long_flight.py                  # 600 s, restart every 60 s, 1 s hand-over
    .venv/bin/python scripts/long_flight.py --duration 120 --rate 500
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from quad_sim.offline.metrics import convergence_time
from quad_gpebo_control.params import ProfileParams, Scenario, default_config_path, load_scenario
from quad_sim.offline.simulation import simulate

FORCE_CYCLE = ("constant 3", "ramp", "sine 1 1 0.3", "constant -2", "constant 1", "constant 0")
TORQUE_CYCLE = ("constant 1", "constant -1", "sine 0 1 0.3", "constant 0.5", "ramp", "constant 0")


def _pieces(cycle, starts) -> tuple[str, ...]:
    out = ["constant 0"]
    for k, t0 in enumerate(starts[1:]):
        piece = cycle[k % len(cycle)]
        if piece == "ramp":  # from 2 at t0, slope -0.1 per second (absolute-time grammar: 2 + 0.1 t0 - 0.1 t)
            piece = f"ramp {2.0 + 0.1 * t0:g} -0.1"
        out.append(piece)
    return tuple(out)


def change_times(duration: float, every: float) -> list[float]:
    """Disturbance changes at every/2, every/2 + every, ...: never on a restart time (multiples of every)."""
    return [float(t) for t in np.arange(every / 2, duration - 1e-9, every)]


def long_flight_scenario(base: Scenario, duration: float, every: float, rate: float, restart_period: float,
                         handover: float) -> Scenario:
    starts = tuple([0.0] + change_times(duration, every))
    disturbance = dataclasses.replace(base.plant.disturbance,
                                      force=ProfileParams(starts=starts, pieces=_pieces(FORCE_CYCLE, starts)),
                                      torque=ProfileParams(starts=starts, pieces=_pieces(TORQUE_CYCLE, starts)))
    plant = dataclasses.replace(base.plant, duration=duration, disturbance=disturbance, control_rate=rate)
    gpebo = dataclasses.replace(base.observer.gpebo, restart_period=restart_period, handover=handover)
    observer = dataclasses.replace(base.observer, kind="gpebo", gpebo=gpebo, control_rate=rate)
    controller = dataclasses.replace(base.controller, control_rate=rate)
    return dataclasses.replace(base, plant=plant, observer=observer, controller=controller)


def fly(scenario: Scenario) -> dict:
    """One run, reduced to what the report needs (the full log is ~2 GB of Python floats at 1 kHz)."""
    start = time.perf_counter()
    log = simulate(scenario)
    return dict(t=log.t, eta_error=(log.disturbance_hat - log.disturbance)[:, 0, :],
                position_error=log.position_error[:, 0, :], u=log.u[:, 0, :],
                finite=bool(np.isfinite(log.state).all()), wall=time.perf_counter() - start)


def torque_jumps(run: dict, handovers: list[float], changes: list[float], handover: float) -> dict[str, float]:
    """max (99th percentile, median) of |U_j(t_k) - U_j(t_{k-1})|, j = 2..4, in three disjoint sets of steps."""
    t, du = run["t"][1:], np.abs(np.diff(run["u"][:, 1:], axis=0)).max(axis=1)
    near_change = np.zeros(len(t), bool)
    for tc in changes:
        near_change |= (t >= tc) & (t < tc + 2.0)
    in_handover = np.zeros(len(t), bool)
    for tr in handovers:
        in_handover |= (t >= tr) & (t < tr + handover + 0.1)
    in_handover &= ~near_change
    steady = ~near_change & ~in_handover & (t > 5.0)  # after the take-off transient

    def peak(mask):
        if not mask.any():
            return "-"
        return f"{du[mask].max():.3g} (p99 {np.percentile(du[mask], 99):.3g}, median {np.median(du[mask]):.3g})"

    return {"hand-over windows": peak(in_handover), "2 s after a change": peak(near_change),
            "elsewhere (t > 5 s)": peak(steady)}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--config", type=Path, default=None, help="base params file (default: the paper's)")
    parser.add_argument("--duration", type=float, default=600.0, help="[s] (default 600)")
    parser.add_argument("--rate", type=float, default=1000.0, help="control rate [Hz] (default 1000)")
    parser.add_argument("--change-every", type=float, default=30.0, help="[s] between disturbance changes")
    parser.add_argument("--restart-period", type=float, default=60.0, help="gpebo.restart_period [s]")
    parser.add_argument("--handover", type=float, default=1.0, help="gpebo.handover [s]")
    parser.add_argument("--tolerance", type=float, default=0.1, help="settled: |eta_hat - eta| below this [m/s^2]")
    args = parser.parse_args(argv)

    base = load_scenario(args.config or default_config_path())
    variants = {"no restarts (paper)": 0.0, f"restart every {args.restart_period:g} s": args.restart_period}
    scenarios = {name: long_flight_scenario(base, args.duration, args.change_every, args.rate, rp, args.handover)
                 for name, rp in variants.items()}
    print(f"{args.duration:g} s at {args.rate:g} Hz, disturbance change every {args.change_every:g} s; "
          f"flying {len(scenarios)} variants in parallel ...", flush=True)
    with ProcessPoolExecutor(max_workers=len(scenarios)) as pool:
        runs = dict(zip(scenarios, pool.map(fly, scenarios.values())))

    changes = change_times(args.duration, args.change_every)
    horizon = args.change_every - 1e-6
    pieces = scenarios[next(iter(scenarios))].plant.disturbance.force.pieces
    settle = {name: [convergence_time(run["t"], run["eta_error"][:, i], changes, args.tolerance, horizon)
                     for i in range(3)] for name, run in runs.items()}
    for name, run in runs.items():
        print(f"  {name}: {run['wall']:.0f} s wall, state finite: {run['finite']}")
    print(f"\nsettling time [s] of |eta_hat - eta| < {args.tolerance:g} m/s^2 on x / y / z, and RMS position "
          f"error [m] over the interval, per change:")
    header = f"{'change at':>10s} {'force piece':>16s}" + "".join(f"{name:>34s}" for name in runs)
    print(header)
    for c, tc in enumerate(changes):
        row = f"{tc:10.0f} {pieces[c + 1]:>16s}"
        for name, run in runs.items():
            sel = (run["t"] >= tc) & (run["t"] < tc + args.change_every)
            rms = math.sqrt(float((run["position_error"][sel] ** 2).sum(axis=1).mean()))
            xyz = " / ".join(f"{settle[name][i][c]:5.2f}" for i in range(3))
            row += f"{xyz:>24s}  {rms:7.3f} m"
        print(row)

    handovers = [float(t) for t in np.arange(args.restart_period, args.duration, args.restart_period)]
    print("\nmax |U_j(t_k) - U_j(t_k-1)| per step, j = 2..4 [N m]:")
    for name, run in runs.items():
        jumps = torque_jumps(run, handovers, changes, args.handover)
        print(f"  {name}:\n" + "".join(f"      {k:>20s}: {v}\n" for k, v in jumps.items()), end="")
    if handovers:
        # the two runs are identical until the first restart: their difference is the hand-over's doing
        paper, restarted = runs.values()
        t0 = handovers[0]
        sel = (paper["t"] >= t0) & (paper["t"] < t0 + args.handover + 0.2)
        du = np.abs(restarted["u"][sel, 1:] - paper["u"][sel, 1:]).max()
        de = np.abs(restarted["eta_error"][sel, :3] - paper["eta_error"][sel, :3]).max()
        print(f"first hand-over (t = {t0:g} s .. +{args.handover + 0.2:g} s), restarted minus paper run: "
              f"max |dU_2..4| = {du:.3g} N m, max |d eta_hat_xyz| = {de:.3g} m/s^2")
    return 0


if __name__ == "__main__":
    sys.exit(main())
