"""Batches of randomised runs: build them, step them together, reduce on the fly.

A :class:`Job` is one scheme on one group of variants (equal control rate and
actuator mode, since those change the controller itself). Everything else
that varies per run is a (B,) array stepped by the core as one batch:

* the plant's :class:`~quad_sim.dynamics.RigidBody` (perturbed coefficients),
  its initial state and its disturbance (:class:`FamilyDisturbance`: per-run
  profile family and amplitude); the controller and observer keep the
  scenario's nominal model;
* the pose the observer and controller see (:class:`PoseCorruption`: latency
  of k steps, white noise, quantisation) through ``simulate(measurement=...)``.

:class:`MonitoredPlant` accumulates ISE/IAE/RMSE/peak while stepping (no time
series are kept: ``simulate(record=False)``) and checks every run for
divergence after every step: a non-finite state, ``|phi|`` or ``|theta|``
beyond ``divergence.attitude``, or ``|p - p_d|`` beyond
``divergence.position_error``. A diverged run is frozen at its last good
state and its rotors are stopped, so it cannot poison the other runs of its
batch (every operation of the core is elementwise over the batch); its
metrics are reported as NaN with the reason and the time. Once every run of
a batch (or the one run) has diverged, the simulation stops early.

The same code with ``batch=None`` (floats) runs one variant alone
(:func:`run_variant`) and gives the batched numbers exactly.

Executors (:func:`execute`): ``serial`` (this process), ``process`` (a
``ProcessPoolExecutor`` of ``workers`` local processes, progress reported
through a queue) and ``dask`` (a ``distributed`` scheduler at an address,
or a loopback ``LocalCluster`` of ``workers`` processes when none is given).
"""

from __future__ import annotations

import collections
import dataclasses
import math
import multiprocessing
import queue as queue_module
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from collections.abc import Callable, Sequence

import numpy as np

from quad_sim.disturbances import ExternalDisturbance, external_disturbance
from quad_sim.dynamics import RigidBody
from quad_sim.plant import Plant

from ..errors import ConfigError
from ..experiment import scenario_for
from ..metrics import AXES
from ..params import DisturbanceParams, Scenario
from ..simulation import simulate
from ..trajectories import make_trajectory
from .sampling import Variant, noise_generator
from .spec import Divergence, SweepSpec

__all__ = ["Job", "MonitoredPlant", "PoseCorruption", "FamilyDisturbance", "plan_jobs", "run_batch",
           "run_variant", "execute", "group_scenario", "REASONS", "EXECUTORS"]

REASONS = {0: "", 1: "non-finite state", 2: "attitude limit", 3: "position error limit"}


class AllDiverged(Exception):
    """Raised by :class:`MonitoredPlant` once every run it steps has diverged: nothing is left to simulate."""
EXECUTORS = ("serial", "process", "dask")


def _column(variants: Sequence[Variant], batch: int | None, get: Callable[[Variant], float]):
    """A per-run value: a float for one run, a (B,) array for a batch."""
    if batch is None:
        return get(variants[0])
    return np.array([get(v) for v in variants], dtype=float)


class FamilyDisturbance:
    """F_d, tau_d of each run: its profile family times its amplitude factors.

    ``families`` are :class:`~quad_sim.disturbances.ExternalDisturbance` (one
    per family in the batch); ``index`` picks one per run, ``force_scale`` and
    ``torque_scale`` multiply F_d and tau_d (ints/floats for one run, (B,)
    arrays for a batch).
    """

    def __init__(self, families: Sequence[ExternalDisturbance], index, force_scale, torque_scale):
        self.families = list(families)
        self.index = index
        self.fs, self.ts = force_scale, torque_scale
        self.single = isinstance(index, (int, np.integer)) or len(self.families) == 1
        self.fixed = self.families[int(index) if isinstance(index, (int, np.integer)) else 0]

    def __call__(self, t: float) -> list:
        if self.single:
            v = self.fixed(t)
            return [self.fs * v[0], self.fs * v[1], self.fs * v[2], self.ts * v[3], self.ts * v[4], self.ts * v[5]]
        sel = np.array([f(t) for f in self.families])[self.index]  # (B, 6)
        return [self.fs * sel[:, 0], self.fs * sel[:, 1], self.fs * sel[:, 2], self.ts * sel[:, 3],
                self.ts * sel[:, 4], self.ts * sel[:, 5]]


