"""Set-up of the compiled closed loop: everything that is not per-step arithmetic.

:class:`Program` turns a :class:`~quad_gpebo_control.params.Scenario` into the
float64 arrays :mod:`.core` steps: model rows, disturbance piece tables, the
observers' exact one-step maps (built by the readable observer classes
themselves, so the kernels step the very coefficients they compute), the
controller's gains and command-filter coefficients, the trajectory. Per-run
arrays (plant model, initial state, disturbance family and scales, pose
noise, latency) have one row per run; a single run is a batch of one.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from quad_gpebo_control.model import RigidBody, hover_speed
from quad_gpebo_control.numerics import clip
from quad_gpebo_control.profiles import Constant, Ramp, Sine, Step, parse_piece

from ..control.command_filter import CommandFilter
from ..control.cnftsm import SlidingModeLoop
from ..observers import OBSERVER_CODES, Eso, FiniteDifference, Gpebo, RestartingGpebo, make_observer
from . import core

__all__ = ["Program", "Runs", "body_array", "family_table", "runs_of_scenario"]

_TRAJECTORIES = {"helix": 0.0, "hover": 1.0, "step": 2.0, "figure_eight": 3.0}


def body_array(mass, gravity, ix, iy, iz, arm, k_t, k_c, c_t, c_m, tau_m=0.0) -> np.ndarray:
    """A model row (:data:`core.B_SIZE`) from its coefficients (floats; ``tau_m`` the motor time constant)."""
    out = np.zeros(core.B_SIZE)
    core.body_row(float(mass), float(gravity), float(ix), float(iy), float(iz), float(arm), float(k_t), float(k_c),
                  float(c_t), float(c_m), float(tau_m), out)
    return out


def body_of(model) -> np.ndarray:
    """Model row of a :class:`~quad_gpebo_control.params.ModelParams` (or a RigidBody of floats)."""
    if isinstance(model, RigidBody):
        b = model
        return body_array(b.mass, b.gravity, b.ix, b.iy, b.iz, b.arm_length, b.k_t, b.k_c, b.c_t, b.c_m,
                          b.motor_time_constant)
    ix, iy, iz = model.inertia
    return body_array(model.mass, model.gravity, ix, iy, iz, model.arm_length, model.k_t, model.k_c, model.c_t,
                      model.c_m, model.motor_time_constant)


def _piece_row(start: float, piece) -> list[float]:
    if isinstance(piece, Constant):
        return [start, 0.0, piece.value, 0.0, 0.0, 0.0]
    if isinstance(piece, Step):
        return [start, 1.0, piece.t0, piece.before, piece.after, 0.0]
    if isinstance(piece, Ramp):
        return [start, 2.0, piece.offset, piece.slope, 0.0, 0.0]
    if isinstance(piece, Sine):
        return [start, 3.0, piece.offset, piece.amplitude, piece.omega, piece.phase]
    raise TypeError(f"no kernel for disturbance piece {piece!r}")


def family_table(disturbances: Sequence) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Piece tables of several :class:`~quad_gpebo_control.params.DisturbanceParams` (families).

    Returns ``(tab, n, gain)``: ``tab`` (F, 2, P, 6) rows (start, kind, p0..p3)
    of F_d's and tau_d's pieces, ``n`` (F, 2) their counts, ``gain`` (F, 6).
    """
    rows = []
    for d in disturbances:
        rows.append([[_piece_row(float(s), parse_piece(p)) for s, p in zip(prof.starts, prof.pieces)]
                     for prof in (d.force, d.torque)])
    most = max(1, max(len(r) for fam in rows for r in fam))
    tab = np.zeros((len(rows), 2, most, 6))
    n = np.zeros((len(rows), 2), dtype=np.int64)
    gain = np.zeros((len(rows), 6))
    for f, (fam, d) in enumerate(zip(rows, disturbances)):
        for j, r in enumerate(fam):
            n[f, j] = len(r)
            if r:
                tab[f, j, :len(r)] = r
        gain[f] = [*d.force.gain, *d.torque.gain]
    return tab, n, gain


