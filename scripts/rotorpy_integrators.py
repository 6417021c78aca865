"""How accurate RotorPy's step is with each ``plant.rotorpy.integrator`` (docs/rotorpy.md).

    python scripts/rotorpy_integrators.py [VEHICLE] [SECONDS]     # default: hummingbird 10

Flies CNFTSM+ARGPEBO on RotorPy (the vehicle file as shipped) with a tight reference step: RotorPy's own
``solve_ivp`` RK45 at rtol 1e-10, atol 1e-12. Every 10th period the plant is copied three times and each copy
takes the same period with the same command: ``rk45`` as RotorPy ships it (scipy's defaults, rtol 1e-3, atol
1e-6), ``rk4`` (one classical RK4 step of RotorPy's derivative) and the reference. Printed per integrator: the
largest one-period error against the reference in position [m], velocity [m/s], attitude (quaternion
components), body rates [rad/s] and rotor speeds [rad/s], and the time one period takes.
"""
from __future__ import annotations

import copy
import dataclasses
import sys
import time

import numpy as np

from quad_gpebo_control.params import default_config_path, load_scenario, vehicle_path
from quad_sim.offline.experiment import scenario_for
from quad_sim.offline.stepped import simulate_stepped
from quad_sim.rotorpy_plant import RotorpyPlant

TIGHT = {"method": "RK45", "rtol": 1e-10, "atol": 1e-12}
PARTS = {"x [m]": slice(0, 3), "v [m/s]": slice(3, 6), "q": slice(6, 10), "w [rad/s]": slice(10, 13),
         "rotors [rad/s]": slice(16, 20)}


def packed(plant: RotorpyPlant) -> np.ndarray:
    return plant.vehicle._pack_state(plant._rp)


def variant(plant: RotorpyPlant, name: str) -> RotorpyPlant:
    c = copy.deepcopy(plant)
    c.rk4 = name == "rk4"
    c.vehicle.integrator_kwargs = TIGHT if name == "reference" else {"method": "RK45"}
    return c


def main(vehicle: str = "hummingbird", seconds: float = 10.0) -> None:
    sc = load_scenario([default_config_path(), vehicle_path(vehicle)])
    rp = dataclasses.replace(sc.plant.rotorpy, integrator="rk45")
    sc = dataclasses.replace(sc, plant=dataclasses.replace(sc.plant, backend="rotorpy", rotorpy=rp))
    errors = {n: {p: 0.0 for p in PARTS} for n in ("rk45", "rk4")}
    cost = {n: [] for n in ("rk45", "rk4", "reference")}
    step = RotorpyPlant.step

    def checked_step(self, omega):
        if self.k % 10 == 0:
            after = {}
            for name in cost:
                c = variant(self, name)
                t0 = time.perf_counter()
                step(c, omega)
                cost[name].append(time.perf_counter() - t0)
                after[name] = packed(c)
            for name in errors:
                d = np.abs(after[name] - after["reference"])
                for part, idx in PARTS.items():
                    errors[name][part] = max(errors[name][part], float(d[idx].max()))
        self.vehicle.integrator_kwargs = TIGHT  # the flight itself: the reference step
        self.rk4 = False
        return step(self, omega)

    RotorpyPlant.step = checked_step
    try:
        log = simulate_stepped(scenario_for(sc, "gpebo"), duration=seconds)
    finally:
        RotorpyPlant.step = step
    print(f"{vehicle}, CNFTSM+ARGPEBO, {seconds:g} s on RotorPy (reference step), {len(cost['rk4'])} periods "
          f"checked; final position error {np.abs(log.position_error[-1, 0]).max():.3g} m")
    print("largest one-period error against RK45 at rtol 1e-10 / atol 1e-12:")
    print(f"{'integrator':>12} " + " ".join(f"{p:>16}" for p in PARTS) + f" {'ms per period':>14}")
    for name in ("rk45", "rk4"):
        print(f"{name:>12} " + " ".join(f"{errors[name][p]:16.3e}" for p in PARTS)
              + f" {1e3 * np.median(cost[name]):14.3f}")
    print(f"{'reference':>12} " + " " * (17 * len(PARTS) - 1) + f" {1e3 * np.median(cost['reference']):14.3f}")


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["hummingbird"]), *(float(a) for a in sys.argv[2:3]))