class PoseCorruption:
    """``simulate(measurement=...)``: the pose ``latency`` steps old, plus noise, then rounded.

    ``y = q round((p(t_{k-L}) + sigma n_k) / q)`` per channel, with ``p(t_j)``
    held at ``p(t_0)`` for ``j < 0``, ``n_k`` standard normal from the run's
    own stream (:func:`~.sampling.noise_generator`, drawn in chunks of
    ``chunk`` steps x 6 channels), ``sigma`` the run's position or attitude
    noise std and ``q`` the quantum (no rounding where ``q = 0``). Each stage
    is on when the sweep enables it for any run, so one run alone and the same
    run in a batch take the same arithmetic.
    """

    def __init__(self, spec: SweepSpec, variants: Sequence[Variant], batch: int | None, chunk: int = 1000):
        m = spec.measurement
        self.batch = batch
        self.noisy, self.quantised, self.delayed = m.noisy, m.quantised, m.delayed
        self.quanta = (m.position_quantum,) * 3 + (m.attitude_quantum,) * 3
        pos_std = _column(variants, batch, lambda v: v.position_noise)
        att_std = _column(variants, batch, lambda v: v.attitude_noise)
        self.std = (pos_std,) * 3 + (att_std,) * 3
        lat = [v.latency for v in variants]
        self.latency = lat[0] if batch is None else np.array(lat)
        self.latencies = sorted(set(lat))
        self.history: collections.deque = collections.deque(maxlen=max(lat) + 1)
        self.generators = [noise_generator(v.seed) for v in variants] if self.noisy else []
        self.chunk = int(chunk)
        self.buffer = None

    def _noise(self, k: int) -> list:
        j = k % self.chunk
        if j == 0 or self.buffer is None:
            draws = [g.standard_normal((self.chunk, 6)) for g in self.generators]
            self.buffer = draws[0].tolist() if self.batch is None else np.stack(draws, axis=-1)
        return self.buffer[j]

    def __call__(self, k: int, pose: list) -> list:
        y = list(pose)
        if self.delayed:
            self.history.append(y)
            if self.batch is None:
                y = self.history[-1 - min(self.latency, k)]
            else:
                y = list(self.history[-1 - min(self.latencies[0], k)])
                for lag in self.latencies[1:]:
                    old = self.history[-1 - min(lag, k)]
                    mask = self.latency == lag
                    y = [np.where(mask, o, v) for o, v in zip(old, y)]
        if self.noisy:
            n = self._noise(k)
            y = [v + s * e for v, s, e in zip(y, self.std, n)]
        if self.quantised:
            floor = math.floor if self.batch is None else np.floor
            y = [floor(v / q + 0.5) * q if q > 0.0 else v for v, q in zip(y, self.quanta)]
        return y