def disturbance_table(d) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Piece tables (one family) of a :class:`quad_sim.disturbances.ExternalDisturbance`."""
    rows = [[_piece_row(float(s), piece) for s, piece in zip(prof.starts, prof.pieces)] for prof in (d.force, d.torque)]
    most = max(1, max(len(r) for r in rows))
    tab = np.zeros((1, 2, most, 6))
    n = np.zeros((1, 2), dtype=np.int64)
    for j, r in enumerate(rows):
        n[0, j] = len(r)
        if r:
            tab[0, j, :len(r)] = r
    return tab, n, np.array([[*d.force_gain, *d.torque_gain]], dtype=float)


@dataclass
class Runs:
    """The per-run inputs of a batch (one row per run)."""

    body: np.ndarray  # (B, B_SIZE) true plant model
    initial_state: np.ndarray  # (B, 12)
    family: np.ndarray  # (B,) int: index into the family tables
    force_scale: np.ndarray  # (B,)
    torque_scale: np.ndarray  # (B,)
    fam_tab: np.ndarray
    fam_n: np.ndarray
    fam_gain: np.ndarray
    noise_std: np.ndarray  # (B, 6) pose noise std per channel
    latency: np.ndarray  # (B,) int [steps]

    @property
    def size(self) -> int:
        return len(self.initial_state)


def runs_of_scenario(scenario, batch: int = 1) -> Runs:
    """``batch`` identical runs of the scenario's plant."""
    p = scenario.plant
    tab, n, gain = family_table([p.disturbance])
    return Runs(body=np.tile(body_of(p.model), (batch, 1)),
                initial_state=np.tile(np.asarray(p.initial_state, dtype=float), (batch, 1)),
                family=np.zeros(batch, dtype=np.int64), force_scale=np.ones(batch), torque_scale=np.ones(batch),
                fam_tab=tab, fam_n=n, fam_gain=gain, noise_std=np.zeros((batch, 6)),
                latency=np.zeros(batch, dtype=np.int64))


@functools.lru_cache(maxsize=64)
def observer_arrays(params, drag: tuple) -> tuple[np.ndarray, ...]:
    """``(oc, m_chan, m_reg, reg_w, m_eso, m_cols)`` of an ObserverParams with nominal ``drag`` (6), shared, not to
    be changed.

    Memoised per process: the GPEBO's set-up (matrix exponentials in decimal
    arithmetic, :func:`~quad_gpebo_control.numerics.expm`) takes about a second.
    """
    return arrays_of_observer(make_observer(params, drag, 1.0 / params.control_rate))


def row_tables(*families: np.ndarray) -> tuple[np.ndarray, ...]:
    """Matrices (N, n, k) of each family by rows of nonzero terms, as :func:`.core.linear_step` steps them.

    Returns one coefficient table per family (N, n, k: each row's nonzero
    coefficients in column order, zeros after them) and ``m_cols`` (int,
    (families, N, most rows, most columns + 1): per row the count of nonzero
    coefficients, then their columns).
    """
    shape = (len(families), max(m.shape[0] for m in families), max(m.shape[1] for m in families),
             max(m.shape[2] for m in families) + 1)
    if shape[3] - 1 > core.LINEAR_STEP_TERMS:
        raise ValueError(f"a linear step of {shape[3] - 1} columns: core.linear_step sums at most "
                         f"{core.LINEAR_STEP_TERMS} terms a row")
    m_cols = np.zeros(shape, dtype=np.int64)
    tables = []
    for f, matrices in enumerate(families):
        table = np.zeros_like(matrices)
        for c in range(matrices.shape[0]):
            for i in range(matrices.shape[1]):
                cols = [j for j in range(matrices.shape[2]) if matrices[c, i, j] != 0.0]
                table[c, i, :len(cols)] = matrices[c, i, cols]
                m_cols[f, c, i, 0] = len(cols)
                m_cols[f, c, i, 1:1 + len(cols)] = cols
        tables.append(table)
    return (*tables, m_cols)


def arrays_of_observer(obs) -> tuple[np.ndarray, ...]:
    """``(oc, m_chan, m_reg, reg_w, m_eso, m_cols)`` of an observer object (``observers.make_observer``).

    The exact one-step maps are the observer classes' own set-up
    (:class:`~quad_gpebo_control.observers.Gpebo`, :class:`~quad_gpebo_control.observers.Eso`),
    so the kernels step the very coefficients they compute; run-time gains
    (``set_gains``) are read from the object too. ``m_chan`` (channels' steps,
    6 x 4 x 8), ``m_reg`` (regressors', 6 x 8 x 8) and ``m_eso`` (6 x 3 x 7)
    reach the kernels by rows of nonzero terms, their columns in ``m_cols``
    (:func:`row_tables`).
    """
    period = obs.period
    oc = np.zeros(core.O_SIZE)
    m_chan = np.zeros((6, 4, 8))
    m_reg = np.zeros((6, 8, 8))
    reg_w = np.zeros((6, 3))
    m_eso = np.zeros((6, 3, 7))
    oc[core.O_PERIOD] = period
    if isinstance(obs, (Gpebo, RestartingGpebo)):
        oc[core.O_KIND] = OBSERVER_CODES["gpebo"]
        g = obs.params
        if isinstance(obs, RestartingGpebo):
            oc[core.O_RESTARTING] = 1.0
            oc[core.O_RESTART_SAMPLES] = obs.restart_samples
            oc[core.O_HANDOVER_SAMPLES] = obs.handover_samples
            gp = obs.slots[0]
        else:
            gp = obs
        oc[core.O_LAM], oc[core.O_H], oc[core.O_SUBSTEPS], oc[core.O_RHO] = g.lam, gp.h, gp.substeps, gp.rho
        oc[core.O_RPHI:core.O_RC1 + 1] = gp.r_weights
        oc[core.O_NREG] = len(gp._unique)
        oc[core.O_GAMMA:core.O_GAMMA + 6] = gp.gamma
        for j, reg in enumerate(gp._unique):
            m_reg[j] = reg._advance.matrix
            reg_w[j] = reg.weights
        for i in range(6):
            m_chan[i] = gp.steps[i].matrix
            oc[core.O_REG_OF + i] = next(j for j, reg in enumerate(gp._unique) if reg is gp.regressors[i])
    elif isinstance(obs, Eso):
        oc[core.O_KIND] = OBSERVER_CODES["eso"]
        for i in range(6):
            m_eso[i] = obs.steps[i].matrix
    elif isinstance(obs, FiniteDifference):
        oc[core.O_KIND] = OBSERVER_CODES["none"]
    else:
        raise TypeError(f"no kernel for observer {obs!r}")
    m_chan, m_reg, m_eso, m_cols = row_tables(m_chan, m_reg, m_eso)
    return oc, m_chan, m_reg, reg_w, m_eso, m_cols


