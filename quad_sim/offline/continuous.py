"""The paper-style reference: one continuous-time closed loop (``loop: continuous``).

Papers of this kind simulate the closed loop as one system of ODEs: the
plant, the controller, the command filter and the observer are evaluated at
every stage of one integrator. This module does exactly that with classical
RK4 of step ``h = 1 / (control_rate * integration_substeps)`` (1 ms in the
paper scenario), so nothing is sampled or held except where stated:

State of the ODE (one run)
--------------------------
* plant (12): ``x' = f(x, U(w), d(t))`` of :mod:`quad_gpebo_control.model`, the true
  model, the external disturbance evaluated at the stage times;
* command filter (4): ``phi_d'' = w_n^2 (phi_c - phi_d) - 2 zeta w_n phi_d'``
  (likewise ``theta_d``), ``phi_c`` the *current* output of the position law;
* observer, per channel ``i`` (``x1' = x2``, ``x2' = A x2 + b + eta_2``):

  - ARGPEBO (17): ``eps' = A eps + b``, ``chi' = A chi``, ``Ichi' = chi``,
    ``kappa' = -lam kappa + lam [chi, Ichi]``, ``omega' = -lam omega + lam (lam x1 + eps)``,
    ``q = lam x1 - omega``, ``q_f,j' = -b_j q_f,j + a_j q``,
    ``kappa_f,j' = -b_j kappa_f,j + a_j kappa^T``, ``r' = -lam r + kappa_f^T q_f``,
    ``delta' = -lam delta + kappa_f^T kappa_f`` (the paper's dynamic extension,
    LRE and DREM, :mod:`.observers.gpebo`);
  - ESO (3): ``x1h' = x2h + l1 e``, ``x2h' = A x2h + b + x3h + l2 e``,
    ``x3h' = l3 e``, ``e = x1 - x1h`` (:mod:`.observers.eso`);
  - none (1): a continuous-time dirty derivative ``z' = w_f (x1 - z)``,
    ``x2_hat = w_f (x1 - z)``, ``z(0) = x1(0)``, with ``w_f = 2 control_rate``
    (see below).

* motors (8): the plant's rotors ``w' = (w_cmd - w) / tau_m`` (:func:`~quad_gpebo_control.model.motor_rate`,
  ``tau_m`` = the plant's ``model.motor_time_constant``, from the hover speed) and the observer's motor model
  of the same commands (its own ``tau_m``, ``observer.rotor_speeds: modelled``), integrated with the rest;
  with ``tau_m = 0`` a branch skips them (instant rotors, derivative 0).

``b`` is the known channel input from the *current* rotor speeds (``observer.rotor_speeds``: the command, the
observer's motor model of it, or the plant's motors) and the measured angles (observer's nominal model).

The update law ``eta_hat' = -gamma Delta (Delta eta_hat - Y)``,
``nu' = -gamma Delta^2 nu`` is stiff (``gamma Delta^2`` reaches ~1e12 1/s), so,
as in the sampled observer, ``eta_hat`` and ``nu`` are stepped once per step
by the exact step with ``Delta = det(delta)``, ``Y = adj(delta) r`` from the
end of the step: ``g = -expm1(-gamma Delta^2 h)``,
``eta_hat <- (1 - g) eta_hat + (g / Delta) Y``, ``nu <- (1 - g) nu``; within a
step they are held. Outputs: ``xi = eta_hat / (1 - w_c)`` (``w_c = 1 - rho``
while ``nu > 1 - rho``, else ``nu``), ``x2_hat = chi xi_1 + Ichi xi_2 + eps``,
``eta_2_hat = xi_2``, evaluated with the stage values of ``chi, Ichi, eps``.

At every stage the controller (:mod:`.control.cnftsm`, the same CNFTSM law and
guards) sees only the measured pose and the observer's estimates, never the
true velocity or disturbance.

Velocity without observer (NFTSM)
---------------------------------
The sampled loop's NFTSM uses the backward difference ``(y_k - y_{k-1}) / h_s``
(``h_s = 1/control_rate``), which for smooth signals is the velocity delayed
by ``h_s / 2``. Its continuous-time counterpart chosen here is the dirty
derivative ``w_f s / (s + w_f)`` with ``w_f = 2 / h_s``: the same low-frequency
delay ``1/w_f = h_s/2``, no sampling, starting at zero like the backward
difference. The true velocity is never used (the brief), and a pure
differentiator cannot be built from the pose alone.

Discretisation variants (for measuring what sampling costs)
-----------------------------------------------------------
``hold=True``: the control law is computed once per step at ``t_k`` and the
rotor speeds are held over the step (zero-order hold); the command filter
(input ``phi_c(t_k)`` held) and the observer stay continuous.
``filter_map=(Phi, Gamma0, Gamma1)`` (with ``hold``): the command filter is the
sampled loop's linear map ``s_k = Phi s_{k-1} + Gamma0 c_{k-1} + Gamma1 c_k``
instead of the ODE. ``quad-gpebo experiment --discretisation`` prints these
beside the sampled loop.

The right-hand side evaluated at each RK4 stage is :mod:`.continuous_rhs`.

Speed: the whole loop is one numba-compiled function (``cache=True``, no
fastmath), ~0.1 s per 50 s run once compiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from quad_sim.disturbances import external_disturbance
from quad_gpebo_control.model import RigidBody

from quad_gpebo_control.kernels import numba_cache  # noqa: F401  (before the kernels below: the shared cache)
from quad_gpebo_control.control.cnftsm import GAIN_FIELDS, SlidingModeLoop
from quad_gpebo_control.control.command_filter import filter_step
from quad_gpebo_control.control.trajectories import make_trajectory
from quad_gpebo_control.kernels import equations  # noqa: F401  (the core's equations, compiled: before the kernels below compile)
from quad_gpebo_control.kernels.libm import bind_math
from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.numerics import clip
from quad_gpebo_control.observers import OBSERVER_CODES
from quad_gpebo_control.observers.gpebo import adaptation_step
from .continuous_rhs import (_ESO, _GPEBO, _NSTATE, _SOURCES, _control, _derivative, _estimate,
                             _position_commands, _work_arrays)
from .simulation import RunLog

bind_math()  # glibc's pow, atan2, asin without their wrappers, the same values (kernels/libm.py)

__all__ = ["simulate_continuous"]



@njit(cache=True)
def _run(n_steps, every, h, x0, kind, cg, cbody, ctrl, ref, ext, pbody, obody, obs, gamma, rho, wf, hold,
         fmap, use_fmap, start_attitude, source):
    """The loop; returns the series at the control samples (every ``every`` steps)."""
    n_rec = n_steps // every
    states = np.empty((n_rec, 12))
    refs = np.empty((n_rec, 6))
    rates = np.empty((n_rec, 6))
    vels = np.empty((n_rec, 6))
    dists = np.empty((n_rec, 6))
    us = np.empty((n_rec, 4))
    ws = np.empty((n_rec, 4))
    surfs = np.empty((n_rec, 6))
    off = 16
    x = x0.copy()
    n = len(x)
    eta_hat = np.zeros((6, 2))
    nu = np.ones(6)
    gain = np.empty(6)
    u, w, r6, r6b, vel, dist, surf = _work_arrays()
    k1 = np.empty(n)
    k2 = np.empty(n)
    k3 = np.empty(n)
    k4 = np.empty(n)
    xs = np.empty(n)
    c_held = np.array([np.nan, np.nan])
    coefficients = (fmap[0, 0], fmap[0, 1], fmap[1, 0], fmap[1, 1], fmap[0, 2], fmap[1, 2], fmap[0, 3], fmap[1, 3])
    c_prev = np.zeros(2)
    for i in range(6):
        gain[i] = 1.0 / (1.0 - (1.0 - rho if nu[i] > 1.0 - rho else nu[i]))
    # the filter's start: the first command, or the measured attitude (zero rate)
    _estimate(kind, x, off, eta_hat, gain, wf, vel, dist)
    _, phi_c0, theta_c0, _ = _position_commands(0, x, vel, dist, ref, cg, cbody, ctrl)
    if start_attitude:
        x[12], x[14] = x[3], x[4]
    else:
        x[12], x[14] = phi_c0, theta_c0
    x[13], x[15] = 0.0, 0.0
    for k in range(n_steps):
        j = 2 * k
        if hold:
            filt = x[12:16].copy()
            phi_c, theta_c, _, _ = _control(j, x, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, wf, filt,
                                            u, w, r6, r6b, vel, dist, surf)
            if use_fmap:
                # the sampled loop's filter map, then the law again with the stepped filter
                for m in range(2):
                    c = phi_c if m == 0 else theta_c
                    if k > 0:
                        x[12 + 2 * m], x[13 + 2 * m] = filter_step(x[12 + 2 * m], x[13 + 2 * m], c_prev[m], c,
                                                                   coefficients)
                c_prev[0], c_prev[1] = phi_c, theta_c
                filt = x[12:16].copy()
                phi_c, theta_c, _, _ = _control(j, x, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, wf, filt,
                                                u, w, r6, r6b, vel, dist, surf)
            c_held[0], c_held[1] = phi_c, theta_c
        else:
            _control(j, x, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, wf, x[12:16].copy(), u, w,
                     r6, r6b, vel, dist, surf)
        if k % every == 0:
            rec = k // every
            if rec < n_rec:
                states[rec] = x[:12]
                refs[rec] = r6
                rates[rec] = r6b
                vels[rec] = vel
                dists[rec] = dist
                us[rec] = u
                ws[rec] = w
                surfs[rec] = surf
        filt_ode = not use_fmap
        _derivative(j, x, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, ext, pbody, obody, obs, wf, hold, w,
                    c_held, filt_ode, source, k1)
        for m in range(n):
            xs[m] = x[m] + 0.5 * h * k1[m]
        _derivative(j + 1, xs, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, ext, pbody, obody, obs, wf, hold, w,
                    c_held, filt_ode, source, k2)
        for m in range(n):
            xs[m] = x[m] + 0.5 * h * k2[m]
        _derivative(j + 1, xs, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, ext, pbody, obody, obs, wf, hold, w,
                    c_held, filt_ode, source, k3)
        for m in range(n):
            xs[m] = x[m] + h * k3[m]
        _derivative(j + 2, xs, eta_hat, gain, kind, off, cg, cbody, ctrl, ref, ext, pbody, obody, obs, wf, hold, w,
                    c_held, filt_ode, source, k4)
        for m in range(n):
            x[m] = x[m] + (h / 6.0) * (k1[m] + 2.0 * (k2[m] + k3[m]) + k4[m])
        if kind == _GPEBO:  # the update law, by its exact step (module docstring)
            for i in range(6):
                o = off + 17 * i
                r1, r2, d11, d12, d22 = x[o + 12], x[o + 13], x[o + 14], x[o + 15], x[o + 16]
                det = d11 * d22 - d12 * d12
                g, gd = adaptation_step(gamma[i], det, h)
                if g == 0.0 and gd == 0.0:  # Delta = 0 or not finite: nothing adapts
                    continue
                y1 = d22 * r1 - d12 * r2
                y2 = -d12 * r1 + d11 * r2
                nu[i] *= 1.0 - g
                eta_hat[i, 0] = (1.0 - g) * eta_hat[i, 0] + gd * y1
                eta_hat[i, 1] = (1.0 - g) * eta_hat[i, 1] + gd * y2
                gain[i] = 1.0 / (1.0 - (1.0 - rho if nu[i] > 1.0 - rho else nu[i]))
        if not math.isfinite(x[0] + x[1] + x[2] + x[3] + x[4] + x[5]):
            for rec in range((k + 1) // every, n_rec):
                states[rec] = np.nan
            break
    return states, refs, rates, vels, dists, us, ws, surfs


def _gains(loop: SlidingModeLoop) -> np.ndarray:
    """(13, 3): the loop's gains, rows in :data:`~quad_gpebo_control.control.cnftsm.GAIN_FIELDS` order."""
    return np.array([getattr(loop, name) for name in GAIN_FIELDS], dtype=float)


