"""The continuous loop's right-hand side: the core's equations on packed arrays, at one RK4 stage.

Plant derivative (the true model, motors included), the observers' ODEs, the command filter and the
CNFTSM law evaluated at a stage time, for :func:`quad_sim.offline.continuous.simulate_continuous`
(whose docstring lists the ODE's states). Every equation is the core module's own function, compiled
through :mod:`quad_gpebo_control.kernels.equations`; nothing here restates one.
"""

from __future__ import annotations


import numpy as np
from numba import njit


from quad_gpebo_control.kernels import numba_cache  # noqa: F401  (before the kernels below: the shared cache)
from quad_gpebo_control.control.allocation import rotor_speeds
from quad_gpebo_control.control.cnftsm import channel_law, desired_attitude
from quad_gpebo_control.control.command_filter import filter_acceleration
from quad_gpebo_control.frames import attitude_trig
from quad_gpebo_control.kernels import equations  # noqa: F401  (the core's equations, compiled: before the kernels below compile)
from quad_gpebo_control.kernels.libm import bind_math
from quad_gpebo_control.model import (accelerations, channel_inputs, coupling_coefficients, drag_coefficients,
                                      motor_rate, rotor_mix)
from quad_gpebo_control.numerics import clip
from quad_gpebo_control.observers import OBSERVER_CODES

bind_math()  # glibc's pow, atan2, asin without their wrappers, the same values (kernels/libm.py)

bind_math()  # glibc's pow, atan2, asin without their wrappers, the same values (kernels/libm.py)

_GPEBO, _ESO = OBSERVER_CODES["gpebo"], OBSERVER_CODES["eso"]  # (the third, "none": the dirty derivative)
_NSTATE = {OBSERVER_CODES["none"]: 1, _ESO: 3, _GPEBO: 17}  # observer ODE states per channel
_SOURCES = {"command": 0.0, "modelled": 1.0, "measured": 2.0}  # observer.rotor_speeds


# ------------------------------------------------------------------ the core's equations, on packed arrays

@njit(cache=True)
def _law(g, i, e, edot, ref_acc, drag, x2_hat, eta_hat, d):
    """Channel input b and surface S (:func:`~quad_gpebo_control.control.cnftsm.channel_law`); ``g`` (13, 3):
    the gains, rows in :data:`~quad_gpebo_control.control.cnftsm.GAIN_FIELDS` order."""
    gains = (g[0, i], g[1, i], g[2, i], g[3, i], g[4, i], g[5, i], g[6, i], g[7, i], g[8, i], g[9, i], g[10, i],
             g[11, i], g[12, i])
    return channel_law(e, edot, ref_acc, drag, x2_hat, eta_hat, gains, d)


@njit(cache=True)
def _drag(body):
    """``A_i`` per channel of a packed body ``[m, g, Ix, Iy, Iz, l, k_t, k_c, C_T, C_m]``."""
    return np.array(drag_coefficients(body[0], body[2], body[3], body[4], body[5], body[6], body[7]))


@njit(cache=True)
def _mixer(w, body):
    """Rotor speeds -> U1..U4 (:func:`quad_gpebo_control.model.rotor_mix`)."""
    return np.array(rotor_mix(w[0], w[1], w[2], w[3], body[5], body[8], body[9]))


@njit(cache=True)
def _channel_inputs(u, phi, theta, psi, body):
    """Known inputs b_i (6): :func:`quad_gpebo_control.model.channel_inputs`."""
    return np.array(channel_inputs(u[0], u[1], u[2], u[3], attitude_trig(phi, theta, psi), body[0], body[1],
                                   body[2], body[3], body[4]))


@njit(cache=True)
def _plant_derivative(x, u, ext, body, out):
    """``dx/dt`` of the 12 plant states: :func:`quad_gpebo_control.model.accelerations`."""
    ix, iy, iz = body[2], body[3], body[4]
    acc = accelerations(x[3], x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], u[0] / body[0], u[1] / ix,
                        u[2] / iy, u[3] / iz, _drag(body), coupling_coefficients(ix, iy, iz), body[1], ext)
    for k in range(6):
        out[k] = x[6 + k]
        out[6 + k] = acc[k]


# ------------------------------------------------------------------ observer outputs and derivatives

@njit(cache=True)
def _estimate(kind, x, off, eta_hat, gain, wf, vel, dist):
    """Observer outputs from the ODE state (offset ``off``) and the held ``eta_hat`` (6, 2)."""
    for i in range(6):
        if kind == _GPEBO:
            o = off + 17 * i
            xi1, xi2 = gain[i] * eta_hat[i, 0], gain[i] * eta_hat[i, 1]
            vel[i] = x[o + 1] * xi1 + x[o + 2] * xi2 + x[o]  # chi xi_1 + Ichi xi_2 + eps
            dist[i] = xi2
        elif kind == _ESO:
            o = off + 3 * i
            vel[i], dist[i] = x[o + 1], x[o + 2]
        else:
            vel[i] = wf * (x[i] - x[off + i])
            dist[i] = 0.0


