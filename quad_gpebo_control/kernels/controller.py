"""Controller kernels: the reference trajectory, the CNFTSM law per channel
(:func:`quad_gpebo_control.control.cnftsm.channel_law`), the command filter and the allocation."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..control.allocation import rotor_speeds
from ..control.cnftsm import channel_law, desired_attitude
from ..control.command_filter import filter_acceleration, filter_step
from . import support  # noqa: F401  (libm bound, the core's equations registered: before any kernel)
from .layout import (
    B_CM, B_CT, B_DRAG, B_G, B_IX, B_L, B_MASS, C_ALPHA, C_BETA, C_D, C_E2PQ, C_EMN, C_EMN1, C_EPQ, C_FILT, C_FLOOR,
    C_K1, C_K2, C_LIMITED, C_MN, C_WMIN2, C_PERIOD, C_QP, C_SMOOTH, C_SWIDTH, C_WMAX2, ST_CPREV, ST_FILT, ST_FILT_ON,
    ST_HAS_LAST, ST_LAST_T, ST_LAST_Y,
    T_CENTER, T_CLIMB, T_KIND, T_R, T_STEP, T_STEP_TIME, T_W, T_YAWA, T_YAWW, W_ATT, W_ETA, W_REF, W_UPOS, W_X2)

__all__ = ['trajectory', 'smc_law', 'command_filter_step', 'allocate', 'controller_step', 'control_law']


# ---------------------------------------------------------------- trajectories

@njit(cache=True, error_model="numpy")
def _sine(amplitude, rate, t, phase, out, o):
    """``A sin(w t + phase)`` and its first two derivatives into out[o], out[o + 3], out[o + 6]."""
    arg = rate * t + phase
    s, c = math.sin(arg), math.cos(arg)
    out[o] = amplitude * s
    out[o + 3] = amplitude * rate * c
    out[o + 6] = -amplitude * rate * rate * s


@njit(cache=True, error_model="numpy")
def trajectory(tc, t, ref, o):
    """Reference at ``t`` into ``ref[o:o+12]``, row-major (4, 3): rows position, velocity, acceleration and
    (yaw, yaw rate, yaw acceleration) (:mod:`quad_gpebo_control.control.trajectories`)."""
    kind = tc[T_KIND]
    cx, cy, cz = tc[T_CENTER], tc[T_CENTER + 1], tc[T_CENTER + 2]
    if kind == 1.0 or kind == 2.0:  # hover, step: the centre (+ step from step_time on), yaw 0
        on = 1.0 if (kind == 2.0 and t >= tc[T_STEP_TIME]) else 0.0
        for i in range(3):
            off = on * tc[T_STEP + i] if kind == 2.0 else 0.0
            ref[o + i] = tc[T_CENTER + i] + off
            ref[o + 3 + i] = 0.0
            ref[o + 6 + i] = 0.0
            ref[o + 9 + i] = 0.0
        return
    if kind == 0.0:  # helix
        _sine(tc[T_R], tc[T_W], t, np.pi / 2, ref, o)
        _sine(tc[T_R], tc[T_W], t, 0.0, ref, o + 1)
        ref[o + 2], ref[o + 5], ref[o + 8] = tc[T_CLIMB] * t, tc[T_CLIMB], 0.0
    else:  # figure eight
        _sine(tc[T_R], tc[T_W], t, 0.0, ref, o)
        _sine(tc[T_R] / 2, 2 * tc[T_W], t, 0.0, ref, o + 1)
        ref[o + 2], ref[o + 5], ref[o + 8] = 0.0, 0.0, 0.0
    ref[o] = cx + ref[o]
    ref[o + 1] = cy + ref[o + 1]
    ref[o + 2] = cz + ref[o + 2]
    arg = tc[T_YAWW] * t + 0.0
    s, c = math.sin(arg), math.cos(arg)
    a, w = tc[T_YAWA], tc[T_YAWW]
    ref[o + 9], ref[o + 10], ref[o + 11] = a * s, a * w * c, -a * w * w * s


# ---------------------------------------------------------------- controller

@njit(cache=True, error_model="numpy")
def smc_law(cc, i, e, edot, ref_acc, drag, x2_hat, eta_hat):
    """Required channel input ``b`` and surface ``S`` of channel i (0..5):
    :func:`quad_gpebo_control.control.cnftsm.channel_law` with the gains ``cc[C_ALPHA + 6 j + i]``, j in
    :data:`~quad_gpebo_control.control.cnftsm.GAIN_FIELDS` order."""
    gains = (cc[C_ALPHA + i], cc[C_BETA + i], cc[C_K1 + i], cc[C_K2 + i], cc[C_MN + i], cc[C_QP + i],
             cc[C_EMN + i], cc[C_EMN1 + i], cc[C_EPQ + i], cc[C_E2PQ + i], cc[C_SMOOTH], cc[C_SWIDTH + i], cc[C_PERIOD])
    return channel_law(e, edot, ref_acc, drag, x2_hat, eta_hat, gains, cc[C_D])


@njit(cache=True, error_model="numpy", inline="always")
def command_filter_step(cc, st, c_phi, c_theta, phi, theta, out, o):
    """Second-order command filter on ``phi_c``, ``theta_c`` (coefficients computed in Python set-up).

    ``fc = cc[C_FILT:C_FILT+11]`` = (p00, p01, p10, p11, a0, a1, b0, b1, w_n^2, 2 zeta w_n, start):
    the linear map ``s_k = Phi s_{k-1} + Gamma0 c_{k-1} + Gamma1 c_k`` of
    :mod:`~quad_gpebo_control.control.command_filter` with ``s = [v, r]``. The first
    call starts at the measured attitude ``phi``, ``theta`` (start = 1) or at the
    command, rate 0. ``out[o:o+6]`` (row-major 3 x 2): values, rates, accelerations
    ``w_n^2 (c - v) - 2 zeta w_n r`` of phi_d, theta_d.
    """
    f = C_FILT
    if st[ST_FILT_ON] == 0.0:
        attitude = cc[f + 10] != 0.0
        v0 = phi if attitude else c_phi
        v1 = theta if attitude else c_theta
        st[ST_FILT], st[ST_FILT + 1] = v0 + 0.0 * c_phi, 0.0 * c_phi
        st[ST_FILT + 2], st[ST_FILT + 3] = v1 + 0.0 * c_theta, 0.0 * c_theta
        st[ST_FILT_ON] = 1.0
    else:
        coefficients = (cc[f], cc[f + 1], cc[f + 2], cc[f + 3], cc[f + 4], cc[f + 5], cc[f + 6], cc[f + 7])
        for j in range(2):
            c = c_phi if j == 0 else c_theta
            st[ST_FILT + 2 * j], st[ST_FILT + 2 * j + 1] = filter_step(st[ST_FILT + 2 * j], st[ST_FILT + 2 * j + 1],
                                                                      st[ST_CPREV + j], c, coefficients)
    st[ST_CPREV], st[ST_CPREV + 1] = c_phi, c_theta
    for j in range(2):
        c = c_phi if j == 0 else c_theta
        v, r = st[ST_FILT + 2 * j], st[ST_FILT + 2 * j + 1]
        out[o + j], out[o + 2 + j] = v, r
        out[o + 4 + j] = filter_acceleration(v, r, c, cc[f + 8], cc[f + 9])


@njit(cache=True, error_model="numpy", inline="always")
def allocate(cc, body, out):
    """Rotor speeds ``out[0, :4]`` for U ``out[1, :4]``
    (:func:`quad_gpebo_control.control.allocation.rotor_speeds`: signed, or saturation-aware in
    ``[w_min, w_max]``)."""
    w = rotor_speeds(out[1, 0], out[1, 1], out[1, 2], out[1, 3], body[B_L], body[B_CT], body[B_CM],
                     cc[C_LIMITED] != 0.0, cc[C_WMIN2], cc[C_WMAX2])
    for i in range(4):
        out[0, i] = w[i]


@njit(cache=True, error_model="numpy")
def controller_step(cc, tc, ctl_body, st, t, y, est, out, ws):
    """CNFTSM at time ``t`` for pose ``y`` (6), estimate ``est`` (12) (:class:`~..control.cnftsm.Cnftsm`).

    ``out`` (5, 6): rotor speeds (4), U (4), reference (6), reference rate (6), surfaces (6);
    ``ws``: the work vector (:data:`W_SIZE`). The reference is :func:`trajectory` at ``t``.
    """
    trajectory(tc, t, ws, W_REF)
    control_law(cc, ctl_body, st, t, y, est, out, ws)


@njit(cache=True, error_model="numpy")
def control_law(cc, ctl_body, st, t, y, est, out, ws):
    """:func:`controller_step` with the reference at ``t`` already in ``ws[W_REF:W_REF+12]``."""
    ref = W_REF  # ws[ref + 3 row + column]: rows position, velocity, acceleration, yaw triple
    x2, eta = W_X2, W_ETA
    for i in range(6):
        ws[x2 + i], ws[eta + i] = est[i], est[6 + i]
    ok = True
    for m in range(12):
        if not math.isfinite(est[m]):
            ok = False
    if not ok:  # refuse non-finite estimates per channel: backward difference, no compensation
        dt = t - st[ST_LAST_T] if st[ST_HAS_LAST] != 0.0 else 0.0
        for i in range(6):
            diff = (y[i] - st[ST_LAST_Y + i]) / dt if dt > 0.0 else 0.0 * y[i]
            if not math.isfinite(ws[x2 + i]):
                ws[x2 + i] = diff
            if not math.isfinite(ws[eta + i]):
                ws[eta + i] = 0.0
    st[ST_HAS_LAST], st[ST_LAST_T] = 1.0, t
    for i in range(6):
        st[ST_LAST_Y + i] = y[i]
    a = B_DRAG  # ctl_body[a + i]: A_i
    for i in range(3):
        b, s = smc_law(cc, i, y[i] - ws[ref + i], ws[x2 + i] - ws[ref + 3 + i], ws[ref + 6 + i], ctl_body[a + i],
                       ws[x2 + i], ws[eta + i])
        ws[W_UPOS + i] = b
        out[4, i] = s
    # desired thrust and attitude (guards: thrust floor, clipped arcsin argument)
    norm, phi_c, theta_c = desired_attitude(ws[W_UPOS], ws[W_UPOS + 1], ws[W_UPOS + 2], y[5], ctl_body[B_G],
                                            cc[C_FLOOR])
    att = W_ATT
    command_filter_step(cc, st, phi_c, theta_c, y[3], y[4], ws, att)
    out[1, 0] = ctl_body[B_MASS] * norm
    for i in range(3):
        c = 3 + i
        if i < 2:
            d, dr, da = ws[att + i], ws[att + 2 + i], ws[att + 4 + i]
        else:
            d, dr, da = ws[ref + 9], ws[ref + 10], ws[ref + 11]
        b, s = smc_law(cc, c, y[c] - d, ws[x2 + c] - dr, da, ctl_body[a + c], ws[x2 + c], ws[eta + c])
        out[1, 1 + i] = ctl_body[B_IX + i] * b
        out[4, c] = s
        out[2, c], out[3, c] = d, dr
    for i in range(3):
        out[2, i], out[3, i] = ws[ref + i], ws[ref + 3 + i]
    allocate(cc, ctl_body, out)


