"""The paper's experiment: three schemes on one scenario, ISE/IAE beside the paper's table.

Scheme ids (the paper's names):

* ``nftsm`` -- NFTSM without observer (observer kind ``none``: finite-difference
  velocity, no disturbance compensation);
* ``eso``   -- CNFTSM + linear ESO;
* ``gpebo`` -- CNFTSM + ARGPEBO (the paper's proposal).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from .metrics import AXES, divergence_time, tracking_metrics
from .params import Scenario
from .simulation import RunLog, simulate

__all__ = ["SCHEMES", "PAPER_TABLE", "scenario_for", "run_schemes", "metrics_of", "format_table",
           "ordering_holds", "eso_sweep", "format_sweep", "write_json"]

SCHEMES = {"nftsm": "none", "eso": "eso", "gpebo": "gpebo"}
LABELS = {"nftsm": "NFTSM", "eso": "CNFTSM+ESO", "gpebo": "CNFTSM+ARGPEBO"}

# The paper's Tables ("Simulation Results and Performance Evaluation"), for comparison only.
PAPER_TABLE = {
    "nftsm": {"ISE": {"x": 30.17, "y": 30.94, "z": 33.72}, "IAE": {"x": 27.74, "y": 27.72, "z": 29.57}},
    "eso": {"ISE": {"x": 5.002, "y": 4.362, "z": 7.291}, "IAE": {"x": 9.029, "y": 8.094, "z": 10.19}},
    "gpebo": {"ISE": {"x": 0.7719, "y": 0.09855, "z": 3.041}, "IAE": {"x": 1.968, "y": 1.148, "z": 3.202}},
}


def scenario_for(scenario: Scenario, scheme: str) -> Scenario:
    """The scenario with the observer of ``scheme`` (one of :data:`SCHEMES`)."""
    if scheme not in SCHEMES:
        raise ValueError(f"unknown scheme {scheme!r}; choose from {', '.join(SCHEMES)}")
    return scenario.with_observer(SCHEMES[scheme])


def metrics_of(log: RunLog, run: int = 0) -> dict:
    """ISE, IAE (whole run), RMSE, peak (after 5 s) of one run's position error, and when it diverged."""
    out = tracking_metrics(log.t, log.position_error[:, run])
    out["diverged_at"] = divergence_time(log.t, log.state[:, run], log.reference[:, run])
    return out


def run_schemes(scenario: Scenario, schemes: Iterable[str] = SCHEMES, duration: float | None = None,
                progress: Callable[[int], None] | None = None) -> dict[str, RunLog]:
    """Run each scheme offline; returns the logs by scheme id."""
    return {s: simulate(scenario_for(scenario, s), duration, progress=progress) for s in schemes}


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
        out[float(w)] = metrics_of(simulate(sc, duration, progress=progress))
    return out


def format_sweep(sweep: dict[float, dict], gpebo: dict | None = None) -> str:
    """One line per bandwidth; total ISE over x, y, z, and where ESO first matches ARGPEBO."""
    lines = [f"{'w_o [rad/s]':>12s}" + "".join(f"{'ISE ' + a:>11s}" for a in AXES) + f"{'ISE sum':>11s}"]
    for w, m in sweep.items():
        lines.append(f"{w:12g}" + "".join(f"{m['ISE'][a]:11.4g}" for a in AXES) + f"{sum(m['ISE'].values()):11.4g}")
    if gpebo is not None:
        target = sum(gpebo["ISE"].values())
        lines.append(f"{'ARGPEBO':>12s}" + "".join(f"{gpebo['ISE'][a]:11.4g}" for a in AXES) + f"{target:11.4g}")
        match = [w for w, m in sweep.items() if sum(m["ISE"].values()) <= target]
        lines.append(f"ESO matches ARGPEBO's total ISE from w_o = {min(match):g} rad/s" if match
                     else "ESO does not reach ARGPEBO's total ISE at any swept bandwidth")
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