@njit(cache=True)
def _observer_derivative(kind, x, off, b, drag, obs, out):
    """Observer ODEs (module docstring); ``obs`` = [lam, a1(6), b1(6), a2(6), b2(6)] or ESO/dirty gains."""
    for i in range(6):
        y = x[i]
        a = drag[i]
        if kind == _GPEBO:
            o = off + 17 * i
            lam, a1, b1, a2, b2 = obs[0], obs[1 + i], obs[7 + i], obs[13 + i], obs[19 + i]
            eps, chi, ichi, k1, k2, om = x[o], x[o + 1], x[o + 2], x[o + 3], x[o + 4], x[o + 5]
            qf1, qf2 = x[o + 6], x[o + 7]
            kf11, kf12, kf21, kf22 = x[o + 8], x[o + 9], x[o + 10], x[o + 11]
            r1, r2, d11, d12, d22 = x[o + 12], x[o + 13], x[o + 14], x[o + 15], x[o + 16]
            q = lam * y - om
            out[o] = a * eps + b[i]
            out[o + 1] = a * chi
            out[o + 2] = chi
            out[o + 3] = -lam * k1 + lam * chi
            out[o + 4] = -lam * k2 + lam * ichi
            out[o + 5] = -lam * om + lam * (lam * y + eps)
            out[o + 6] = -b1 * qf1 + a1 * q
            out[o + 7] = -b2 * qf2 + a2 * q
            out[o + 8] = -b1 * kf11 + a1 * k1
            out[o + 9] = -b1 * kf12 + a1 * k2
            out[o + 10] = -b2 * kf21 + a2 * k1
            out[o + 11] = -b2 * kf22 + a2 * k2
            out[o + 12] = -lam * r1 + kf11 * qf1 + kf21 * qf2
            out[o + 13] = -lam * r2 + kf12 * qf1 + kf22 * qf2
            out[o + 14] = -lam * d11 + kf11 * kf11 + kf21 * kf21
            out[o + 15] = -lam * d12 + kf11 * kf12 + kf21 * kf22
            out[o + 16] = -lam * d22 + kf12 * kf12 + kf22 * kf22
        elif kind == _ESO:
            o = off + 3 * i
            w = obs[i]
            e = y - x[o]
            out[o] = x[o + 1] + 3.0 * w * e
            out[o + 1] = a * x[o + 1] + b[i] + x[o + 2] + 3.0 * w * w * e
            out[o + 2] = w * w * w * e
        else:
            out[off + i] = obs[0] * (y - x[off + i])


# ------------------------------------------------------------------ the controller at one instant

@njit(cache=True)
def _position_commands(t_idx, x, vel, dist, ref, cg, cbody, ctrl):
    """Position loop -> (u_x, u_y, u_z), surfaces, then ``(|u|, phi_c, theta_c)`` (desired_attitude)."""
    drag = _drag(cbody)
    u = np.empty(3)
    s = np.empty(3)
    for i in range(3):
        u[i], s[i] = _law(cg[0], i, x[i] - ref[t_idx, i], vel[i] - ref[t_idx, 3 + i], ref[t_idx, 6 + i],
                          drag[i], vel[i], dist[i], ctrl[0])
    norm, phi_c, theta_c = desired_attitude(u[0], u[1], u[2], x[5], cbody[1], ctrl[1])
    return norm, phi_c, theta_c, s


@njit(cache=True)
def _attitude_speeds(t_idx, x, vel, dist, ref, cg, cbody, ctrl, norm, att, rate, acc, surf):
    """Attitude loop with reference ``att, rate, acc`` (3 each) -> U (4) and rotor speeds (4)."""
    drag = _drag(cbody)
    u = np.empty(4)
    u[0] = cbody[0] * norm
    inertia = (cbody[2], cbody[3], cbody[4])
    for i in range(3):
        b, s = _law(cg[1], i, x[3 + i] - att[i], vel[3 + i] - rate[i], acc[i], drag[3 + i], vel[3 + i],
                    dist[3 + i], ctrl[0])
        u[1 + i] = inertia[i] * b
        surf[3 + i] = s
    ws = rotor_speeds(u[0], u[1], u[2], u[3], cbody[5], cbody[8], cbody[9], ctrl[4] > 0.0, ctrl[6] * ctrl[6],
                      ctrl[5] * ctrl[5])
    w = np.empty(4)
    for k in range(4):
        w[k] = ws[k]
    return u, w


