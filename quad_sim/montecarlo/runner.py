"""Batches of randomised runs: build them, step them together in the compiled kernel, reduce on the fly.

A :class:`Job` is one scheme on one group of variants (equal control rate and
actuator mode, since those change the controller itself). Everything else
that varies per run is a row of the kernel's per-run arrays
(:class:`~quad_gpebo_control.kernels.program.Runs`):

* the plant's model (perturbed coefficients), its initial state and its
  disturbance (per-run profile family and amplitude); the controller and
  observer keep the scenario's nominal model;
* the pose the observer and controller see: latency of k steps, white noise,
  quantisation (``y = q round((p(t_{k-L}) + sigma n_k) / q)`` per channel,
  ``p(t_j)`` held at ``p(t_0)`` for ``j < 0``, ``n_k`` standard normal from the
  run's own stream (:func:`~.sampling.noise_generator`, drawn in chunks of
  1000 steps x 6 channels), ``q`` the quantum, no rounding where ``q = 0``).
  Each stage is on when the sweep enables it for any run. Then, as in
  :func:`~quad_sim.offline.simulation.simulate`, every conversion the nodes
  make (quaternion round trips, body twist), so a run is what the nodes would fly.

The kernel (:func:`quad_gpebo_control.kernels.core.run_one`) accumulates
ISE/IAE/RMSE/peak while stepping (no time series are kept) and checks every
run for divergence after every step: a non-finite state, ``|phi|`` or
``|theta|`` beyond ``divergence.attitude``, or ``|p - p_d|`` beyond
``divergence.position_error``. A diverged run stops at its last good state;
its metrics are reported as NaN with the reason and the time.

A batch is a loop over runs inside the kernel, each run stepped by the same
code as a run alone: :func:`run_variant` (one variant) gives the batched
numbers bit for bit.

Executors (:func:`execute`): ``serial`` (this process), ``process`` (a
``ProcessPoolExecutor`` of ``workers`` local processes, progress reported
through a queue) and ``dask`` (a ``distributed`` scheduler at an address,
or a loopback ``LocalCluster`` of ``workers`` processes when none is given).
"""

from __future__ import annotations

import math
import multiprocessing
import queue as queue_module
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import dataclass
from collections.abc import Callable, Sequence

import dataclasses
import numpy as np

from quad_gpebo_control.blas import single_threaded_blas
from quad_gpebo_control.errors import ConfigError
from ..offline.experiment import scenario_for
from quad_gpebo_control.kernels import core
from quad_gpebo_control.kernels.program import Program, Runs, body_array, family_table
from ..offline.metrics import AXES
from quad_gpebo_control.params import DisturbanceParams, Scenario
from .sampling import Variant, noise_generator
from .spec import SweepSpec

__all__ = ["Job", "Batch", "build_batch", "run_batch", "run_batch_smooth", "SMOOTH_BATCH", "run_variant",
            "simulate_job", "execute", "plan_jobs",
           "group_scenario", "measure", "REASONS", "BATCH_EXECUTORS"]

REASONS = {0: "", 1: "non-finite state", 2: "attitude limit", 3: "position error limit"}
BATCH_EXECUTORS = ("serial", "process", "dask")
CHUNK = 1000  # steps per kernel call (and per noise draw)
TAIL_BATCH = 32  # runs: the smallest batch plan_jobs makes to balance the workers' last batches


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


def _families(spec: SweepSpec, scenario: Scenario, names: Sequence[str]) -> list[DisturbanceParams]:
    out = []
    for name in names:
        pair = spec.disturbance.family(name)
        out.append(scenario.plant.disturbance if pair is None else DisturbanceParams(force=pair[0], torque=pair[1]))
    return out


def first_late_step(settle: float, rate: float) -> int:
    """First sample with ``t_k >= settle``, as :func:`~quad_sim.offline.metrics.tracking_metrics` selects it."""
    k = max(0, math.floor(settle * rate) - 2)
    while k / rate < settle - 1e-12:
        k += 1
    return k