class MonitoredPlant(Plant):
    """A :class:`~quad_sim.plant.Plant` that reduces its own run(s) while stepping.

    Per run: ``sum e^2`` and ``sum |e|`` of the position error
    ``e = p(t_k) - p_d(t_k)`` over every step (ISE and IAE times ``h``),
    ``sum e^2``, the count and ``max |e|`` from ``settle`` on (RMSE and peak),
    as :func:`~quad_gpebo_control.metrics.tracking_metrics` computes them from
    a log; and the divergence check of the module docstring after every step.
    """

    def __init__(self, *args, trajectory, rate: float, settle: float, divergence: Divergence, **kwargs):
        super().__init__(*args, **kwargs)
        batch = None if isinstance(self.state[0], float) else len(self.state[0])
        self.batch = batch
        zero = 0.0 if batch is None else np.zeros(batch)
        self.sq, self.ab, self.sq_late, self.peak = ([zero] * 3 for _ in range(4))
        self.n_late = 0
        self.rate = float(rate)
        # first sample with t_k >= settle, as tracking_metrics selects it
        self.k_late = max(0, math.floor(settle * self.rate) - 2)
        while self.k_late / self.rate < settle - 1e-12:
            self.k_late += 1
        self.trajectory = trajectory
        self.ref = list(trajectory(0.0).position)
        self.att_limit = divergence.attitude_rad
        self.pos_limit2 = divergence.position_error ** 2
        self.alive = True if batch is None else np.ones(batch, dtype=bool)
        self.all_alive = True
        self.reason = 0 if batch is None else np.zeros(batch, dtype=int)
        self.t_diverged = math.nan if batch is None else np.full(batch, math.nan)

    def step(self, omega) -> list:
        k, x, ref = self.k, self.state, self.ref
        late = k >= self.k_late
        for i in range(3):
            e = x[i] - ref[i]
            e2 = e * e
            self.sq[i] = self.sq[i] + e2
            self.ab[i] = self.ab[i] + abs(e)
            if late:
                self.sq_late[i] = self.sq_late[i] + e2
                self.peak[i] = np.maximum(self.peak[i], abs(e)) if self.batch else max(self.peak[i], abs(e))
        if late:
            self.n_late += 1
        if not self.all_alive:
            omega = [0.0] * 4 if self.batch is None else [np.where(self.alive, w, 0.0) for w in omega]
        new = super().step(omega)
        t1 = (k + 1) / self.rate
        self.ref = ref = list(self.trajectory(t1).position)
        if self.batch is None:
            if not self.alive:
                self.state = x
                return x
            reason = self._reason(new, ref)
            if reason:
                self.alive, self.all_alive, self.reason, self.t_diverged = False, False, reason, t1
                self.state = x
                raise AllDiverged
            return self.state
        finite = np.isfinite(sum(new))
        attitude_ok = (np.abs(new[3]) <= self.att_limit) & (np.abs(new[4]) <= self.att_limit)
        d = [new[i] - ref[i] for i in range(3)]
        position_ok = d[0] * d[0] + d[1] * d[1] + d[2] * d[2] <= self.pos_limit2
        bad = ~(finite & attitude_ok & position_ok) & self.alive
        if bad.any():
            code = np.where(~finite, 1, np.where(~attitude_ok, 2, 3))
            self.reason[bad] = code[bad]
            self.t_diverged[bad] = t1
            self.alive = self.alive & ~bad
            self.all_alive = False
            if not self.alive.any():
                self.state = x
                raise AllDiverged
        if not self.all_alive:
            self.state = [np.where(self.alive, n, o) for n, o in zip(new, x)]
        return self.state

    def _reason(self, s: list, ref: list) -> int:
        if not math.isfinite(sum(s)):
            return 1
        if not (abs(s[3]) <= self.att_limit and abs(s[4]) <= self.att_limit):
            return 2
        d0, d1, d2 = s[0] - ref[0], s[1] - ref[1], s[2] - ref[2]
        if not d0 * d0 + d1 * d1 + d2 * d2 <= self.pos_limit2:
            return 3
        return 0

    def diverge_now(self) -> None:
        """Mark the (single) run diverged: its arithmetic overflowed (floats raise, arrays give inf)."""
        self.alive, self.all_alive, self.reason = False, False, 1
        self.t_diverged = (self.k + 1) / self.rate

    def results(self) -> list[dict]:
        """Per run: ``diverged``, ``reason``, ``t_diverged`` and the metrics (NaN if diverged)."""
        h = 1.0 / self.rate
        n = self.batch or 1

        def per_run(values, i):
            return float(values if self.batch is None else values[i])

        out = []
        for i in range(n):
            alive = bool(self.alive if self.batch is None else self.alive[i])
            reason = int(self.reason if self.batch is None else self.reason[i])
            nan = {a: math.nan for a in AXES}
            if alive:
                late = self.n_late
                metrics = {
                    "ISE": {a: per_run(self.sq[j], i) * h for j, a in enumerate(AXES)},
                    "IAE": {a: per_run(self.ab[j], i) * h for j, a in enumerate(AXES)},
                    "RMSE": {a: math.sqrt(per_run(self.sq_late[j], i) / late) if late else math.nan
                             for j, a in enumerate(AXES)},
                    "peak": {a: per_run(self.peak[j], i) if late else math.nan for j, a in enumerate(AXES)},
                }
            else:
                metrics = {"ISE": nan, "IAE": dict(nan), "RMSE": dict(nan), "peak": dict(nan)}
            out.append({"diverged": not alive, "reason": REASONS[reason],
                        "t_diverged": per_run(self.t_diverged, i), **metrics})
        return out


