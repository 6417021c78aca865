"""The closed loop in pure Python: the readable classes stepped one call at a time (the kernels' test oracle).

This is the loop :func:`quad_sim.offline.simulation.simulate` ran before it
was compiled: :class:`~quad_sim.plant.Plant`, the observer stage (below)
with the observer classes and :class:`~quad_gpebo_control.control.cnftsm.Cnftsm`, with
float arithmetic. It returns the same (N, 56) series as the kernel records.
"""

from __future__ import annotations

import numpy as np

from quad_gpebo_control.control.cnftsm import Cnftsm
from quad_gpebo_control.observers import Estimate, make_observer
from quad_gpebo_control.frames import unwrap
from quad_gpebo_control.ros import codec
from quad_sim.disturbances import external_disturbance
from quad_sim.plant import Plant
from quad_gpebo_control.model import RigidBody, mixer


class PythonObserverStage:
    """The observer stage in pure Python: reset at the first pose, else update with the held rotor speeds."""

    def __init__(self, observer, body: RigidBody):
        self.observer = observer
        self.body = body
        self.y_prev = None

    def step(self, y, omega_prev):
        if self.y_prev is None or omega_prev is None:
            est = self.observer.reset(y)
        else:
            u = mixer(omega_prev, self.body)
            b0 = self.body.channel_inputs(u, self.y_prev[3:])
            b1 = self.body.channel_inputs(u, y[3:])
            est = self.observer.update(y, b0, b1)
        self.y_prev = list(y)
        return est


def reference_run(scenario, duration: float, nodes: bool = False) -> np.ndarray:
    """(N, 56): state, true disturbance, x2_hat, eta_2_hat, reference, its rate, U, omega, surfaces.

    ``nodes``: with every conversion the nodes make (:mod:`quad_gpebo_control.ros.codec`, encoded and
    decoded as the nodes do): the observer reads the pose message, the controller the observer's odometry.
    """
    rate = scenario.plant.control_rate
    steps = int(round(duration * rate))
    p = scenario.plant
    limits = (0.0, p.actuator.rotor_speed_max) if p.actuator.mode == "limited" else None
    plant = Plant(RigidBody.from_params(p.model), external_disturbance(p.disturbance), 1.0 / p.control_rate,
                  p.integration_substeps, p.initial_state, None, limits, compiled=False)  # the float code
    nominal = RigidBody.from_params(scenario.observer.model)
    stage = PythonObserverStage(make_observer(scenario.observer, nominal.drag), nominal)
    controller = Cnftsm(scenario.controller, RigidBody.from_params(scenario.controller.model))
    rows, omega = [], None
    obs_psi = ctl_psi = None
    for k in range(steps):
        y = list(plant.pose())
        if nodes:  # observer node: PoseStamped -> pose, yaw unwrapped
            _, y = codec.POSE.decode(codec.POSE.encode(k, 1, y), 1)
            y[5] = obs_psi = unwrap(y[5], obs_psi)
        est = stage.step(y, omega)
        yc, est_c = y, est
        if nodes:  # controller node: Odometry (pose + body twist) -> pose, velocity; its own unwrap
            _, yc, velocity = codec.ODOMETRY.decode(codec.ODOMETRY.encode(k, 1, y, est.velocity), 1)
            est_c = Estimate(velocity=velocity, disturbance=list(est.disturbance))
            yc[5] = ctl_psi = unwrap(yc[5], ctl_psi)
        out = controller.update(k / rate, yc, est_c)
        rows.append(list(plant.state) + plant.lumped_disturbance() + list(est.velocity) + list(est.disturbance)
                    + list(out.reference) + list(out.reference_rate) + list(out.u) + list(out.omega)
                    + list(out.surface))
        omega = out.omega
        plant.step(omega)
    return np.array(rows, dtype=float)
