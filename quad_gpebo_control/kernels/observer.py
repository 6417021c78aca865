"""Observer kernels: ARGPEBO (DREM regressors, LRE and update law of :mod:`quad_gpebo_control.observers.gpebo`),
its restarting wrapper, the ESO and the finite difference, and the observer node's stage."""

from __future__ import annotations

import math

from numba import njit

from ..observers.gpebo import adaptation_rate, drem_step, lre_update
from ..observers.restarting import smootherstep
from . import support  # noqa: F401  (libm bound, the core's equations registered: before any kernel)
from .layout import (
    ESO, G_ETA, G_LAST, G_NU, G_PR, G_R, G_REG, G_S, G_SIZE, G_Y, GPEBO, O_GAMMA, O_H, O_HANDOVER_SAMPLES, O_KIND,
    O_LAM, O_NREG, O_PERIOD, O_RC0, O_RC1, O_REG_OF, O_RESTART_SAMPLES, O_RESTARTING, O_RHO, O_RPHI, O_SUBSTEPS,
    B_CT, B_G, B_MASS, B_TAU, ST_HAS_MODELLED, ST_MODELLED, R_FRESH, R_K, R_NEXT, R_READY, R_RESTARTS, R_SERVING,
    R_SLOTS, R_WEIGHT, REG_SIZE, ST_OBS, ST_OMEGA, ST_STARTED,
    ST_TRIG, ST_YPREV, W_NEW, W_OLD_ETA, W_RESET, W_TR, W_V, W_Z)
from .support import inlined_into_the_loop, linear_step, LS_CHAN, LS_ESO, LS_REG
from .plant import attitude_trig, channel_inputs, mixer
from ..model import hover_speed, motor_decay, motor_step

__all__ = [
    'gpebo_output', 'gpebo_reset', 'regressor_step', 'gpebo_update', 'restarting_reset', 'restarting_update',
    'eso_reset', 'eso_update', 'fd_reset', 'fd_update', 'observer_stage', 'adaptation_rates', 'rotor_input']


# ---------------------------------------------------------------- observers

@njit(cache=True, error_model="numpy", inline="always")
def gpebo_output(oc, st, base, est, eo):
    """``xi = eta_hat / (1 - w_c)``; ``x2_hat = chi xi_1 + Ichi xi_2 + eps``, ``eta_2_hat = xi_2`` into
    ``est[eo:eo+12]``."""
    rho = oc[O_RHO]
    for i in range(6):
        reg = base + G_REG + REG_SIZE * int(oc[O_REG_OF + i])
        nu = st[base + G_NU + i]
        w = 1.0 - rho if nu > 1.0 - rho else nu
        gain = 1.0 / (1.0 - w)
        xi1 = gain * st[base + G_ETA + 2 * i]
        xi2 = gain * st[base + G_ETA + 2 * i + 1]
        est[eo + i] = st[reg] * xi1 + st[reg + 1] * xi2 + st[base + G_S + 4 * i]
        est[eo + 6 + i] = xi2


@njit(cache=True, error_model="numpy")
def gpebo_reset(oc, st, base, y, est, eo):
    """The paper's initial conditions at the first sample ``y`` (6); the output into ``est[eo:eo+12]``."""
    for j in range(int(oc[O_NREG])):
        reg = base + G_REG + REG_SIZE * j
        st[reg] = 1.0
        for m in range(1, REG_SIZE):
            st[reg + m] = 0.0
    lam = oc[O_LAM]
    zero = 0.0 * y[0]
    for i in range(6):
        s = base + G_S + 4 * i
        st[s], st[s + 1], st[s + 2], st[s + 3] = zero, lam * y[i], zero, zero
        for m in range(2):
            st[base + G_R + 2 * i + m] = zero
            st[base + G_PR + 2 * i + m] = zero
            st[base + G_ETA + 2 * i + m] = zero
        st[base + G_NU + i] = 1.0
        st[base + G_Y + i] = y[i]
    gpebo_output(oc, st, base, est, eo)
    for m in range(12):
        st[base + G_LAST + m] = est[eo + m]


