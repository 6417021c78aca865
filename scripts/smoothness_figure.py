"""The smoothness figure: rotor speed 1 and U4 over a 0.2 s window, paper law against the remedy, both loops.

Usage: python scripts/smoothness_figure.py [--start 45.0] [--width 0.2] [--out docs/img/smoothness_window.png]

CNFTSM+ARGPEBO in the paper scenario (config/paper.yaml), 50 s in each loop
(:func:`quad_sim.offline.experiment.simulate_loop`), drawn by
:func:`quad_sim.offline.plots.command_window`; each curve's label carries
its mean |dU4| per step and dU4 sign flips in the window.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

from quad_sim.offline.experiment import scenario_for, simulate_loop, with_loop
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.plots import command_window

REPO = Path(__file__).resolve().parents[1]

LAWS = {"paper law": {}, "regularised, 100 w_h": {"kind": "regularised", "width": 100.0},
        "implicit": {"kind": "implicit"}}
"""Curve label -> ``controller.smoothing`` changes (the paper law: none)."""


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--start", type=float, default=45.0, help="window start [s]")
    parser.add_argument("--width", type=float, default=0.2, help="window length [s]")
    parser.add_argument("--out", type=Path, default=REPO / "docs" / "img" / "smoothness_window.png")
    args = parser.parse_args()
    base = scenario_for(load_scenario(default_config_path()), "gpebo")
    duration = args.start + args.width + 0.01
    panels = {}
    for loop, title in (("sampled", "sampled loop, 1 kHz"), ("continuous", "continuous loop")):
        curves = {}
        for label, changes in LAWS.items():
            sm = dataclasses.replace(base.controller.smoothing, **changes)
            sc = dataclasses.replace(base, controller=dataclasses.replace(base.controller, smoothing=sm))
            curves[label] = simulate_loop(with_loop(sc, loop), duration)
        panels[title] = curves
    print(command_window(panels, args.out, args.start, args.width, model=base.plant.model))
    return 0


if __name__ == "__main__":
    sys.exit(main())