@dataclass
class Batch:
    """A job made ready for the kernel: program, per-run rows, state, metric rows, measurement set-up."""

    scenario: Scenario
    program: Program
    runs: Runs
    lo: np.ndarray
    state: np.ndarray
    metrics: np.ndarray
    quanta: np.ndarray
    hist: np.ndarray
    generators: list
    steps: int
    _noise: np.ndarray | None = None

    def noise(self, k0: int) -> np.ndarray:
        """The runs' standard normal draws for steps ``k0 .. k0 + CHUNK``: (B, CHUNK, 6), or (B, 0, 6).

        Drawn in place into one buffer (the same numbers as ``standard_normal((CHUNK, 6))`` per run, by
        :func:`~quad_gpebo_control.kernels.core.standard_normal_into`); the buffer is reused by the next call.
        """
        if not self.generators:
            return np.zeros((self.runs.size, 0, 6))
        if self._noise is None:
            self._noise = np.empty((self.runs.size, CHUNK, 6))
        for g, row in zip(self.generators, self._noise):
            core.standard_normal_into(g, row)
        return self._noise


def build_batch(job: Job) -> Batch:
    """The job's scenario, compiled program and per-run arrays."""
    spec, variants = job.spec, job.variants
    if job.single and len(variants) != 1:
        raise ValueError("a single job holds exactly one variant")
    scenario = job.scenario
    p = scenario.plant
    nominal = p.model
    b = len(variants)
    body = np.array([body_array(v.mass, nominal.gravity, v.inertia[0], v.inertia[1], v.inertia[2],
                                nominal.arm_length, v.k_t, v.k_c, v.c_t, v.c_m, nominal.motor_time_constant)
                     for v in variants])
    names = [n for n in spec.disturbance.profiles if any(v.profile == n for v in variants)]
    tab, n, gain = family_table(_families(spec, scenario, names))
    m = spec.measurement
    std = np.array([[v.position_noise] * 3 + [v.attitude_noise] * 3 for v in variants], dtype=float)
    latency = np.array([v.latency for v in variants], dtype=np.int64)
    runs = Runs(body=body, initial_state=np.array([[p.initial_state[i] + v.offset[i] for i in range(12)]
                                                   for v in variants], dtype=float),
                family=np.array([names.index(v.profile) for v in variants], dtype=np.int64),
                force_scale=np.array([v.force_scale for v in variants], dtype=float),
                torque_scale=np.array([v.torque_scale for v in variants], dtype=float),
                fam_tab=tab, fam_n=n, fam_gain=gain, noise_std=std, latency=latency)
    program = Program(scenario)
    lo = program.lo.copy()
    active = m.active
    lo[core.L_DELAYED] = 1.0 if active and m.delayed else 0.0
    lo[core.L_NOISY] = 1.0 if active and m.noisy else 0.0
    lo[core.L_QUANTISED] = 1.0 if active and m.quantised else 0.0
    lo[core.L_MONITOR] = 1.0
    lo[core.L_K_LATE] = first_late_step(spec.settle, program.rate)
    lo[core.L_ATT_LIMIT] = spec.divergence.attitude_rad
    lo[core.L_POS_LIMIT2] = spec.divergence.position_error ** 2
    metrics = np.zeros((b, core.M_SIZE))
    metrics[:, core.M_ALIVE] = 1.0
    metrics[:, core.M_T_DIVERGED] = math.nan
    metrics[:, core.M_REF:core.M_REF + 3] = program.reference_position(0.0)
    quanta = np.array([m.position_quantum] * 3 + [m.attitude_quantum] * 3, dtype=float)
    hist = np.zeros((b, int(latency.max()) + 1, 6))
    generators = [noise_generator(v.seed) for v in variants] if lo[core.L_NOISY] else []
    return Batch(scenario, program, runs, lo, program.new_state(runs), metrics, quanta, hist, generators,
                 job.steps)