def _body(p) -> np.ndarray:
    b = RigidBody.from_params(p)
    return np.array([b.mass, b.gravity, b.ix, b.iy, b.iz, b.arm_length, b.k_t, b.k_c, b.c_t, b.c_m,
                     b.motor_time_constant], dtype=float)


def simulate_continuous(scenario, duration: float | None = None, *, hold: bool = False,
                        filter_map: tuple | None = None) -> RunLog:
    """Run the continuous-time loop (module docstring) for one vehicle; a :class:`RunLog` at the control samples.

    ``hold`` and ``filter_map`` select the discretisation variants used to
    measure what sampling costs (module docstring); the default is the
    paper-style reference.
    """
    p, c, o = scenario.plant, scenario.controller, scenario.observer
    every = int(p.integration_substeps)
    rate = float(p.control_rate)
    h = 1.0 / (rate * every)
    n_steps = int(round((p.duration if duration is None else duration) * rate)) * every
    # reference and disturbance at every half step (the RK4 stage times)
    times = np.arange(2 * n_steps + 1) / (2.0 * rate * every)
    tr = make_trajectory(c.trajectory)(times)
    ref = np.column_stack([tr.position, tr.velocity, tr.acceleration, tr.yaw, tr.yaw_rate,
                           tr.yaw_acceleration]).astype(float)
    dist = external_disturbance(p.disturbance)
    ext = np.ascontiguousarray(dist.sample(times), dtype=float)
    kind = OBSERVER_CODES[o.kind]
    wf = 2.0 * rate
    if kind == _GPEBO:
        g = o.gpebo
        obs = np.array([g.lam, *g.a1, *g.b1, *g.a2, *g.b2], dtype=float)
        gamma, rho = np.array(g.gamma, dtype=float), float(g.rho)
    elif kind == _ESO:
        obs = np.array(o.eso.bandwidth, dtype=float)
        gamma, rho = np.zeros(6), 0.5
    else:
        obs = np.array([wf])
        gamma, rho = np.zeros(6), 0.5
    h_min = h / 2.785  # RK4's stability limit on the motor's real pole -1/tau_m
    for where, model in (("plant", p.model), ("observer", o.model)):
        if 0.0 < model.motor_time_constant < h_min:
            raise ConfigError("model.motor_time_constant", f"got {model.motor_time_constant!r} s ({where}): the "
                              f"continuous loop integrates the motors by RK4 of step {h:g} s; allowed: 0 or "
                              f">= {h_min:.3g} s (the sampled loop steps them exactly)")
    x0 = np.zeros(16 + 6 * _NSTATE[kind] + 8)
    x0[:12] = p.initial_state
    if p.model.motor_time_constant > 0.0:  # the plant's motors start at hover (quad_sim.plant.Plant)
        hover = RigidBody.from_params(p.model).hover_speed()
        x0[-8:-4] = clip(hover, 0.0, p.actuator.rotor_speed_max) if p.actuator.mode == "limited" else hover
    if o.model.motor_time_constant > 0.0:
        x0[-4:] = RigidBody.from_params(o.model).hover_speed()
    y0 = x0[:6].copy()
    off = 16
    for i in range(6):
        if kind == _GPEBO:
            x0[off + 17 * i + 1] = 1.0  # chi(0) = 1
            x0[off + 17 * i + 5] = g.lam * y0[i]  # omega(0) = lam x1(0)
        elif kind == _ESO:
            x0[off + 3 * i] = y0[i]
        else:
            x0[off + i] = y0[i]
    cg = np.stack([_gains(SlidingModeLoop(c.position, c.boundary_layer, c.smoothing, 1.0 / rate)),
                   _gains(SlidingModeLoop(c.attitude, c.boundary_layer, c.smoothing, 1.0 / rate))])
    ctrl = np.array([c.boundary_layer, c.thrust_floor, c.command_filter.natural_frequency, c.command_filter.damping,
                     1.0 if c.actuator.mode == "limited" else 0.0, c.actuator.rotor_speed_max,
                     c.actuator.rotor_speed_min], dtype=float)
    if filter_map is not None:
        phi, g0, g1 = (np.asarray(m, dtype=float) for m in filter_map)
        fmap = np.column_stack([phi, g0.reshape(2, 1), g1.reshape(2, 1)])
    else:
        fmap = np.zeros((2, 4))
    series = _run(n_steps, every, h, x0, kind, cg, _body(c.model), ctrl, ref, ext, _body(p.model), _body(o.model),
                  obs, gamma, rho, wf, bool(hold or filter_map is not None), fmap, filter_map is not None,
                  c.command_filter.start == "attitude", _SOURCES[o.rotor_speeds])
    states, refs, rates, vels, dists, us, ws, surfs = series
    t = np.arange(len(states)) / rate
    body = RigidBody.from_params(p.model)
    ext_k = dist.sample(t)
    rates_body = states[:, 9:12].T
    gyro = np.column_stack(body.gyroscopic(list(rates_body)))
    eta = np.column_stack([ext_k[:, :3], ext_k[:, 3:] + gyro])
    return RunLog(t=t, state=states[:, None], reference=refs[:, None], reference_rate=rates[:, None],
                  velocity_hat=vels[:, None], disturbance_hat=dists[:, None], disturbance=eta[:, None],
                  u=us[:, None], omega=ws[:, None], surface=surfs[:, None], scheme=o.kind)
