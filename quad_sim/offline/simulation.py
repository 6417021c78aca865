"""The closed loop, offline: plant, observer and controller stepped in one process.

One control period ``h = 1/control_rate``, at ``t_k = k h``:

1. the plant's pose ``y_k`` is measured (no velocity);
2. the observer updates with ``y_k`` and the rotor speeds held over
   ``[t_{k-1}, t_k]`` (:class:`~quad_gpebo_control.kernels.stages.ObserverStage`, as in the observer node);
3. the controller computes rotor speeds from ``y_k`` and the estimate;
4. the plant holds them over ``[t_k, t_{k+1}]``.

:func:`simulate` runs these stages compiled (:mod:`quad_gpebo_control.kernels`):
one code path, a batch is a loop over runs inside the kernel and a single
run is a batch of one. Every array of a :class:`RunLog` has a batch axis.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from quad_sim.disturbances import external_disturbance
from quad_gpebo_control.model import RigidBody
from quad_sim.plant import Plant

from quad_gpebo_control.errors import DivergedError
from quad_gpebo_control.params import Scenario

__all__ = ["RunLog", "simulate", "build_plant"]


@dataclass
class RunLog:
    """Time series of a run or a batch, arrays (N, B, ...) at the control samples."""

    t: np.ndarray  # (N,) s
    state: np.ndarray  # (N, B, 12) true state
    reference: np.ndarray  # (N, B, 6) x_d, y_d, z_d, phi_d, theta_d, psi_d
    reference_rate: np.ndarray  # (N, B, 6)
    velocity_hat: np.ndarray  # (N, B, 6) estimated x_2
    disturbance_hat: np.ndarray  # (N, B, 6) estimated eta_2
    disturbance: np.ndarray  # (N, B, 6) true eta_2
    u: np.ndarray  # (N, B, 4) demanded U1..U4
    omega: np.ndarray  # (N, B, 4) rotor speeds commanded
    surface: np.ndarray  # (N, B, 6)
    scheme: str = ""

    SERIES = ("state", "reference", "reference_rate", "velocity_hat", "disturbance_hat", "disturbance", "u",
              "omega", "surface")

    @property
    def position_error(self) -> np.ndarray:
        return self.state[:, :, :3] - self.reference[:, :, :3]

    def run(self, i: int) -> "RunLog":
        """Run i of the batch, keeping a batch axis of 1."""
        return dataclasses.replace(self, **{k: getattr(self, k)[:, i:i + 1] for k in self.SERIES})


def build_plant(scenario: Scenario, batch: int | None = None, body: RigidBody | None = None,
                disturbance=None, initial_state=None):
    """The scenario's plant: one run (``batch=None``, floats; the compiled step) or B runs ((B,) arrays, the
    float/array code).

    ``plant.backend: rotorpy`` gives a :class:`quad_sim.rotorpy_plant.RotorpyPlant` (one run, the
    scenario's own vehicle: ``body`` and ``initial_state`` overrides are refused).
    """
    p = scenario.plant
    if p.backend == "rotorpy":
        if batch is not None or body is not None or initial_state is not None:
            raise ValueError("plant.backend 'rotorpy' steps one run of the scenario's own vehicle")
        from quad_sim.rotorpy_plant import RotorpyPlant

        return RotorpyPlant(p, disturbance or external_disturbance(p.disturbance))
    limits = (0.0, p.actuator.rotor_speed_max) if p.actuator.mode == "limited" else None
    return Plant(body or RigidBody.from_params(p.model), disturbance or external_disturbance(p.disturbance),
                 1.0 / p.control_rate, p.integration_substeps,
                 p.initial_state if initial_state is None else initial_state, batch, limits, compiled=batch is None)


def simulate(scenario: Scenario, duration: float | None = None, batch: int | None = None, *,
             progress: Callable[[int], None] | None = None, record: bool = True, roundtrip: bool = True,
             parallel: bool = False) -> RunLog:
    """Run the closed loop for ``duration`` seconds (default: the scenario's), compiled.

    The loop is the numba kernel :func:`quad_gpebo_control.kernels.core.run_one`
    (one code path: a single run is a batch of one, ``batch=B`` steps B
    identical runs, each exactly the single run; a single run whose state
    leaves the float range raises :class:`~quad_gpebo_control.errors.DivergedError`,
    a batch carries the non-finite values). ``progress(n)`` is called
    every 1000 steps. ``record=False`` keeps no time series (the log's series
    are then empty, (0, B, 0)). ``roundtrip`` (default): every conversion the
    nodes make between the core and their messages (the pose's quaternion round
    trip, the estimate's body twist and back, yaw unwrapping), so a lockstep
    run through the nodes gives this loop's numbers bit for bit; ``False``: the
    core alone (the readable classes' arithmetic). ``parallel``: runs of a
    batch spread over numba's threads.

    The kernel knows the paper's model only: a scenario with another ``plant.backend`` (``rotorpy``) is
    refused (ValueError), never flown on our model instead; :func:`~.stepped.simulate_stepped` runs it.
    """
    if scenario.plant.backend != "numba":
        raise ValueError(f"simulate() runs the compiled model (plant.backend 'numba'), not plant.backend "
                         f"{scenario.plant.backend!r}: use quad_sim.offline.stepped.simulate_stepped")
    from quad_gpebo_control.kernels.core import REC_FIELDS
    from quad_gpebo_control.kernels.program import Program, runs_of_scenario

    program = Program(scenario, roundtrip=roundtrip)
    steps = program.steps(duration)
    b = batch or 1
    runs = runs_of_scenario(scenario, b)
    state = program.new_state(runs)
    rec = np.zeros((steps if record else 0, b, 56))
    chunk = 1000
    with np.errstate(all="ignore"):
        for k0 in range(0, steps, chunk):
            k1 = min(steps, k0 + chunk)
            program.run(runs, state, k0, k1, rec=rec, parallel=parallel)
            if batch is None and not np.isfinite(state[0, :12]).all():
                bad = ~np.isfinite(rec[k0:k1, 0, :12]).all(axis=1) if record else np.ones(1, dtype=bool)
                k = k0 + int(np.argmax(bad)) if record and bad.any() else k1
                raise DivergedError(f"the simulated vehicle diverged at t = {(k - 1) / program.rate:g} s: "
                                    "its state left the float range")
            if progress is not None and k1 - k0 == chunk:
                progress(chunk)
    series, col = {}, 0
    for name, width in REC_FIELDS:
        series[name] = rec[:, :, col:col + width] if record else np.empty((0, b, 0))
        col += width
    return RunLog(t=np.arange(steps) / program.rate, scheme=scenario.observer.kind, **series)
