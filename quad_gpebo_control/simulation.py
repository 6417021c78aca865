"""The closed loop, offline: plant, observer and controller stepped in one process.

One control period ``h = 1/control_rate``, at ``t_k = k h``:

1. the plant's pose ``y_k`` is measured (no velocity);
2. :class:`ObserverStage` updates the observer with ``y_k`` and the rotor
   speeds held over ``[t_{k-1}, t_k]``;
3. the controller computes rotor speeds from ``y_k`` and the estimate;
4. the plant holds them over ``[t_k, t_{k+1}]``.

The nodes run exactly these stages (the observer node calls
:class:`ObserverStage`, the controller node :class:`~.controller.Cnftsm`),
so a lockstep run through DDS reproduces :func:`simulate`.
Every array has a leading batch axis: ``batch`` independent runs step together.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

import numpy as np

from quad_sim.disturbances import external_disturbance
from quad_sim.dynamics import RigidBody, mixer
from quad_sim.plant import Plant

from .controller import Cnftsm
from .observers import Estimate, make_observer
from .params import Scenario

__all__ = ["ObserverStage", "RunLog", "simulate", "build_plant"]


class ObserverStage:
    """An observer fed with pose and rotor speeds, as the observer node feeds it."""

    def __init__(self, observer, body: RigidBody):
        self.observer = observer
        self.body = body
        self.y_prev = None

    def step(self, y, omega_prev) -> Estimate:
        """Estimate at pose ``y`` (6); ``omega_prev`` (4) was held since the previous pose (None at start)."""
        if self.y_prev is None or omega_prev is None:
            est = self.observer.reset(y)
        else:
            u = mixer(omega_prev, self.body)
            b0 = self.body.channel_inputs(u, self.y_prev[3:])
            b1 = self.body.channel_inputs(u, y[3:])
            est = self.observer.update(y, b0, b1)
        self.y_prev = list(y)
        return est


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


def _as_series(records: list, batch: int | None) -> np.ndarray:
    """Per-step component lists -> (N, B, n): floats give B = 1, (B,) arrays give B.

    Components that are floats within a batch (e.g. a reference shared by all
    runs) are broadcast.
    """
    if batch is None:
        return np.asarray(records, dtype=float)[:, None, :]
    out = np.empty((len(records), batch, len(records[0])))
    for k, row in enumerate(records):
        for i, v in enumerate(row):
            out[k, :, i] = v
    return out


def build_plant(scenario: Scenario, batch: int | None = None, body: RigidBody | None = None,
                disturbance=None, initial_state=None) -> Plant:
    """The scenario's plant: one run (``batch=None``, floats) or B runs ((B,) arrays)."""
    p = scenario.plant
    limits = (0.0, p.actuator.rotor_speed_max) if p.actuator.mode == "limited" else None
    return Plant(body or RigidBody.from_params(p.model), disturbance or external_disturbance(p.disturbance),
                 1.0 / p.control_rate, p.integration_substeps,
                 p.initial_state if initial_state is None else initial_state, batch, limits)


def simulate(scenario: Scenario, duration: float | None = None, batch: int | None = None, *,
             plant: Plant | None = None, progress: Callable[[int], None] | None = None,
             measurement: Callable[[int, list], list] | None = None, record: bool = True) -> RunLog:
    """Run the closed loop for ``duration`` seconds (default: the scenario's).

    ``batch=None`` runs one vehicle with float arithmetic (fastest for one
    run); ``batch=B`` runs B identical vehicles as (B,) arrays. ``plant``
    overrides the scenario's plant (e.g. a perturbed model per run);
    ``measurement(k, pose)`` may corrupt the pose the observer and controller
    see (noise, quantisation, latency); ``progress(n)`` is called every 1000 steps.
    ``record=False`` keeps no time series (long batches that reduce on the fly
    in ``plant``/``measurement``): the log's series are then empty, (0, B, 0).
    """
    rate = scenario.plant.control_rate
    steps = int(round((scenario.plant.duration if duration is None else duration) * rate))
    plant = plant or build_plant(scenario, batch)
    nominal = RigidBody.from_params(scenario.observer.model)
    stage = ObserverStage(make_observer(scenario.observer, nominal.drag), nominal)
    controller = Cnftsm(scenario.controller, RigidBody.from_params(scenario.controller.model))

    records: dict[str, list] = {k: [] for k in RunLog.SERIES}
    omega = None
    for k in range(steps):
        t = k / rate
        y = plant.pose() if measurement is None else measurement(k, plant.pose())
        est = stage.step(y, omega)
        out = controller.update(t, y, est)
        if record:
            records["state"].append(plant.state)
            records["disturbance"].append(plant.lumped_disturbance())
            records["velocity_hat"].append(est.velocity)
            records["disturbance_hat"].append(est.disturbance)
            records["reference"].append(out.reference)
            records["reference_rate"].append(out.reference_rate)
            records["u"].append(out.u)
            records["omega"].append(out.omega)
            records["surface"].append(out.surface)
        omega = out.omega
        plant.step(omega)
        if progress is not None and (k + 1) % 1000 == 0:
            progress(1000)
    batch = None if isinstance(plant.state[0], float) else len(plant.state[0])
    series = {k: _as_series(v, batch) if record else np.empty((0, batch or 1, 0)) for k, v in records.items()}
    return RunLog(t=np.arange(steps) / rate, scheme=scenario.observer.kind, **series)