@njit(cache=True, error_model="numpy", inline="always")
def regressor_step(m_reg, m_cols, j, reg_w, st, reg, ws):
    """One (sub)step of DREM regressor ``j`` at ``st[reg:]``: ``z <- e^{M h} z``, ``delta`` filtered,
    ``Delta = det(delta)``."""
    for m in range(8):
        ws[W_Z + m] = st[reg + m]
    linear_step(m_reg, m_cols, LS_REG, j, ws, W_Z, st, reg)
    kappa_f = (st[reg + 4], st[reg + 5], st[reg + 6], st[reg + 7])
    weights = (reg_w[j, 0], reg_w[j, 1], reg_w[j, 2])
    delta, products, det = drem_step(kappa_f, (st[reg + 8], st[reg + 9], st[reg + 10]),
                                     (st[reg + 11], st[reg + 12], st[reg + 13]), weights)
    st[reg + 8], st[reg + 9], st[reg + 10] = delta
    st[reg + 11], st[reg + 12], st[reg + 13] = products
    st[reg + 14] = det


@njit(cache=True, error_model="numpy", inline=inlined_into_the_loop)
def gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, base, y, b0, b1, est, eo, ws):
    """One sample of the six-channel ARGPEBO (:class:`~quad_gpebo_control.observers.gpebo.Gpebo`).

    ``b0``, ``b1``: the channel inputs (6-tuples) at the previous and current
    sample; the estimate into ``est[eo:eo+12]``; ``ws``: the work vector.
    """
    n = int(oc[O_SUBSTEPS])
    h = oc[O_H]
    for m in range(12):
        ws[W_OLD_ETA + m] = st[base + G_ETA + m]
    weights = (oc[O_RPHI], oc[O_RC0], oc[O_RC1])
    for sub in range(n):
        w0, w1 = sub / n, (sub + 1) / n
        for j in range(int(oc[O_NREG])):
            regressor_step(m_reg, m_cols, j, reg_w, st, base + G_REG + REG_SIZE * j, ws)
        for i in range(6):
            y0, y1, bb0, bb1 = st[base + G_Y + i], y[i], b0[i], b1[i]
            s = base + G_S + 4 * i
            for m in range(4):
                ws[W_V + m] = st[s + m]
            ws[W_V + 4] = bb0 + (bb1 - bb0) * w0
            ws[W_V + 5] = y0 + (y1 - y0) * w0
            ws[W_V + 6] = bb0 + (bb1 - bb0) * w1
            ws[W_V + 7] = y0 + (y1 - y0) * w1
            linear_step(m_chan, m_cols, LS_CHAN, i, ws, W_V, st, s)
            reg = base + G_REG + REG_SIZE * int(oc[O_REG_OF + i])
            r, pr, e, nu = base + G_R + 2 * i, base + G_PR + 2 * i, base + G_ETA + 2 * i, base + G_NU + i
            r_new, pr_new, eta_new, st[nu] = lre_update(
                (st[reg + 4], st[reg + 5], st[reg + 6], st[reg + 7]), (st[s + 2], st[s + 3]), (st[r], st[r + 1]),
                (st[pr], st[pr + 1]), (st[reg + 8], st[reg + 9], st[reg + 10]), st[reg + 14], (st[e], st[e + 1]),
                st[nu], oc[O_GAMMA + i], h, weights)
            st[r], st[r + 1] = r_new
            st[pr], st[pr + 1] = pr_new
            st[e], st[e + 1] = eta_new
    for i in range(6):
        st[base + G_Y + i] = y[i]
    gpebo_output(oc, st, base, est, eo)
    ok = True
    for m in range(12):
        if not math.isfinite(est[eo + m]):
            ok = False
    if not ok:
        # overflow guard: skip the non-finite updates of eta_hat, hold the outputs at the last finite ones
        for m in range(12):
            if not math.isfinite(st[base + G_ETA + m]):
                st[base + G_ETA + m] = ws[W_OLD_ETA + m]
        gpebo_output(oc, st, base, est, eo)
        for m in range(12):
            if not math.isfinite(est[eo + m]):
                est[eo + m] = st[base + G_LAST + m]
    for m in range(12):
        st[base + G_LAST + m] = est[eo + m]


@njit(cache=True, error_model="numpy")
def _slot(oc, index):
    return ST_OBS + R_SLOTS + G_SIZE * index


@njit(cache=True, error_model="numpy")
def restarting_reset(oc, st, y, est):
    """Slot 0 starts from ``y``; slot 1 waits for the first restart (:mod:`~.observers.restarting`)."""
    r = ST_OBS
    st[r + R_K], st[r + R_SERVING], st[r + R_FRESH], st[r + R_READY] = 0.0, 0.0, -1.0, -1.0
    st[r + R_NEXT], st[r + R_RESTARTS], st[r + R_WEIGHT] = oc[O_RESTART_SAMPLES], 0.0, 0.0
    gpebo_reset(oc, st, _slot(oc, 0), y, est, 0)


