"""What an observer fed the demanded wrench would have estimated: the wind-up the achieved wrench prevents.

    .venv/bin/python scripts/windup_replay.py hummingbird 120

For each observer scheme, one offline run of the vehicle (saturation-aware allocation), then two replays
of a fresh observer stage on the same poses (quad_sim.offline.experiment.replay_observer): fed the speeds
sent (the achieved wrench, what the loop does: equal to the run's own estimates) and fed speeds that would
realise the law's demanded U (signed square roots of the inverse mixer: what an observer fed the demand
sees). Printed: the disturbance-estimate error against the true lumped disturbance, RMS over the steps
within 0.2 s after a saturated step, per channel group (force x, y, z [m/s^2]; torque phi, theta, psi
[rad/s^2]), and over the whole run after 5 s. An open-loop replay: in closed loop the demand-fed estimate
would also feed back into the law.
"""

from __future__ import annotations

import sys

import numpy as np

from quad_gpebo_control.control.allocation import squared_speeds
from quad_sim.offline.experiment import replay_observer, scenario_for, simulate_loop
from quad_gpebo_control.model import RigidBody, mixer
from quad_gpebo_control.numerics import signed_sqrt
from quad_gpebo_control.params import default_config_path, load_scenario, vehicle_path


def main(vehicle: str, duration: float) -> int:
    base = load_scenario([default_config_path(), vehicle_path(vehicle)])
    print(f"{vehicle}, {duration:g} s; disturbance-estimate error RMS (x, y, z m/s^2 | phi, theta, psi rad/s^2)")
    for scheme in ("eso", "gpebo"):
        sc = scenario_for(base, scheme)
        log = simulate_loop(sc, duration)
        body = RigidBody.from_params(sc.controller.model)
        omega, u = log.omega[:, 0], log.u[:, 0]
        achieved = np.array([mixer(list(w), body) for w in omega])
        saturated = ~np.all(np.isclose(achieved, u, rtol=1e-9, atol=1e-9), axis=1)
        window = np.convolve(saturated.astype(float), np.ones(int(0.2 * sc.plant.control_rate)))[:len(u)] > 0
        late = log.t >= 5.0
        demanded = np.array([[signed_sqrt(v) for v in squared_speeds(list(row), body)] for row in u])
        truth = log.disturbance[:, 0]
        print(f"{scheme}: {int(saturated.sum())} saturated steps, {int(window.sum())} steps within 0.2 s after one")
        for label, speeds in (("achieved (sent)", omega), ("demanded", demanded)):
            err = replay_observer(sc, log, speeds)[:, 6:] - truth
            rows = []
            for mask in (window & late, late):
                rms = np.sqrt(np.mean(err[mask] ** 2, axis=0)) if mask.any() else np.full(6, np.nan)
                rows.append(" ".join(f"{v:8.3g}" for v in rms))
            print(f"  fed {label:16s} after saturation: {rows[0]}   whole run after 5 s: {rows[1]}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1] if len(sys.argv) > 1 else "hummingbird",
                  float(sys.argv[2]) if len(sys.argv) > 2 else 120.0))
