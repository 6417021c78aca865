"""The sampled loop for a plant that is not compiled: one Python step per control period, as the nodes run it.

:func:`~.simulation.simulate` runs plant, observer and controller inside one
numba kernel, which only knows the paper's model. A plant with its own
stepping -- RotorPy's ``Multirotor`` (``plant.backend: rotorpy``,
:class:`quad_sim.rotorpy_plant.RotorpyPlant`) or any object with
``step(omega)``, ``pose()``, ``lumped_disturbance()`` and ``state`` -- runs
here instead, with the nodes' compiled stages
(:class:`~.kernels.stages.ObserverStage`,
:class:`~.kernels.stages.CompiledController`) and every conversion the nodes
make between them (:func:`pose_as_read`: the pose message's quaternion round
trip and yaw unwrap; :func:`odometry_as_read`: the estimate's body twist and
back). For the paper's own plant this loop gives :func:`~.simulation.simulate`'s
numbers bit for bit (tested), so a run here is what the nodes would fly.

At ``t_k = k h``: the pose ``y_k`` is read, the observer steps with the rotor
speeds over ``[t_{k-1}, t_k]`` (``observer.rotor_speeds``: ``command`` the command held,
``modelled`` the observer's motor model of it, ``measured`` the plant's ``rotor_speeds``,
what its motors report at ``t_k``: the topic ``rotor_speeds/measured`` of the nodes), the controller
computes ``w_k``, the log
records the state, the true lumped disturbance and the outputs at ``t_k``, and
the plant holds ``w_k`` over ``[t_k, t_{k+1}]``.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from quad_gpebo_control.frames import body_twist, quaternion_round_trip, unwrap, world_velocity
from quad_gpebo_control.kernels.core import REC_FIELDS
from quad_gpebo_control.kernels.stages import CompiledController, ObserverStage
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.observers import Estimate, make_observer

from quad_gpebo_control.params import Scenario
from .simulation import RunLog, build_plant

__all__ = ["simulate_stepped", "pose_as_read", "odometry_as_read"]

def pose_as_read(pose, previous_yaw: float | None) -> list[float]:
    """The pose (6) as a node reads it from a pose message (:func:`~.frames.quaternion_round_trip`), yaw unwrapped."""
    phi, theta, psi = quaternion_round_trip(pose[3], pose[4], pose[5])
    return [float(pose[0]), float(pose[1]), float(pose[2]), phi, theta, unwrap(psi, previous_yaw)]


def odometry_as_read(y, velocity, previous_yaw: float | None) -> tuple[list[float], list[float]]:
    """Pose and velocity as the controller reads them from ``estimate/odometry`` (pose round trip, body twist
    at ``y`` and back at the round-tripped attitude, yaw unwrapped against its own previous yaw)."""
    yc = pose_as_read(y, None)
    twist = body_twist(y[3:6], velocity)
    vel = list(world_velocity(yc[3:6], twist))
    yc[5] = unwrap(yc[5], previous_yaw)
    return yc, vel


def simulate_stepped(scenario: Scenario, duration: float | None = None, plant=None,
                     progress: Callable[[int], None] | None = None) -> RunLog:
    """One run of the sampled loop with ``plant`` (default: :func:`~.simulation.build_plant` of the scenario).

    Returns a :class:`~.simulation.RunLog` with a batch axis of 1; a plant
    whose state leaves the float range raises
    :class:`~quad_gpebo_control.errors.DivergedError`. ``progress(n)`` every
    1000 steps.
    """
    plant = build_plant(scenario) if plant is None else plant
    rate = scenario.plant.control_rate
    steps = int(round((scenario.plant.duration if duration is None else duration) * rate))
    obs_body = RigidBody.from_params(scenario.observer.model)
    stage = ObserverStage(make_observer(scenario.observer, obs_body.drag), obs_body, scenario.observer.rotor_speeds)
    controller = CompiledController(scenario.controller, RigidBody.from_params(scenario.controller.model))
    rec = np.zeros((steps, 1, sum(width for _, width in REC_FIELDS)))
    omega_prev, obs_yaw, ctl_yaw = None, None, None
    for k in range(steps):
        y = pose_as_read(plant.pose(), obs_yaw)
        obs_yaw = y[5]
        est = stage.step(y, omega_prev, plant.rotor_speeds)
        yc, vel = odometry_as_read(y, est.velocity, ctl_yaw)
        ctl_yaw = yc[5]
        out = controller.update(k / rate, yc, Estimate(velocity=vel, disturbance=list(est.disturbance)))
        rec[k, 0] = [*plant.state, *plant.lumped_disturbance(), *est.velocity, *est.disturbance, *out.reference,
                     *out.reference_rate, *out.u, *out.omega, *out.surface]
        plant.step(out.omega)  # raises DivergedError when the state leaves the float range
        omega_prev = out.omega
        if progress is not None and (k + 1) % 1000 == 0:
            progress(1000)
    series, col = {}, 0
    for name, width in REC_FIELDS:
        series[name] = rec[:, :, col:col + width]
        col += width
    return RunLog(t=np.arange(steps) / rate, scheme=scenario.observer.kind, **series)
