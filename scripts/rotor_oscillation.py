"""Rotor oscillation on the shipped vehicles (docs/smoothness.md): 120 s of each scheme on our plant.

    python scripts/rotor_oscillation.py crazyflie:none crazyflie hummingbird x500

``NAME`` flies config/vehicles/NAME.yaml as shipped, ``NAME:KIND`` with ``controller.smoothing.kind`` KIND.
Per rotor: the sign flips of the speed steps after 2 s, and the peak to peak of the speed about its 50 ms
moving mean within 50 ms windows (median and largest window), in % of the hover speed.
"""
import sys
import dataclasses
import numpy as np
from quad_gpebo_control.params import default_config_path, load_scenario, vehicle_path
from quad_gpebo_control.model import RigidBody
from quad_sim.offline.experiment import scenario_for
from quad_sim.offline.simulation import simulate

for v in sys.argv[1:]:
    name, _, smooth = v.partition(":")
    sc = load_scenario([default_config_path(), vehicle_path(name)])
    if smooth:
        sm = dataclasses.replace(sc.controller.smoothing, kind=smooth)
        sc = dataclasses.replace(sc, controller=dataclasses.replace(sc.controller, smoothing=sm))
    hover = RigidBody.from_params(sc.plant.model).hover_speed()
    for scheme in ("nftsm", "eso", "gpebo"):
        log = simulate(scenario_for(sc, scheme), duration=120.0)
        t, w = np.asarray(log.t), np.asarray(log.omega[:, 0])
        late = t >= 2.0
        d = np.diff(w[late], axis=0)
        flips = ((d[1:] * d[:-1]) < 0).mean(axis=0)
        k = 50
        kern = np.ones(k) / k
        osc = []
        for i in range(4):
            x = w[late, i]
            mean = np.convolve(x, kern, mode="same")
            r = (x - mean)[k:-k]
            # peak to peak within each 50 ms window, the largest over the run after 2 s
            n = len(r) // k
            pp = r[: n * k].reshape(n, k).max(axis=1) - r[: n * k].reshape(n, k).min(axis=1)
            osc.append((np.median(pp) / hover * 100, pp.max() / hover * 100))
        windows = [f"{a:.2f}/{b:.1f}" for a, b in osc]
        print(f"{name:12s} {smooth or 'file':11s} {scheme:6s} flips after 2 s % {np.round(100 * flips, 1).tolist()} "
              f"p-p in 50 ms windows about the 50 ms mean, % hover, median/max {windows} (hover {hover:.0f} rad/s)",
              flush=True)