def controller_arrays(params) -> tuple[np.ndarray, np.ndarray]:
    """``(cc, tc)``: CNFTSM gains, guards and command-filter coefficients; the trajectory."""
    cc = np.zeros(core.C_SIZE)
    h = 1.0 / params.control_rate
    for offset, loop in ((0, SlidingModeLoop(params.position, params.boundary_layer, params.smoothing, h)),
                         (3, SlidingModeLoop(params.attitude, params.boundary_layer, params.smoothing, h))):
        for name, field in ((core.C_ALPHA, "alpha"), (core.C_BETA, "beta"), (core.C_K1, "k1"), (core.C_K2, "k2"),
                            (core.C_MN, "mn_gain"), (core.C_QP, "qp_gain"), (core.C_EMN, "e_mn"),
                            (core.C_EMN1, "e_mn1"), (core.C_EPQ, "e_pq"), (core.C_E2PQ, "e_2pq")):
            cc[name + offset:name + offset + 3] = getattr(loop, field)
        cc[core.C_D] = loop.d
        cc[core.C_SWIDTH + offset:core.C_SWIDTH + offset + 3] = loop.smooth_width
        cc[core.C_SMOOTH], cc[core.C_PERIOD] = loop.smooth_kind[0], loop.period[0]
    cc[core.C_FLOOR] = params.thrust_floor
    cc[core.C_LIMITED] = 1.0 if params.actuator.mode == "limited" else 0.0
    cc[core.C_WMAX2] = params.actuator.rotor_speed_max ** 2
    cc[core.C_WMIN2] = params.actuator.rotor_speed_min ** 2
    cc[core.C_FILT:core.C_FILT + 11] = command_filter_coefficients(params)
    p = params.trajectory
    tc = np.zeros(core.T_SIZE)
    tc[core.T_KIND] = _TRAJECTORIES[p.kind]
    tc[core.T_R], tc[core.T_W], tc[core.T_CLIMB] = p.radius, p.angular_rate, p.climb_rate
    tc[core.T_YAWA], tc[core.T_YAWW] = p.yaw_amplitude, p.yaw_rate
    tc[core.T_CENTER:core.T_CENTER + 3] = p.center
    tc[core.T_STEP_TIME] = p.step_time
    tc[core.T_STEP:core.T_STEP + 3] = p.step
    return cc, tc


def command_filter_coefficients(params) -> list[float]:
    """``(p00, p01, p10, p11, a0, a1, b0, b1, w_n^2, 2 zeta w_n, start)`` of the controller's command filter.

    ``s_k = Phi s_{k-1} + Gamma0 c_{k-1} + Gamma1 c_k`` (``a = Gamma0``, ``b = Gamma1``),
    read from the :class:`~quad_gpebo_control.control.command_filter.CommandFilter` itself;
    a filter that steps with the current command only (``gamma``) has ``Gamma0 = 0``.
    ``start``: 1 to start at the measured attitude, 0 at the first command.
    """
    cf = params.command_filter
    kwargs = {k: getattr(cf, k) for k in ("start", "scheme") if hasattr(cf, k)}
    f = CommandFilter(cf.natural_frequency, cf.damping, 1.0 / params.control_rate, **kwargs)
    (p00, p01), (p10, p11) = f.phi
    if hasattr(f, "gamma0"):
        (a0, a1), (b0, b1) = f.gamma0, f.gamma1
    else:
        (a0, a1), (b0, b1) = (0.0, 0.0), f.gamma
    start = 1.0 if getattr(f, "start", "command") == "attitude" else 0.0
    return [p00, p01, p10, p11, a0, a1, b0, b1, f.wn ** 2, 2.0 * f.zeta * f.wn, start]