@njit(cache=True, error_model="numpy")
def restarting_update(oc, m_chan, m_reg, m_cols, reg_w, st, y, b0, b1, est, ws):
    """Two staggered GPEBOs, periodic restarts, smootherstep hand-over."""
    r = ST_OBS
    st[r + R_K] += 1.0
    k = st[r + R_K]
    serving = int(st[r + R_SERVING])
    gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, _slot(oc, serving), y, b0, b1, est, 0, ws)
    fresh = int(st[r + R_FRESH])
    if fresh < 0:
        if k >= st[r + R_NEXT]:
            fresh = 1 - serving
            st[r + R_FRESH] = fresh
            gpebo_reset(oc, st, _slot(oc, fresh), y, ws, W_RESET)
            st[r + R_READY] = -1.0
            st[r + R_RESTARTS] += 1.0
            while st[r + R_NEXT] <= k:  # skipped if a hand-over overran a grid time
                st[r + R_NEXT] += oc[O_RESTART_SAMPLES]
        return
    gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, _slot(oc, fresh), y, b0, b1, ws, W_NEW, ws)
    if st[r + R_READY] < 0.0:
        nu_max = st[_slot(oc, fresh) + G_NU]
        for i in range(1, 6):
            nu_max = max(nu_max, st[_slot(oc, fresh) + G_NU + i])
        if nu_max >= 1.0 - oc[O_RHO]:
            return  # before its finite time: not an estimate yet
        st[r + R_READY] = k
    handover = oc[O_HANDOVER_SAMPLES]
    s = 1.0 if handover == 0.0 else (k - st[r + R_READY]) / handover
    weight = smootherstep(s)
    st[r + R_WEIGHT] = weight
    if s >= 1.0:
        st[r + R_SERVING], st[r + R_FRESH], st[r + R_READY], st[r + R_WEIGHT] = fresh, -1.0, -1.0, 0.0
        for m in range(12):
            est[m] = ws[W_NEW + m]
        return
    for m in range(12):
        est[m] = est[m] + weight * (ws[W_NEW + m] - est[m])


@njit(cache=True, error_model="numpy")
def eso_reset(st, y, est):
    """``x1_hat = y``, ``x2_hat = x3_hat = 0``."""
    zero = 0.0 * y[0]
    for i in range(6):
        z = ST_OBS + 3 * i
        st[z], st[z + 1], st[z + 2] = y[i], zero, zero
        st[ST_OBS + 18 + i] = y[i]
        est[i], est[6 + i] = zero, zero


@njit(cache=True, error_model="numpy")
def eso_update(m_eso, m_cols, st, y, b0, b1, est, ws):
    """Linear ESO per channel, stepped exactly for inputs ``[b, x1]`` linear over the step."""
    for i in range(6):
        z = ST_OBS + 3 * i
        ws[W_V], ws[W_V + 1], ws[W_V + 2] = st[z], st[z + 1], st[z + 2]
        ws[W_V + 3], ws[W_V + 4], ws[W_V + 5], ws[W_V + 6] = b0[i], st[ST_OBS + 18 + i], b1[i], y[i]
        linear_step(m_eso, m_cols, LS_ESO, i, ws, W_V, st, z)
        st[ST_OBS + 18 + i] = y[i]
        est[i], est[6 + i] = st[z + 1], st[z + 2]


@njit(cache=True, error_model="numpy")
def fd_reset(st, y, est):
    for i in range(6):
        st[ST_OBS + i] = y[i]
        est[i] = 0.0 * y[i]
        est[6 + i] = 0.0 * y[i]


@njit(cache=True, error_model="numpy")
def fd_update(oc, st, y, est):
    """``x2_hat = (y_k - y_{k-1}) / h``, ``eta_2_hat = 0``."""
    for i in range(6):
        est[i] = (y[i] - st[ST_OBS + i]) / oc[O_PERIOD]
        est[6 + i] = 0.0 * y[i]
        st[ST_OBS + i] = y[i]