def results_of(batch: Batch) -> list[dict]:
    """Per run: ``diverged``, ``reason``, ``t_diverged`` and the metrics (NaN if diverged)."""
    h = 1.0 / batch.program.rate
    out = []
    for row in batch.metrics:
        alive = bool(row[core.M_ALIVE])
        nan = {a: math.nan for a in AXES}
        if alive:
            late = row[core.M_N_LATE]
            metrics = {
                "ISE": {a: float(row[core.M_SQ + j]) * h for j, a in enumerate(AXES)},
                "IAE": {a: float(row[core.M_AB + j]) * h for j, a in enumerate(AXES)},
                "RMSE": {a: math.sqrt(row[core.M_SQ_LATE + j] / late) if late else math.nan
                         for j, a in enumerate(AXES)},
                "peak": {a: float(row[core.M_PEAK + j]) if late else math.nan for j, a in enumerate(AXES)},
            }
        else:
            metrics = {"ISE": nan, "IAE": dict(nan), "RMSE": dict(nan), "peak": dict(nan)}
        out.append({"diverged": not alive, "reason": REASONS[int(row[core.M_REASON])],
                    "t_diverged": float(row[core.M_T_DIVERGED]), **metrics})
    return out


def run_batch(job: Job, progress: Callable[[int], None] | None = None) -> list[dict]:
    """Step the job's runs (in the kernel); one result dict per variant, in order.

    Each result: ``index``, ``seed``, ``scheme``, ``diverged``, ``reason``,
    ``t_diverged`` [s] and ``ISE``, ``IAE``, ``RMSE``, ``peak`` per axis.
    ``progress(n)`` receives run-steps (steps x runs).
    """
    return simulate_job(job, progress)[0]


def simulate_job(job: Job, progress: Callable[[int], None] | None = None, *, record_omega: bool = False,
                 parallel: bool = False) -> tuple[list[dict], np.ndarray | None]:
    """:func:`run_batch`, also returning the commanded rotor speeds (N, B, 4) if ``record_omega``.

    Whatever process runs it (this one, a pool worker, a Dask worker) gets one BLAS thread first
    (:func:`~quad_gpebo_control.blas.single_threaded_blas`: idle OpenBLAS threads spun on the other
    worker's core, 2.5 % of a worker's CPU samples).
    """
    single_threaded_blas()
    batch = build_batch(job)
    b = batch.runs.size
    omega = np.zeros((batch.steps if record_omega else 0, b, 4))
    with np.errstate(all="ignore"):
        for k0 in range(0, batch.steps, CHUNK):
            k1 = min(batch.steps, k0 + CHUNK)
            batch.program.run(batch.runs, batch.state, k0, k1, metrics=batch.metrics, lo=batch.lo,
                              rec_omega=omega, quanta=batch.quanta, noise=batch.noise(k0), hist=batch.hist,
                              parallel=parallel)
            if progress is not None:
                progress((k1 - k0) * b)
    return [{"index": v.index, "seed": v.seed, "scheme": job.scheme, **r}
            for v, r in zip(job.variants, results_of(batch))], (omega if record_omega else None)


SMOOTH_BATCH = 64  # runs: the largest batch of a sweep with smoothness (its rotor speeds are kept: 1.6 MB a 50 s run)


def run_batch_smooth(job: Job, progress: Callable[[int], None] | None = None) -> list[dict]:
    """:func:`run_batch`, each result also with ``smoothness`` of its commanded rotor speeds.

    :func:`~quad_sim.offline.metrics.smoothness_metrics` after ``spec.settle``, U1..U4 through the
    mixer of the scenario's nominal model; NaN for a diverged run.
    """
    from ..offline.metrics import smoothness_metrics
    from quad_gpebo_control.model import RigidBody

    results, omega = simulate_job(job, progress, record_omega=True)
    body = RigidBody.from_params(job.scenario.plant.model)
    t = np.arange(job.steps) / job.variants[0].control_rate
    for i, r in enumerate(results):
        w = omega[:, i] if not r["diverged"] else np.full_like(omega[:, i], np.nan)
        r["smoothness"] = smoothness_metrics(t, w, body, settle=job.spec.settle)
    return results