def initial_rotor_speeds(body: np.ndarray, lo: np.ndarray) -> float:
    """The plant's rotor speed at t = 0 of a model row: instant rotors 0 (nothing has been commanded); motors
    (``B_TAU > 0``) the hover speed, clipped to ``[0, w_max]`` in limited mode (:class:`quad_sim.plant.Plant`)."""
    if body[core.B_TAU] == 0.0:
        return 0.0
    hover = hover_speed(float(body[core.B_MASS]), float(body[core.B_G]), float(body[core.B_CT]))
    return clip(hover, 0.0, float(lo[core.L_WMAX])) if lo[core.L_PLANT_LIMITED] != 0.0 else hover


class Program:
    """A scenario's closed loop, compiled: observer, controller and plant set-up for :mod:`.core`.

    Parameters
    ----------
    scenario : Scenario
    roundtrip : bool
        Every conversion the nodes make (default): the observer reads the
        attitude through the quaternion round trip (yaw unwrapped), the
        controller the observer's odometry (pose round trip again, velocity
        through the body twist and back). ``False``: the core alone.
    """

    def __init__(self, scenario, roundtrip: bool = True):
        self.scenario = scenario
        p = scenario.plant
        self.rate = float(p.control_rate)
        lo = np.zeros(core.L_SIZE)
        lo[core.L_RATE], lo[core.L_PERIOD], lo[core.L_SUBSTEPS] = self.rate, 1.0 / self.rate, p.integration_substeps
        lo[core.L_PLANT_LIMITED] = 1.0 if p.actuator.mode == "limited" else 0.0
        lo[core.L_WMAX] = p.actuator.rotor_speed_max
        lo[core.L_ROUNDTRIP] = 1.0 if roundtrip else 0.0
        lo[core.L_ROTOR_SOURCE] = core.ROTOR_SOURCE_CODES[scenario.observer.rotor_speeds]
        self.lo = lo
        self.obs_body = body_of(scenario.observer.model)
        self.ctl_body = body_of(scenario.controller.model)
        nominal = RigidBody.from_params(scenario.observer.model)
        self.oc, self.m_chan, self.m_reg, self.reg_w, self.m_eso, self.m_cols = observer_arrays(scenario.observer,
                                                                                    tuple(nominal.drag))
        self.cc, self.tc = controller_arrays(scenario.controller)

    def steps(self, duration: float | None = None) -> int:
        d = self.scenario.plant.duration if duration is None else duration
        return int(round(d * self.rate))

    def new_state(self, runs: Runs) -> np.ndarray:
        state = np.zeros((runs.size, core.STATE_SIZE))
        state[:, core.ST_X:core.ST_X + 12] = runs.initial_state
        for b, row in enumerate(runs.body):
            state[b, core.ST_ROTORS:core.ST_ROTORS + 4] = initial_rotor_speeds(row, self.lo)
        return state

    def reference_position(self, t: float) -> np.ndarray:
        ref = np.zeros(12)
        core.trajectory(self.tc, float(t), ref, 0)
        return ref[:3].copy()

    def run(self, runs: Runs, state: np.ndarray, k0: int, k1: int, *, metrics: np.ndarray | None = None,
            lo: np.ndarray | None = None, rec: np.ndarray | None = None, rec_omega: np.ndarray | None = None,
            quanta: np.ndarray | None = None, noise: np.ndarray | None = None, hist: np.ndarray | None = None,
            parallel: bool = False) -> None:
        """Step every run from ``k0`` to ``k1`` (state, metrics, records updated in place)."""
        b = runs.size
        lo = self.lo if lo is None else lo
        kernel = core.run_parallel if parallel and b > 1 else core.run_serial
        kernel(k0, k1, lo, runs.body, runs.family, runs.force_scale, runs.torque_scale, runs.fam_tab, runs.fam_n,
               runs.fam_gain, self.oc, self.m_chan, self.m_reg, self.reg_w, self.m_eso, self.m_cols, self.obs_body,
               self.cc, self.tc, self.ctl_body, state, np.zeros(6) if quanta is None else quanta, runs.noise_std,
               runs.latency, np.zeros((b, 0, 6)) if noise is None else noise, k0,
               np.zeros((b, 1, 6)) if hist is None else hist,
               np.zeros((b, core.M_SIZE)) if metrics is None else metrics,
               np.zeros((0, b, core.REC_SIZE)) if rec is None else rec,
               np.zeros((0, b, 4)) if rec_omega is None else rec_omega)

