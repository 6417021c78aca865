"""Composite non-singular fast terminal sliding-mode controller (CNFTSM).

Sliding surface (paper), per channel ``i``::

    S = e + e^{m/n} / alpha + (e_hat')^{p/q} / beta,    1 < p/q < m/n < 2,  m, n, p, q odd

with ``e = x1 - x1_d`` and ``e_hat' = x2_hat - x1_d'`` from the observer.

Control law and its sign (erratum)
----------------------------------
For a channel ``x2' = A x2 + b + eta`` (``b = u_x`` in the position loop,
``b = U_2 / I_x`` in the roll loop, ...), differentiating S gives::

    S' = e'(1 + m/(alpha n) e^{m/n-1}) + F(e') e'',     F(e') = p/(beta q) e'^{p/q-1} >= 0
    e'' = A x2 + b + eta - x1_d''

Asking for the reaching law ``S' = -F(e') (k1 S + k2 sat(S, d))`` (the paper's
own expression for S' after convergence) and dividing by ``F(e')``
(``e' / F(e') = beta q/p e'^{2-p/q}``) gives::

    b = x1_d'' - A x2_hat - eta_hat - beta q/p e'^{2-p/q} (1 + m/(alpha n) e^{m/n-1})
        - k1 S - k2 sat(S, d)

With estimation errors ``e_A = x2_hat - x2``, ``e_d = eta_hat - eta`` the
same steps reproduce the paper's S' expression, including its
``+F (e_d - e_A' - ...)`` terms. The paper prints ``+beta q/p ...``,
``+k1 S`` and ``+k2 sign(S)``: with those signs S' = +F(...) and the loop
diverges (about 0.35 s in the paper scenario). ``-A x2_hat`` is the paper's
``+k_t/m x2_hat`` (and ``+k_c l / I_x x2_hat``). ``sign`` is replaced by
``sat(S, d)`` as in the paper.

Real powers: ``e^{m/n}``, ``e'^{p/q}``, ``e'^{2-p/q}`` are odd powers
(odd/odd exponents) and ``e^{m/n-1}`` is an even power (``(m-n)/n``, even
numerator): ``|e|^{m/n-1} >= 0`` (:class:`~quad_gpebo_control.numerics.RealPower`).

Position to attitude
--------------------
``U1_d = m sqrt(u_x^2 + u_y^2 + (u_z + g)^2)``,
``theta_d = arctan((u_x c_psi + u_y s_psi) / (u_z + g))``,
``phi_d = arcsin((u_x s_psi - u_y c_psi) / sqrt(...))`` with the measured yaw.
``phi_d``, ``theta_d`` pass through a
:class:`~quad_gpebo_control.control.command_filter.CommandFilter` that provides their
first two derivatives.

Wind-up (rotor saturation)
--------------------------
The states of the law and what a saturating allocation
(:func:`~quad_gpebo_control.control.allocation.desaturated_squares`) does to them:

* The sliding surfaces and the law are static in ``e``, ``e_hat'``, ``eta_hat``: no integral action,
  nothing accumulates while the rotors cannot deliver.
* The command filter's states (``phi_d``, ``phi_d'``, ``theta_d``, ``theta_d'``) integrate
  ``phi_d'' = w_n^2 (phi_c - phi_d) - 2 zeta w_n phi_d'``: a stable linear prefilter of the position
  loop's command. No tracking error and no actuator signal enters it, so its state is bounded by
  its input whatever the rotors do, and it holds no surplus to release when saturation ends: there is
  nothing to wind up (conditional integration would only delay the reference).
* The composite part: the observer integrates the wrench it is told was applied (GPEBO ``eps``, LRE,
  DREM and update law; ESO ``z``). Fed the demanded U during saturation it would take the unrealised
  part for a disturbance and compensate it afterwards: the wind-up of a disturbance-observer loop.
  Every loop feeds it the achieved wrench instead, the mixer of the rotor speeds sent
  (back-calculation with the actuator's own output: the observer's model sees the saturated input).
  ``scripts/windup_replay.py`` measures what that prevents (docs/vehicles.md).
* The fallback's last pose is a memory for one backward difference, not an integrator.

Numerical guards
----------------
* ``u_z + g <= 0`` (the position loop asks for downward thrust): ``u_z + g`` is
  floored at ``thrust_floor`` (> 0) before ``U1_d``, ``theta_d`` and ``phi_d``,
  so the thrust never points down, ``theta_d`` stays in (-pi/2, pi/2) and the
  norm under ``phi_d``'s division is at least ``thrust_floor``.
* ``arcsin``: its argument is clipped to [-1, 1] (it can exceed 1 by rounding).
* Finite in, finite out: the tracking errors, ``x2_hat``, ``eta_hat`` and the
  reference acceleration enter the law clipped to ``+-SIGNAL_LIMIT = 1e6`` (SI
  units: m, m/s, m/s^2, rad, ...), far beyond any flight but small enough that every power and product
  of the law stays finite. So for finite poses and estimates (any size) and
  a model with the validated, physically sized coefficients, the rotor speeds
  are finite.
* Non-finite estimates are refused, per channel and per run: a channel whose
  ``x2_hat`` is not finite uses the backward difference of the measured pose
  (``(y_k - y_{k-1}) / (t_k - t_{k-1})``, 0 at the first call), one whose
  ``eta_hat`` is not finite uses no disturbance compensation: the plain NFTSM
  law (the paper's observer-free baseline) until the estimates are finite
  again. :attr:`ControlOutput.fallback` flags those channels. A non-finite
  *pose* is the caller's to refuse (the nodes reject such messages); it
  gives non-finite speeds for that run only (a diverged run of a batch).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..numerics import (RealPower, Value, all_finite, arcsin, arctan, clip, cos, even_power, is_finite, maximum,
                       odd_power, sat, select, sin, sqrt)
from ..observers.base import Estimate
from .allocation import allocate
from .command_filter import CommandFilter
from .smoothing import SMOOTHING_CODES, resolution_width, shaping_power
from .trajectories import Reference, make_trajectory

__all__ = ["SlidingModeLoop", "Cnftsm", "ControlOutput", "SIGNAL_LIMIT", "GAIN_FIELDS", "channel_law",
           "desired_attitude"]

SIGNAL_LIMIT = 1e6
"""Bound on the errors and estimates entering the law (SI units; see the module docstring)."""

GAIN_FIELDS = ("alpha", "beta", "k1", "k2", "mn_gain", "qp_gain", "e_mn", "e_mn1", "e_pq", "e_2pq", "smooth_kind",
               "smooth_width", "period")
"""The per-channel gains of :func:`channel_law`, in its order (attributes of :class:`SlidingModeLoop`)."""


def channel_law(e: Value, edot: Value, ref_acc: Value, drag: Value, x2_hat: Value, eta_hat: Value, gains,
                d: float) -> tuple[Value, Value]:
    """Required channel input ``b`` and surface ``S`` of one channel (the module docstring's law).

    ``S = e + e^{m/n}/alpha + e'^{p/q}/beta``,
    ``b = x1_d'' - A x2_hat - eta_hat - beta q/p e'^{2-p/q}(1 + m/(alpha n) e^{m/n-1}) - k1 S - k2 sat(S, d)``,
    with ``e``, ``e'``, ``x2_hat``, ``eta_hat`` and ``x1_d''`` (``ref_acc``) clipped to ``+-SIGNAL_LIMIT`` first
    (``x1_d''``: the command filter's ``w_n^2 (c - v)`` is huge for a filter started at a huge attitude).

    Parameters
    ----------
    e, edot : Value
        Tracking error ``x1 - x1_d`` and ``x2_hat - x1_d'``.
    ref_acc, drag, x2_hat, eta_hat : Value
        ``x1_d''``, ``A``, the observer's velocity and disturbance estimates.
    gains : tuple of 13 floats
        The channel's gains in :data:`GAIN_FIELDS` order; the last three choose the shaping term's
        remedy (:func:`~quad_gpebo_control.control.smoothing.shaping_power`: code, width, period ``h``);
        code 0 is the paper's ``e'^{2-p/q}``.
    d : float
        Boundary layer of ``sat``.

    Notes
    -----
    Written with operators and :mod:`~quad_gpebo_control.numerics` primitives only: the readable classes call
    it on floats or (B,) arrays, the compiled kernels and the continuous loop compile it.
    """
    alpha, beta, k1, k2, mn_gain, qp_gain, e_mn, e_mn1, e_pq, e_2pq, smooth_kind, smooth_width, period = gains
    e, edot = clip(e, -SIGNAL_LIMIT, SIGNAL_LIMIT), clip(edot, -SIGNAL_LIMIT, SIGNAL_LIMIT)
    x2_hat, eta_hat = clip(x2_hat, -SIGNAL_LIMIT, SIGNAL_LIMIT), clip(eta_hat, -SIGNAL_LIMIT, SIGNAL_LIMIT)
    ref_acc = clip(ref_acc, -SIGNAL_LIMIT, SIGNAL_LIMIT)
    s = e + odd_power(e, e_mn) / alpha + odd_power(edot, e_pq) / beta
    shaping_gain = 1.0 + mn_gain * even_power(e, e_mn1)
    shaping = qp_gain * shaping_power(edot, e_2pq, smooth_kind, smooth_width, period * qp_gain * shaping_gain) * (
        shaping_gain)
    b = ref_acc - drag * x2_hat - eta_hat - shaping - k1 * s - k2 * sat(s, d)
    return b, s


def _exponent(num: int, den: int, odd: bool) -> float:
    """``num/den``, checked to be the kind of real power the law assumes."""
    power = RealPower(int(num), int(den))
    if power.is_odd != odd:
        raise ValueError(f"{num}/{den} must be an {'odd' if odd else 'even'} power")
    return power.exponent


def desired_attitude(ux: Value, uy: Value, uz: Value, psi: Value, gravity: Value,
                     thrust_floor: float) -> tuple[Value, Value, Value]:
    """``(U1_d / m, phi_c, theta_c)`` from the position loop's ``u_x, u_y, u_z`` and the yaw ``psi``.

    ``v_z = max(u_z + g, thrust_floor)``, ``|u| = sqrt(u_x^2 + u_y^2 + v_z^2)``,
    ``phi_c = arcsin(clip((u_x s_psi - u_y c_psi) / |u|, -1, 1))``,
    ``theta_c = arctan((u_x c_psi + u_y s_psi) / v_z)`` (guards: module docstring).
    """
    vz = maximum(uz + gravity, thrust_floor)
    norm = sqrt(ux * ux + uy * uy + vz * vz)
    spsi, cpsi = sin(psi), cos(psi)
    phi_c = arcsin(clip((ux * spsi - uy * cpsi) / norm, -1.0, 1.0))
    theta_c = arctan((ux * cpsi + uy * spsi) / vz)
    return norm, phi_c, theta_c


class SlidingModeLoop:
    """One CNFTSM loop of three channels (position x, y, z or attitude phi, theta, psi)."""

    def __init__(self, gains, boundary_layer: float, smoothing=None, period: float = 0.0):
        g = gains
        # the shaping term's remedy (control/smoothing.py): code, per-channel width, period
        code = SMOOTHING_CODES[smoothing.kind] if smoothing is not None else 0
        self.smooth_kind = [float(code)] * 3
        self.smooth_width = [smoothing.width * resolution_width(b, p, q, period) if smoothing is not None else 0.0
                             for b, p, q in zip(g.beta, g.p, g.q)]
        self.period = [float(period)] * 3
        self.alpha = [float(v) for v in g.alpha]
        self.beta = [float(v) for v in g.beta]
        self.k1 = [float(v) for v in g.k1]
        self.k2 = [float(v) for v in g.k2]
        self.d = float(boundary_layer)
        self.mn_gain = [m / (a * n) for m, n, a in zip(g.m, g.n, self.alpha)]  # m / (alpha n)
        self.qp_gain = [b * q / p for p, q, b in zip(g.p, g.q, self.beta)]  # beta q / p
        # with m, n, p, q odd: m/n, p/q, 2 - p/q are odd powers, m/n - 1 an even one
        self.e_mn = [_exponent(m, n, True) for m, n in zip(g.m, g.n)]
        self.e_mn1 = [_exponent(m - n, n, False) for m, n in zip(g.m, g.n)]
        self.e_pq = [_exponent(p, q, True) for p, q in zip(g.p, g.q)]
        self.e_2pq = [_exponent(2 * q - p, q, True) for p, q in zip(g.p, g.q)]
        self._gains = [self.gains(i) for i in range(3)]

    def gains(self, i: int) -> tuple[float, ...]:
        """Channel i's gains in :data:`GAIN_FIELDS` order."""
        return tuple(getattr(self, name)[i] for name in GAIN_FIELDS)

    def law(self, i: int, e: Value, edot: Value, ref_acc: Value, drag: Value, x2_hat: Value,
            eta_hat: Value) -> tuple[Value, Value]:
        """Required channel input ``b`` of channel i and its surface S (:func:`channel_law`)."""
        return channel_law(e, edot, ref_acc, drag, x2_hat, eta_hat, self._gains[i], self.d)


@dataclass(frozen=True)
class ControlOutput:
    """One control step (values: floats, or (B,) arrays)."""

    omega: list  # 4 rotor speeds [rad/s], signed in 'signed' mode
    u: list  # U1_d [N], U2..U4 [N m] demanded
    reference: list  # x_d, y_d, z_d [m], phi_d, theta_d, psi_d [rad]
    reference_rate: list  # their derivatives
    surface: list  # S per channel (6)
    fallback: list | None = None  # per channel (6): True where a non-finite estimate was refused; None: none was


class Cnftsm:
    """CNFTSM position + attitude controller.

    Parameters
    ----------
    params : ControllerParams
    body : quad_gpebo_control.model.RigidBody
        Nominal model (the controller's knowledge of the vehicle).
    """

    def __init__(self, params, body, period: float | None = None):
        self.params = params
        self.body = body
        self.period = 1.0 / params.control_rate if period is None else float(period)
        self.trajectory = make_trajectory(params.trajectory)
        self.drag = body.drag
        self.inertia = (body.ix, body.iy, body.iz)
        cf = params.command_filter
        self.filter = CommandFilter(cf.natural_frequency, cf.damping, self.period, cf.start, cf.scheme)
        self.set_gains(params)
        self._last_pose = None  # (t, y) of the previous call: the fallback's backward difference

    def set_gains(self, params) -> None:
        """Gains that may change at run time (validated by the caller)."""
        self.position = SlidingModeLoop(params.position, params.boundary_layer, params.smoothing, self.period)
        self.attitude = SlidingModeLoop(params.attitude, params.boundary_layer, params.smoothing, self.period)
        self.thrust_floor = params.thrust_floor

    def reference(self, t: float) -> Reference:
        return self.trajectory(t)

    def update(self, t: float, y, estimate: Estimate) -> ControlOutput:
        """Rotor speeds for measured pose ``y`` (6) and observer ``estimate`` at time ``t``."""
        ref = self.trajectory(t)
        x2, eta, a = estimate.velocity, estimate.disturbance, self.drag
        fallback = None
        if not all_finite(list(x2) + list(eta)):
            x2, eta, fallback = self._refuse(t, y, x2, eta)
        self._last_pose = (t, list(y))
        pos, vel, acc = list(ref.position), list(ref.velocity), ref.acceleration

        # position loop -> u_x, u_y, u_z
        u_pos, surface = [], []
        for i in range(3):
            b, s = self.position.law(i, y[i] - pos[i], x2[i] - vel[i], acc[i], a[i], x2[i], eta[i])
            u_pos.append(b)
            surface.append(s)

        # desired thrust and attitude (guarded, see module docstring)
        norm, phi_c, theta_c = desired_attitude(u_pos[0], u_pos[1], u_pos[2], y[5], self.body.gravity,
                                                self.thrust_floor)
        att, att_rate, att_acc = self.filter.update((phi_c, theta_c), (y[3], y[4]))
        att.append(ref.yaw)
        att_rate.append(ref.yaw_rate)
        att_acc.append(ref.yaw_acceleration)

        # attitude loop -> U2, U3, U4
        u = [self.body.mass * norm]
        for i in range(3):
            c = 3 + i
            b, s = self.attitude.law(i, y[c] - att[i], x2[c] - att_rate[i], att_acc[i], a[c], x2[c], eta[c])
            u.append(self.inertia[i] * b)
            surface.append(s)

        act = self.params.actuator
        omega = allocate(u, self.body, act.mode, act.rotor_speed_max, act.rotor_speed_min)
        return ControlOutput(omega=omega, u=u, reference=pos + att, reference_rate=vel + att_rate, surface=surface,
                             fallback=fallback)

    def _refuse(self, t: float, y, x2, eta) -> tuple[list, list, list]:
        """Per channel and run: non-finite ``x2_hat`` -> backward difference of the pose, ``eta_hat`` -> 0."""
        last = self._last_pose
        dt = t - last[0] if last is not None else 0.0
        velocity, disturbance, flags = [], [], []
        for i in range(6):
            diff = (y[i] - last[1][i]) / dt if dt > 0.0 else 0.0 * y[i]
            ok_v, ok_d = is_finite(x2[i]), is_finite(eta[i])
            velocity.append(select(ok_v, x2[i], diff))
            disturbance.append(select(ok_d, eta[i], 0.0))
            flags.append(~(ok_v & ok_d) if isinstance(ok_v & ok_d, np.ndarray) else not (ok_v and ok_d))
        return velocity, disturbance, flags
