"""The compiled closed loop: :func:`run_one` and the batch kernels, and (``core.NAME``) every kernel and layout.

The kernels live by concern: :mod:`.layout` (array offsets), :mod:`.support` (numba helpers, the linear
step), :mod:`.plant`, :mod:`.controller`, :mod:`.observer`; this module holds the loop and re-exports them all.

Each function is plain Python syntax compiled by numba (``@njit(cache=True)``,
no ``fastmath``: every operation is the IEEE operation Python performs, in the
same order, and ``math.sin`` etc. call the same scalar libm as Python's
``math`` module; ``error_model="numpy"``: a division by zero gives the IEEE
inf/NaN instead of raising, so a run that overflows carries non-finite values,
is detected and stopped, and cannot abort a batch). The equations themselves are not written here: each is
one function of the core module that derives it (mixer, rigid-body accelerations, channel inputs, the CNFTSM
law, desired attitude, allocation, the adaptation step, smootherstep, the quaternion round trip, body twist,
unwrap), compiled through :mod:`.equations`; the kernels lay them out over the state rows and loops of the
modules they mirror:

* plant: :mod:`quad_gpebo_control.model` (model, mixer), :mod:`quad_sim.plant`
  (RK4, input held), :mod:`quad_gpebo_control.profiles` (piece tables);
* observers: :mod:`quad_gpebo_control.observers.gpebo` (ARGPEBO),
  :mod:`~quad_gpebo_control.observers.restarting`,
  :mod:`~quad_gpebo_control.observers.eso`,
  :mod:`~quad_gpebo_control.observers.finite_difference`;
* controller: :mod:`quad_gpebo_control.control.cnftsm` (CNFTSM),
  :mod:`~quad_gpebo_control.control.command_filter`, :mod:`~quad_gpebo_control.control.allocation`;
* :mod:`quad_gpebo_control.control.trajectories`, the Monte Carlo metric accumulators
  and divergence checks (:mod:`quad_sim.montecarlo.runner`).

Set-up (matrix exponentials, coefficient tables, parsing) stays in Python
(:mod:`.program`) and reaches the kernels as float64 arrays. State lives in
one float64 row per run (layout: the ``ST_*`` offsets of :mod:`.layout`), so a run can be
stepped in pieces (progress, noise drawn in chunks) and a single run is a
batch of one: :func:`run_serial` and :func:`run_parallel` (``prange`` over
runs) both call :func:`run_one` for every run, so run i of a batch is the
single run bit for bit. The loop's arrays are :func:`borrowed` (no atomic
reference counts per step) and the large per-step stages
(:func:`observer_stage`, :func:`gpebo_update`, :func:`plant_step`) are inlined
into it (about 14 % of a Monte Carlo step; :func:`gpebo_update` into the loop
only, :func:`inlined_into_the_loop`, as each inlined copy costs compile time).

Numerical guards kept (documented where they are derived):

* allocation: ``sign(w^2) sqrt(|w^2|)`` (signed), ``w^2`` clipped to
  ``[0, w_max^2]`` before the square root (limited);
* CNFTSM: errors, estimates and the reference acceleration clipped to ``+-SIGNAL_LIMIT``; ``u_z + g``
  floored at ``thrust_floor``; the arcsin argument clipped to [-1, 1];
  non-finite estimates refused per channel (backward difference, no
  compensation);
* ARGPEBO: ``g/Delta -> gamma Delta h`` for ``|Delta| < 1e-150``, ``g = 1`` when
  ``gamma Delta^2 h`` overflows, no adaptation for a non-finite ``Delta``; a
  non-finite ``eta_hat`` update is skipped and a non-finite output replaced by
  the last finite one;
* odd/odd powers ``sign(v)|v|^r`` (0 at v = 0), even powers ``|v|^r``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..frames import nearest_turn
from . import support  # noqa: F401  (libm bound, the core's equations registered: before any kernel)
from .layout import (
    L_ATT_LIMIT, L_K_LATE, L_MONITOR, L_PERIOD, L_PLANT_LIMITED, L_POS_LIMIT2, L_RATE, L_ROTOR_SOURCE, L_ROUNDTRIP,
    L_SUBSTEPS, L_WMAX, M_AB, M_ALIVE, M_N_LATE, M_PEAK, M_REASON, M_REF, M_SQ, M_SQ_LATE, M_T_DIVERGED,
    ST_CPSI_PREV, ST_HAS_CPSI, ST_HAS_PSI, ST_PSI_PREV, ST_ROTORS, ST_TRIG, ST_X, W_REF, W_SIZE)
from .support import borrowed
from .plant import (
    body_twist, core_velocity, lumped_disturbance, measure, plant_step, profile_table, quaternion_round_trip,
    scaled_values)
from .controller import control_law, trajectory
from .observer import observer_stage, rotor_input
# every kernel and layout name, as core.NAME (program, stages, tests)
from .layout import *  # noqa: E402,F401,F403
from .support import *  # noqa: E402,F401,F403
from .plant import *  # noqa: E402,F401,F403
from .controller import *  # noqa: E402,F401,F403
from .observer import *  # noqa: E402,F401,F403


# ---------------------------------------------------------------- the closed loop

@njit(cache=True, error_model="numpy")
def reference_table(tc, rate, k0, k1, reft):
    """``reft[k - k0] = trajectory(k / rate)`` for ``k = k0 .. k1`` (the same for every run of a batch)."""
    for k in range(k0, k1 + 1):
        trajectory(tc, k / rate, reft[k - k0], 0)


@njit(cache=True, error_model="numpy")
def run_one(b, k0, k1, lo, plant_body, family, fscale, tscale, fam_gain, oc, m_chan, m_reg, reg_w,
            m_eso, m_cols, obs_body, cc, tc, ctl_body, st, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
            rec_omega, reft, prof):
    """Steps ``k0 .. k1-1`` of run ``b`` (one control period each, ``t_k = k / rate``):

    1. the pose ``y_k`` is measured: the plant's pose, optionally ``latency`` steps
       old, plus noise, rounded; with ``L_ROUNDTRIP`` every conversion the nodes
       make: the observer reads the attitude through the quaternion round trip
       (yaw unwrapped), the controller reads the observer's odometry (pose round
       trip again, velocity through the body twist and back, its own unwrap);
    2. the observer updates with ``y_k`` and the rotor speeds since ``t_{k-1}`` (``observer.rotor_speeds``,
       ``lo[L_ROTOR_SOURCE]``: the command, the observer's motor model of it, or the plant's rotors at ``t_k``:
       :func:`rotor_input`);
    3. the controller computes rotor speeds;
    4. the metric accumulators and (after the step) the divergence checks of a
       monitored run; the plant holds the speeds over ``[t_k, t_{k+1}]``.

    ``reft`` (k1 - k0 + 1, 12): the reference at ``t_k`` for ``k = k0 .. k1``
    (:func:`reference_table`, computed once for the whole batch); ``prof`` (F, k1 - k0, 2 substeps + 1, 2):
    the disturbance profiles at the plant's RK4 stage times (:func:`profile_table`, once for the batch).
    ``rec`` (N, B, 56) receives, if it has rows, per step (layout :data:`REC_FIELDS`):
    state (12), true lumped disturbance (6), x2_hat (6), eta_2_hat (6),
    reference (6), its rate (6), U (4), rotor speeds (4), surfaces (6);
    ``rec_omega`` (N, B, 4), if it has rows, the rotor speeds.
    A monitored run that diverges stops (its row keeps its last good state).
    """
    ws = np.zeros(W_SIZE)
    pws = np.zeros((6, 12))
    y = np.empty(6)
    est = np.empty(12)
    out = np.zeros((5, 6))
    eta_true = np.empty(6)
    rt = np.empty(3)
    omega = np.empty(4)
    xsave = np.empty(12)
    yc = np.empty(6)
    twist = np.empty(6)
    est_c = np.empty(12)
    run_steps(b, k0, k1, lo, plant_body, family, fscale, tscale, fam_gain, oc, m_chan, m_reg, reg_w,
              m_eso, m_cols, obs_body, cc, tc, ctl_body, st, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
              rec_omega, reft, prof, ws, pws, y, est, out, eta_true, rt, omega, xsave, yc, twist, est_c)


@njit(cache=True, error_model="numpy")
def run_steps(b, k0, k1, lo, plant_body, family, fscale, tscale, fam_gain, oc, m_chan, m_reg, reg_w,
              m_eso, m_cols, obs_body, cc, tc, ctl_body, st, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
              rec_omega, reft, prof, ws, pws, y, est, out, eta_true, rt, omega, xsave, yc, twist, est_c):
    """:func:`run_one`'s loop, on :func:`borrowed` views of every array (``run_one`` holds them; scratch: ``ws``
    (:data:`W_SIZE`), ``pws`` (6, 12), ``out`` (5, 6), vectors ``y`` (6), ``est`` (12), ``eta_true`` (6),
    ``rt`` (3), ``omega`` (4), ``xsave`` (12), ``yc`` (6), ``twist`` (6), ``est_c`` (12))."""
    lo, plant_body, fam_gain = borrowed(lo), borrowed(plant_body), borrowed(fam_gain)
    oc, m_chan, m_reg, reg_w, m_eso = borrowed(oc), borrowed(m_chan), borrowed(m_reg), borrowed(reg_w), \
        borrowed(m_eso)
    m_cols = borrowed(m_cols)
    obs_body, cc, tc, ctl_body, st = borrowed(obs_body), borrowed(cc), borrowed(tc), borrowed(ctl_body), borrowed(st)
    quanta, std, noise, hist, metrics = borrowed(quanta), borrowed(std), borrowed(noise), borrowed(hist), \
        borrowed(metrics)
    rec, rec_omega, reft, prof = borrowed(rec), borrowed(rec_omega), borrowed(reft), borrowed(prof)
    ws, pws, y, est, out, eta_true = borrowed(ws), borrowed(pws), borrowed(y), borrowed(est), borrowed(out), \
        borrowed(eta_true)
    rt, omega, xsave, yc, twist, est_c = borrowed(rt), borrowed(omega), borrowed(xsave), borrowed(yc), \
        borrowed(twist), borrowed(est_c)
    rate, period, substeps = lo[L_RATE], lo[L_PERIOD], int(lo[L_SUBSTEPS])
    x = st[ST_X:ST_X + 12]
    rotors = st[ST_ROTORS:ST_ROTORS + 4]
    source = lo[L_ROTOR_SOURCE]
    monitor = lo[L_MONITOR] != 0.0
    nrec = rec.shape[0]
    nrec_omega = rec_omega.shape[0]
    for k in range(k0, k1):
        if monitor and metrics[M_ALIVE] == 0.0:
            return
        t = k / rate
        # 1. measurement
        measure(lo, x, k, latency, std, noise, k - noise_k0, quanta, hist, y)
        nodes = lo[L_ROUNDTRIP] != 0.0
        if nodes:  # the observer node reads the pose message: quaternion round trip, yaw unwrapped
            quaternion_round_trip(y[3], y[4], y[5], rt)
            y[3], y[4] = rt[0], rt[1]
            y[5] = nearest_turn(rt[2], st[ST_PSI_PREV]) if st[ST_HAS_PSI] != 0.0 else rt[2]
            st[ST_PSI_PREV], st[ST_HAS_PSI] = y[5], 1.0
        # 2. observer, 3. controller (the reference at t_k from the batch's table)
        observer_stage(oc, m_chan, m_reg, reg_w, m_eso, m_cols, obs_body, st, y, est, ws)
        for i in range(12):
            ws[W_REF + i] = reft[k - k0, i]
        if nodes:  # the controller node reads the odometry: pose round trip, body twist back to Euler rates
            quaternion_round_trip(y[3], y[4], y[5], rt)
            for i in range(3):
                yc[i] = y[i]
                yc[3 + i] = rt[i]
            body_twist(st, ST_TRIG, est, twist)  # the trig of y, from the observer stage
            core_velocity(yc, twist, est_c)
            for i in range(6, 12):
                est_c[i] = est[i]
            yc[5] = nearest_turn(rt[2], st[ST_CPSI_PREV]) if st[ST_HAS_CPSI] != 0.0 else rt[2]
            control_law(cc, ctl_body, st, t, yc, est_c, out, ws)
            st[ST_CPSI_PREV], st[ST_HAS_CPSI] = yc[5], 1.0
        else:
            control_law(cc, ctl_body, st, t, y, est, out, ws)
        for i in range(4):
            omega[i] = out[0, i]
        if nrec:
            r = rec[k, b]
            for i in range(12):
                r[i] = x[i]
            now = prof[family, k - k0, 0]  # the profiles at t_k
            ext = scaled_values(fam_gain, family, fscale, tscale, now[0], now[1])
            lumped_disturbance(plant_body, x, ext, eta_true)
            for i in range(6):
                r[12 + i] = eta_true[i]
                r[18 + i] = est[i]
                r[24 + i] = est[6 + i]
                r[30 + i] = out[2, i]
                r[36 + i] = out[3, i]
                r[50 + i] = out[4, i]
            for i in range(4):
                r[42 + i] = out[1, i]
                r[46 + i] = omega[i]
        if nrec_omega:
            for i in range(4):
                rec_omega[k, b, i] = omega[i]
        # 4. metrics of this step (before the plant moves)
        if monitor:
            late = k >= lo[L_K_LATE]
            for i in range(3):
                e = x[i] - metrics[M_REF + i]
                e2 = e * e
                metrics[M_SQ + i] = metrics[M_SQ + i] + e2
                metrics[M_AB + i] = metrics[M_AB + i] + abs(e)
                if late:
                    metrics[M_SQ_LATE + i] = metrics[M_SQ_LATE + i] + e2
                    metrics[M_PEAK + i] = max(metrics[M_PEAK + i], abs(e))
            if late:
                metrics[M_N_LATE] += 1.0
            for i in range(12):
                xsave[i] = x[i]
        plant_step(plant_body, x, rotors, omega, period, substeps, lo[L_PLANT_LIMITED] != 0.0, lo[L_WMAX], prof,
                   k - k0, fam_gain, family, fscale, tscale, pws)
        rotor_input(source, obs_body, period, st, omega, rotors)  # what the observer uses up to t_{k+1}
        if monitor:
            t1 = (k + 1) / rate
            total = 0.0
            for i in range(12):
                total = total + x[i]
            reason = 0.0
            if not math.isfinite(total):
                reason = 1.0
            elif not (abs(x[3]) <= lo[L_ATT_LIMIT] and abs(x[4]) <= lo[L_ATT_LIMIT]):
                reason = 2.0
            else:  # p_d(t_{k+1}), the table's next row
                d0, d1, d2 = x[0] - reft[k + 1 - k0, 0], x[1] - reft[k + 1 - k0, 1], x[2] - reft[k + 1 - k0, 2]
                if not d0 * d0 + d1 * d1 + d2 * d2 <= lo[L_POS_LIMIT2]:
                    reason = 3.0
            if reason != 0.0:
                metrics[M_ALIVE], metrics[M_REASON], metrics[M_T_DIVERGED] = 0.0, reason, t1
                for i in range(12):
                    x[i] = xsave[i]  # frozen at the last good state
                return
            for i in range(3):
                metrics[M_REF + i] = reft[k + 1 - k0, i]


def _batch_kernel(parallel: bool):
    """The batch kernel: :func:`run_one` for every run (rows of the per-run arrays); ``parallel``: runs spread
    over numba's threads (``prange``), else one after the other (``prange`` is ``range`` then).

    One body compiled twice, :func:`run_serial` and :func:`run_parallel` (each its own name, so their cache
    entries stay apart).
    """

    def run(k0, k1, lo, plant_body, family, fscale, tscale, fam_tab, fam_n, fam_gain, oc, m_chan, m_reg, reg_w,
            m_eso, m_cols, obs_body, cc, tc, ctl_body, state, quanta, std, latency, noise, noise_k0, hist, metrics, rec,
            rec_omega):
        reft = np.empty((k1 - k0 + 1, 12))
        reference_table(tc, lo[L_RATE], k0, k1, reft)
        substeps = int(lo[L_SUBSTEPS])
        prof = np.empty((fam_tab.shape[0], k1 - k0, 2 * substeps + 1, 2))
        profile_table(fam_tab, fam_n, lo[L_PERIOD], substeps, k0, k1, prof)
        for b in prange(state.shape[0]):
            run_one(b, k0, k1, lo, plant_body[b], family[b], fscale[b], tscale[b], fam_gain, oc,
                    m_chan, m_reg, reg_w, m_eso, m_cols, obs_body, cc, tc, ctl_body, state[b], quanta, std[b],
                    latency[b], noise[b], noise_k0, hist[b], metrics[b], rec, rec_omega, reft, prof)

    run.__name__ = run.__qualname__ = "run_parallel" if parallel else "run_serial"
    run.__doc__ = (":func:`run_one` for every run, runs spread over numba's threads (``prange``)." if parallel
                   else ":func:`run_one` for every run (rows of the per-run arrays), one after the other.")
    return njit(cache=True, error_model="numpy", parallel=parallel)(run)


run_serial = _batch_kernel(False)
run_parallel = _batch_kernel(True)
