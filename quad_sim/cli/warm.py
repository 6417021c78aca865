"""``python -m quad_sim.cli.warm --warm``: compile every kernel into numba's cache (``make setup``).

:func:`warm` runs every compiled path once, through the code that uses it (the
offline loop, a batch, the nodes' one-step calls, the plant's step, the
continuous loop), so it sits above all of them: nothing imports this module
but the command line (``quad-gpebo bench`` runs it in a new process).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from ..offline.continuous import simulate_continuous  # experiment --loop continuous
from ..offline.experiment import scenario_for
from quad_gpebo_control.kernels import core
from quad_gpebo_control.kernels.stages import CompiledController, CompiledObserverStage  # the nodes' one-step calls
from quad_gpebo_control.model import RigidBody
from ..montecarlo.sampling import noise_generator
from quad_gpebo_control.observers import make_observer
from quad_gpebo_control.params import default_config_path, load_scenario
from ..offline.simulation import build_plant, simulate


def warm(verbose: bool = True) -> dict:
    """Compile (or load from the cache) every kernel on a short run of the paper scenario; seconds taken."""
    out = {}
    base = load_scenario(default_config_path())
    start = time.perf_counter()
    for scheme in ("gpebo", "eso", "nftsm"):
        simulate(scenario_for(base, scheme), 0.01)
    simulate(scenario_for(base, "gpebo"), 0.01, batch=2)
    simulate(scenario_for(base, "gpebo"), 0.01, batch=2, parallel=True)
    for scheme in ("gpebo", "eso", "nftsm"):
        sc = scenario_for(base, scheme)
        nominal = RigidBody.from_params(sc.observer.model)
        stage = CompiledObserverStage(make_observer(sc.observer, nominal.drag), nominal)
        ctl = CompiledController(sc.controller, RigidBody.from_params(sc.controller.model))
        y, omega = list(sc.plant.initial_state[:6]), None
        for k in range(3):
            omega = ctl.update(k / sc.controller.control_rate, y, stage.step(y, omega)).omega
    build_plant(base).step([400.0] * 4)  # the plant node's one-step call
    core.standard_normal_into(noise_generator(0), np.empty((1, 6)))  # a sweep's pose noise
    for scheme in ("gpebo", "eso", "nftsm"):
        simulate_continuous(scenario_for(base, scheme), 0.01)
    out["kernels_s"] = time.perf_counter() - start
    if verbose:
        print(f"numba kernels ready in {out['kernels_s']:.1f} s")
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m quad_sim.cli.warm", description=__doc__.splitlines()[0])
    parser.add_argument("--warm", action="store_true", help="compile (or load) every kernel now")
    args = parser.parse_args(argv)
    if args.warm:
        warm()
    return 0


if __name__ == "__main__":
    sys.exit(main())