@dataclass(frozen=True)
class Job:
    """One scheme on a group of variants (equal control rate and actuator mode)."""

    scheme: str
    spec: SweepSpec
    variants: tuple[Variant, ...]
    single: bool = False  # batch=None: one variant with float arithmetic

    @property
    def scenario(self) -> Scenario:
        v = self.variants[0]
        return scenario_for(group_scenario(self.spec.scenario, v.control_rate, v.actuator), self.scheme)

    @property
    def steps(self) -> int:
        return int(round(self.spec.run_duration * self.variants[0].control_rate))

    @property
    def run_steps(self) -> int:
        return self.steps * len(self.variants)


def group_scenario(scenario: Scenario, rate: float, actuator: str) -> Scenario:
    """The scenario at control rate ``rate`` [Hz] with ``actuator.mode`` = ``actuator`` (all nodes)."""
    rep = dataclasses.replace
    plant = rep(scenario.plant, control_rate=rate, actuator=rep(scenario.plant.actuator, mode=actuator))
    controller = rep(scenario.controller, control_rate=rate,
                     actuator=rep(scenario.controller.actuator, mode=actuator))
    observer = rep(scenario.observer, control_rate=rate)
    return rep(scenario, plant=plant, controller=controller, observer=observer)


def _families(spec: SweepSpec, scenario: Scenario, names: Sequence[str]) -> list[ExternalDisturbance]:
    out = []
    for name in names:
        pair = spec.disturbance.family(name)
        params = scenario.plant.disturbance if pair is None else DisturbanceParams(force=pair[0], torque=pair[1])
        out.append(external_disturbance(params))
    return out


def build_batch(job: Job, plant_class: type | None = None) -> tuple[Scenario, MonitoredPlant, PoseCorruption | None,
                                                             int | None]:
    """The job's scenario, plant (a ``plant_class``, default :class:`MonitoredPlant`),
    measurement hook and batch size (None: one run, floats)."""
    spec, variants = job.spec, job.variants
    if job.single and len(variants) != 1:
        raise ValueError("a single job holds exactly one variant")
    batch = None if job.single else len(variants)
    scenario = job.scenario
    p = scenario.plant
    nominal = p.model

    def col(get):
        return _column(variants, batch, get)

    body = RigidBody(mass=col(lambda v: v.mass), gravity=nominal.gravity, ix=col(lambda v: v.inertia[0]),
                     iy=col(lambda v: v.inertia[1]), iz=col(lambda v: v.inertia[2]),
                     arm_length=nominal.arm_length, k_t=col(lambda v: v.k_t), k_c=col(lambda v: v.k_c),
                     c_t=col(lambda v: v.c_t), c_m=col(lambda v: v.c_m))
    names = [n for n in spec.disturbance.profiles if any(v.profile == n for v in variants)]
    index = [names.index(v.profile) for v in variants]
    disturbance = FamilyDisturbance(_families(spec, scenario, names), index[0] if batch is None else np.array(index),
                                    col(lambda v: v.force_scale), col(lambda v: v.torque_scale))
    initial = [col(lambda v, i=i: p.initial_state[i] + v.offset[i]) for i in range(12)]
    limits = (0.0, p.actuator.rotor_speed_max) if p.actuator.mode == "limited" else None
    plant = (plant_class or MonitoredPlant)(
        body, disturbance, 1.0 / p.control_rate, p.integration_substeps, initial, batch, limits,
        trajectory=make_trajectory(scenario.controller.trajectory), rate=p.control_rate,
        settle=spec.settle, divergence=spec.divergence)
    measurement = PoseCorruption(spec, variants, batch) if spec.measurement.active else None
    return scenario, plant, measurement, batch


def run_batch(job: Job, progress: Callable[[int], None] | None = None, plant_class: type | None = None) -> list[dict]:
    """Step the job's runs together; one result dict per variant, in order.

    Each result: ``index``, ``seed``, ``scheme``, ``diverged``, ``reason``,
    ``t_diverged`` [s] and ``ISE``, ``IAE``, ``RMSE``, ``peak`` per axis.
    ``progress(n)`` receives run-steps (steps x runs).
    """
    return simulate_job(job, progress, plant_class)[0]