def run_variant(spec: SweepSpec, variant: Variant, scheme: str) -> dict:
    """One variant alone (a batch of one): equals its batched result bit for bit."""
    return run_batch(Job(scheme, spec, (variant,), single=True))[0]


def measure(job: Job, poses: np.ndarray) -> np.ndarray:
    """The poses the observer and controller of each run see, for true poses ``poses`` (N, B, 6).

    The kernel's measurement stage alone (latency, noise, quantisation), for tests and inspection.
    """
    batch = build_batch(job)
    out = np.empty_like(poses)
    for k0 in range(0, len(poses), CHUNK):
        noise = batch.noise(k0)
        for k in range(k0, min(len(poses), k0 + CHUNK)):
            for i in range(batch.runs.size):
                core.measure(batch.lo, poses[k, i], k, batch.runs.latency[i], batch.runs.noise_std[i],
                             noise[i] if len(noise[i]) else np.zeros((1, 6)), k - k0 if len(noise[i]) else 0,
                             batch.quanta, batch.hist[i], out[k, i])
    return out


def plan_jobs(spec: SweepSpec, variants: Sequence[Variant], schemes: Sequence[str] | None = None, *,
              workers: int = 1) -> list[Job]:
    """Batches of at most ``spec.batch_size`` runs per scheme and group, split evenly, largest first.

    With ``workers`` > 1 the last batches get smaller, so that the workers finish
    together instead of one idling through the other's last batch (guided
    self-scheduling): no batch holds more than ``1 / (2 workers)`` of the runs not yet
    planned, nor fewer than :data:`TAIL_BATCH` (10,000 runs on 2 workers: 17 batches
    of 500, then 375, 282, ..., 38, three of 32 and the last 15). Which runs share a batch
    changes no result: each run is the same bit for bit in any batch.
    """
    groups: dict[tuple, list[Variant]] = {}
    for v in variants:
        groups.setdefault(v.group, []).append(v)
    pieces = [(scheme, members) for scheme in schemes or spec.schemes for members in groups.values()]
    unplanned = sum(len(members) for _, members in pieces)
    jobs = []
    for scheme, members in pieces:
        i, n = 0, len(members)
        while i < n:
            rest = n - i
            size = math.ceil(rest / math.ceil(rest / spec.batch_size))  # the even split of the rest
            if workers > 1:
                size = min(size, max(TAIL_BATCH, math.ceil(unplanned / (2 * workers))))
            jobs.append(Job(scheme, spec, tuple(members[i:i + size])))
            i, unplanned = i + size, unplanned - size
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
    if executor not in BATCH_EXECUTORS:
        raise ConfigError("executor", f"unknown executor {executor!r}; allowed: {', '.join(BATCH_EXECUTORS)}")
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
    pool = ProcessPoolExecutor(max_workers=min(workers, len(jobs)) or 1, mp_context=ctx, initializer=_init_worker,
                               initargs=(q,))
    try:
        pending = {pool.submit(_run_in_worker, task, job): i for i, job in enumerate(jobs)}
        while pending:
            done, _ = wait(list(pending), timeout=0.25, return_when=FIRST_COMPLETED)
            drain()
            for fut in done:
                results[pending.pop(fut)] = fut.result()
    except KeyboardInterrupt:  # SIGINT / SIGTERM (cli.main): no new batch; the running ones end with their workers
        pool.shutdown(wait=False, cancel_futures=True)
        for worker in multiprocessing.active_children():
            worker.terminate()
        for worker in multiprocessing.active_children():
            worker.join(5.0)
        done_runs = sum(len(r) for r in results if r is not None)
        raise KeyboardInterrupt(f"sweep: {sum(r is not None for r in results)} of {len(jobs)} batches done "
                                f"({done_runs} runs); their results are not written") from None
    except BaseException:
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown()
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