@njit(cache=True)
def _control(t_idx, x, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, wf, filt, out_u, out_w, out_ref,
             out_rate, out_vel, out_dist, out_surf):
    """The controller at one instant: outputs in ``out_*``; returns ``(phi_c, theta_c, phi_d'', theta_d'')``.

    ``filt`` = (phi_d, phi_d', theta_d, theta_d'), the command filter's state;
    its acceleration uses the current commands ``phi_c``, ``theta_c``.
    """
    _estimate(kind, x, off, eta_hat, gain, wf, out_vel, out_dist)
    norm, phi_c, theta_c, s = _position_commands(t_idx, x, out_vel, out_dist, ref, cg, cbody, ctrl)
    wn, zeta = ctrl[2], ctrl[3]
    w2, zw = wn * wn, 2.0 * zeta * wn
    att = np.array([filt[0], filt[2], ref[t_idx, 9]])
    rate = np.array([filt[1], filt[3], ref[t_idx, 10]])
    acc = np.array([filter_acceleration(filt[0], filt[1], phi_c, w2, zw),
                    filter_acceleration(filt[2], filt[3], theta_c, w2, zw), ref[t_idx, 11]])
    for i in range(3):
        out_surf[i] = s[i]
    u, w = _attitude_speeds(t_idx, x, out_vel, out_dist, ref, cg, cbody, ctrl, norm, att, rate, acc, out_surf)
    for k in range(4):
        out_u[k] = u[k]
        out_w[k] = w[k]
    for i in range(3):
        out_ref[i] = ref[t_idx, i]
        out_ref[3 + i] = att[i]
        out_rate[i] = ref[t_idx, 3 + i]
        out_rate[3 + i] = rate[i]
    return phi_c, theta_c, acc[0], acc[1]


@njit(cache=True)
def _work_arrays():
    """Scratch of one loop evaluation: U (4), rotor speeds (4), reference and its rate (6, 6), velocity,
    disturbance and sliding surface estimates (6 each); every entry is written before it is read."""
    return np.empty(4), np.empty(4), np.empty(6), np.empty(6), np.empty(6), np.empty(6), np.empty(6)


@njit(cache=True)
def _derivative(t_idx, x, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, ext, pbody, obody, obs, wf,
                hold, w_held, c_held, filt_ode, source, out):
    """Right-hand side of the whole loop at stage time index ``t_idx`` (half steps); ``source``: the observer's
    rotor speeds (0 command, 1 modelled, 2 measured); the motors are the last 8 states."""
    u, w, r6, r6b, vel, dist, surf = _work_arrays()
    filt = x[12:16]
    if hold:
        for k in range(4):
            w[k] = w_held[k]
        phi_c, theta_c = c_held[0], c_held[1]
    else:
        phi_c, theta_c, _, _ = _control(t_idx, x, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, wf, filt,
                                        u, w, r6, r6b, vel, dist, surf)
    wlim = w.copy()
    if ctrl[4] > 0.0:
        for k in range(4):
            wlim[k] = clip(w[k], 0.0, ctrl[5])
    mo = len(x) - 8  # the motors: plant (4), the observer's model (4)
    wplant = wlim
    if pbody[10] > 0.0:
        wplant = x[mo:mo + 4].copy()
        for k in range(4):
            out[mo + k] = motor_rate(x[mo + k], wlim[k], pbody[10])
    else:
        for k in range(4):
            out[mo + k] = 0.0
    _plant_derivative(x, _mixer(wplant, pbody), ext[t_idx], pbody, out)
    wn, zeta = ctrl[2], ctrl[3]
    if filt_ode:
        w2, zw = wn * wn, 2.0 * zeta * wn
        out[12] = x[13]
        out[13] = filter_acceleration(x[12], x[13], phi_c, w2, zw)
        out[14] = x[15]
        out[15] = filter_acceleration(x[14], x[15], theta_c, w2, zw)
    else:
        for k in range(12, 16):
            out[k] = 0.0
    wobs = w
    if source == 2.0:
        wobs = wplant
    elif source == 1.0 and obody[10] > 0.0:
        wobs = x[mo + 4:mo + 8].copy()
        for k in range(4):
            out[mo + 4 + k] = motor_rate(x[mo + 4 + k], w[k], obody[10])
    if not (source == 1.0 and obody[10] > 0.0):
        for k in range(4):
            out[mo + 4 + k] = 0.0
    b = _channel_inputs(_mixer(wobs, obody), x[3], x[4], x[5], obody)
    _observer_derivative(kind, x, off, b, _drag(obody), obs, out)