def simulate_job(job: Job, progress: Callable[[int], None] | None = None,
                 plant_class: type | None = None) -> tuple[list[dict], MonitoredPlant]:
    """:func:`run_batch`, also returning the plant (for plant classes that record more)."""
    scenario, plant, measurement, batch = build_batch(job, plant_class)
    runs = batch or 1
    done = [0]

    def tick(n: int) -> None:
        done[0] += n * runs
        progress(n * runs)

    with np.errstate(all="ignore"):
        try:
            simulate(scenario, job.spec.run_duration, batch, plant=plant, measurement=measurement,
                     progress=None if progress is None else tick, record=False)
        except AllDiverged:
            pass  # the remaining steps would change nothing
        except (OverflowError, ValueError, ZeroDivisionError):
            if batch is not None:
                raise
            plant.diverge_now()  # float arithmetic raises where arrays overflow to inf/nan
    if progress is not None and job.run_steps > done[0]:
        progress(job.run_steps - done[0])  # the last partial thousand steps (and any skipped)
    return [{"index": v.index, "seed": v.seed, "scheme": job.scheme, **r}
            for v, r in zip(job.variants, plant.results())], plant


def run_variant(spec: SweepSpec, variant: Variant, scheme: str) -> dict:
    """One variant alone, ``batch=None`` (float arithmetic): equals its batched result."""
    return run_batch(Job(scheme, spec, (variant,), single=True))[0]


def plan_jobs(spec: SweepSpec, variants: Sequence[Variant], schemes: Sequence[str] | None = None) -> list[Job]:
    """Batches of at most ``spec.batch_size`` runs per scheme and group, split evenly, largest first."""
    groups: dict[tuple, list[Variant]] = {}
    for v in variants:
        groups.setdefault(v.group, []).append(v)
    jobs = []
    for scheme in schemes or spec.schemes:
        for members in groups.values():
            n = len(members)
            pieces = math.ceil(n / spec.batch_size)
            for chunk in np.array_split(np.arange(n), pieces):
                jobs.append(Job(scheme, spec, tuple(members[i] for i in chunk)))
    return sorted(jobs, key=lambda j: -j.run_steps)


# ---------------------------------------------------------------- executors

_PROGRESS_QUEUE = None


def _init_worker(q) -> None:
    global _PROGRESS_QUEUE
    _PROGRESS_QUEUE = q


def _report(n: int) -> None:
    if _PROGRESS_QUEUE is not None:
        _PROGRESS_QUEUE.put(n)


def _run_in_worker(task: Callable, job: Job):
    return task(job, progress=_report)


def execute(jobs: Sequence[Job], *, executor: str = "process", workers: int = 2, scheduler: str | None = None,
            progress: Callable[[int], None] | None = None, task: Callable = run_batch) -> list:
    """``task(job, progress=...)`` for every job (default :func:`run_batch`); results in job order.

    ``progress(n)`` receives run-steps as they complete. ``task`` must be a
    module-level function (it is pickled to the workers).
    """
    if executor not in EXECUTORS:
        raise ConfigError("executor", f"unknown executor {executor!r}; allowed: {', '.join(EXECUTORS)}")
    if workers < 1:
        raise ConfigError("workers", f"must be >= 1, got {workers}")
    if executor == "serial":
        return [task(job, progress=progress) for job in jobs]
    if executor == "dask":
        return _execute_dask(jobs, workers, scheduler, progress, task)
    ctx = multiprocessing.get_context("spawn")
    q = ctx.Queue()

    def drain() -> None:
        while True:
            try:
                n = q.get_nowait()
            except queue_module.Empty:
                return
            if progress is not None:
                progress(n)

    results: list = [None] * len(jobs)
    with ProcessPoolExecutor(max_workers=min(workers, len(jobs)) or 1, mp_context=ctx, initializer=_init_worker,
                             initargs=(q,)) as pool:
        pending = {pool.submit(_run_in_worker, task, job): i for i, job in enumerate(jobs)}
        while pending:
            done, _ = wait(list(pending), timeout=0.25, return_when=FIRST_COMPLETED)
            drain()
            for fut in done:
                results[pending.pop(fut)] = fut.result()
    drain()
    return results


def _execute_dask(jobs, workers, scheduler, progress, task) -> list:
    from distributed import Client, LocalCluster, as_completed

    cluster = None
    if scheduler is None:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, host="127.0.0.1",
                               dashboard_address=None)
    try:
        with Client(cluster if cluster is not None else scheduler) as client:
            futures = [client.submit(task, job, pure=False) for job in jobs]
            index = {f.key: i for i, f in enumerate(futures)}
            for fut in as_completed(futures):
                if progress is not None:
                    progress(jobs[index[fut.key]].run_steps)
            return client.gather(futures)
    finally:
        if cluster is not None:
            cluster.close()