@njit(cache=True, error_model="numpy")
def rotor_input(source, obs_body, period, st, command, measured):
    """The rotor speeds the observer's model is fed over the next period, into ``st[ST_OMEGA:]`` (4).

    ``source`` (``observer.rotor_speeds``, :data:`ROTOR_SOURCE_CODES`): 0 ``command`` (the command held,
    instant rotors: the paper); 1 ``modelled``: the command through the motor model of the observer's nominal
    ``tau_m`` (``obs_body[B_TAU]``), ``w_k = motor_step(w_{k-1}, command, exp(-period / tau_m))`` from the nominal
    hover speed, the command itself when ``tau_m = 0``; 2 ``measured``: what the rotors report (``measured``,
    4). Called once a period with the command just sent (the loop, :mod:`.stages` with the previous pose's
    command): what the observer then uses for the interval up to the next pose.
    """
    if source == 2.0:
        for i in range(4):
            st[ST_OMEGA + i] = measured[i]
        return
    tau = obs_body[B_TAU]
    if source == 0.0 or tau == 0.0:
        for i in range(4):
            st[ST_OMEGA + i] = command[i]
        return
    if st[ST_HAS_MODELLED] == 0.0:
        hover = hover_speed(obs_body[B_MASS], obs_body[B_G], obs_body[B_CT])
        for i in range(4):
            st[ST_MODELLED + i] = hover
        st[ST_HAS_MODELLED] = 1.0
    decay = motor_decay(period, tau)
    for i in range(4):
        st[ST_MODELLED + i] = motor_step(st[ST_MODELLED + i], command[i], decay)
        st[ST_OMEGA + i] = st[ST_MODELLED + i]


@njit(cache=True, error_model="numpy", inline="always")
def observer_stage(oc, m_chan, m_reg, reg_w, m_eso, m_cols, obs_body, st, y, est, ws):
    """The observer node's step: reset at the first pose, else update with the held rotor speeds.

    ``est`` (12) receives ``x2_hat`` (6) and ``eta_2_hat`` (6). The channel inputs
    ``b0``, ``b1`` use the observer's nominal model at the previous and current
    attitude with the rotor speeds ``st[ST_OMEGA:]`` held in between.
    ``ws``: the work vector (:data:`W_SIZE`).
    """
    kind = oc[O_KIND]
    attitude_trig(y[3], y[4], y[5], ws, W_TR)
    if st[ST_STARTED] == 0.0:
        if kind == GPEBO:
            if oc[O_RESTARTING] != 0.0:
                restarting_reset(oc, st, y, est)
            else:
                gpebo_reset(oc, st, ST_OBS + R_SLOTS, y, est, 0)
        elif kind == ESO:
            eso_reset(st, y, est)
        else:
            fd_reset(st, y, est)
        st[ST_STARTED] = 1.0
    else:
        u = mixer(st[ST_OMEGA], st[ST_OMEGA + 1], st[ST_OMEGA + 2], st[ST_OMEGA + 3], obs_body)
        b0 = channel_inputs(obs_body, u, st, ST_TRIG)  # the previous pose's attitude
        b1 = channel_inputs(obs_body, u, ws, W_TR)
        if kind == GPEBO:
            if oc[O_RESTARTING] != 0.0:
                restarting_update(oc, m_chan, m_reg, m_cols, reg_w, st, y, b0, b1, est, ws)
            else:
                gpebo_update(oc, m_chan, m_reg, m_cols, reg_w, st, ST_OBS + R_SLOTS, y, b0, b1, est, 0, ws)
        elif kind == ESO:
            eso_update(m_eso, m_cols, st, y, b0, b1, est, ws)
        else:
            fd_update(oc, st, y, est)
    for i in range(6):
        st[ST_YPREV + i] = y[i]
        st[ST_TRIG + i] = ws[W_TR + i]


@njit(cache=True, error_model="numpy")
def adaptation_rates(oc, st, out):
    """``gamma_i Delta_i^2`` [1/s] of the serving ARGPEBO instance into ``out[:6]``
    (:func:`quad_gpebo_control.observers.gpebo.adaptation_rate`; the health counter's input); 0 for the
    other observer kinds. Returns the smallest of the six (NaN if one is NaN)."""
    if oc[O_KIND] != GPEBO:
        for i in range(6):
            out[i] = 0.0
        return 0.0
    base = ST_OBS + R_SLOTS
    if oc[O_RESTARTING] != 0.0:
        base = _slot(oc, int(st[ST_OBS + R_SERVING]))
    lowest = math.inf
    for i in range(6):
        reg = base + G_REG + REG_SIZE * int(oc[O_REG_OF + i])
        out[i] = adaptation_rate(oc[O_GAMMA + i], st[reg + 14])
        if not out[i] >= lowest:
            lowest = out[i]
    return lowest
