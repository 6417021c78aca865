"""Frames and the attitude convention, written once.

Frames (REP-103, REP-105): ``world`` is inertial ENU, z up, the paper's frame
(gravity along -z); ``base_link`` is the body.

Attitude: the paper's Z-Y-X Euler angles ``(phi, theta, psi)``, ``phi`` roll
about x, ``theta`` pitch about y, ``psi`` yaw about z::

    R = Rz(psi) Ry(theta) Rx(phi)      (body -> world)

        | c_psi c_theta   c_psi s_theta s_phi - s_psi c_phi   c_psi s_theta c_phi + s_psi s_phi |
    R = | s_psi c_theta   s_psi s_theta s_phi + c_psi c_phi   s_psi s_theta c_phi - c_psi s_phi |
        | -s_theta        c_theta s_phi                       c_theta c_phi                     |

Its third column is the paper's thrust direction (:func:`thrust_direction`).
The unit quaternion ``(x, y, z, w)`` of R (Hamilton, scalar last, as in
``geometry_msgs/Quaternion``), with half angles ``c_r = cos(phi/2)`` etc.::

    x = s_r c_p c_y - c_r s_p s_y        y = c_r s_p c_y + s_r c_p s_y
    z = c_r c_p s_y - s_r s_p c_y        w = c_r c_p c_y + s_r s_p s_y

and back with the standard ZYX formulas on the matrix elements of the
quaternion, ``phi = atan2(R32, R33)``, ``theta = atan2(-R31, sqrt(R32^2 + R33^2))``
(accurate near +-90 deg), ``psi = atan2(R21, R11)``: ``phi, psi`` in (-pi, pi];
:func:`unwrap` makes a yaw continuous against the previous one.

Angular velocity: body rates ``(p, q, r)`` from Euler-angle rates::

    p = phi' - s_theta psi'
    q = c_phi theta' + s_phi c_theta psi'
    r = -s_phi theta' + c_phi c_theta psi'

and back ``phi' = p + s_theta (s_phi q + c_phi r) / c_theta``,
``theta' = c_phi q - s_phi r``, ``psi' = (s_phi q + c_phi r) / c_theta``
(singular at theta = +-90 deg, which the vehicle never reaches; no guard: the
callers check the result is finite). Differentiating these once more gives the
Euler-angle accelerations from the body angular acceleration
(:func:`euler_accelerations`), with ``a = s_phi q + c_phi r``::

    phi''   = p' + t_theta (s_phi q' + c_phi r') + t_theta phi' (c_phi q - s_phi r) + theta' a / c_theta^2
    theta'' = c_phi q' - s_phi r' - phi' a
    psi''   = (s_phi q' + c_phi r' + phi' (c_phi q - s_phi r)) / c_theta + theta' a s_theta / c_theta^2

The scalar functions take and return Python floats (``math`` functions, one
evaluation order, so every caller gets the same bits); :func:`thrust_direction`
also takes (B,) arrays (:data:`quad_gpebo_control.numerics.Value`). The
compiled loop (:mod:`quad_gpebo_control.kernels.core`: ``quaternion_round_trip``,
``body_twist``, ``unwrap``) repeats these formulas in the same order, and
test_kernels checks it bit for bit against the nodes.
"""

from __future__ import annotations

import math
from typing import Sequence

from .numerics import Value, cos, sin

__all__ = ["euler_to_quaternion", "quaternion_to_euler", "unwrap", "attitude_trig", "rotation_matrix",
           "thrust_direction", "world_to_body", "body_to_world", "euler_rates_to_body", "body_rates_to_euler",
           "body_twist", "world_velocity", "euler_accelerations"]

_sin, _cos, _atan2, _sqrt = math.sin, math.cos, math.atan2, math.sqrt
_TWO_PI = 2.0 * math.pi

Trig = tuple[float, float, float, float, float, float]
"""``(s_phi, c_phi, s_theta, c_theta, s_psi, c_psi)`` of one attitude (:func:`attitude_trig`)."""


def euler_to_quaternion(phi: float, theta: float, psi: float) -> tuple[float, float, float, float]:
    """Quaternion ``(x, y, z, w)`` of ``R = Rz(psi) Ry(theta) Rx(phi)``."""
    cr, sr = _cos(0.5 * phi), _sin(0.5 * phi)
    cp, sp = _cos(0.5 * theta), _sin(0.5 * theta)
    cy, sy = _cos(0.5 * psi), _sin(0.5 * psi)
    return (sr * cp * cy - cr * sp * sy,
            cr * sp * cy + sr * cp * sy,
            cr * cp * sy - sr * sp * cy,
            cr * cp * cy + sr * sp * sy)


def quaternion_to_euler(x: float, y: float, z: float, w: float) -> tuple[float, float, float]:
    """Z-Y-X Euler angles ``(phi, theta, psi)`` of a unit quaternion; phi, psi in (-pi, pi]."""
    r32 = 2.0 * (w * x + y * z)
    r33 = 1.0 - 2.0 * (x * x + y * y)
    r31 = 2.0 * (x * z - w * y)
    r21 = 2.0 * (w * z + x * y)
    r11 = 1.0 - 2.0 * (y * y + z * z)
    # sqrt of the sum (|r3j| <= 1: no overflow), not math.hypot: CPython's hypot is its own algorithm, and
    # the compiled loop (quad_gpebo_control.kernels) must read the attitude bit for bit as the nodes do
    return _atan2(r32, r33), _atan2(-r31, _sqrt(r32 * r32 + r33 * r33)), _atan2(r21, r11)


def unwrap(angle: float, previous: float | None) -> float:
    """``angle + 2 pi n`` closest to ``previous`` (``angle`` itself if previous is None)."""
    if previous is None:
        return angle
    return angle + _TWO_PI * round((previous - angle) / _TWO_PI)


def attitude_trig(phi: float, theta: float, psi: float) -> Trig:
    """``(s_phi, c_phi, s_theta, c_theta, s_psi, c_psi)``: evaluated once, shared by the functions below."""
    return _sin(phi), _cos(phi), _sin(theta), _cos(theta), _sin(psi), _cos(psi)


def rotation_matrix(phi: float, theta: float, psi: float) -> tuple[tuple[float, float, float], ...]:
    """Rows of ``R = Rz(psi) Ry(theta) Rx(phi)`` (body -> world)."""
    sf, cf, st, ct, sp, cp = _sin(phi), _cos(phi), _sin(theta), _cos(theta), _sin(psi), _cos(psi)
    return ((cp * ct, cp * st * sf - sp * cf, cp * st * cf + sp * sf),
            (sp * ct, sp * st * sf + cp * cf, sp * st * cf - cp * sf),
            (-st, ct * sf, ct * cf))


def thrust_direction(angles) -> tuple[Value, Value, Value]:
    """Body z axis in the world (third column of R), floats or (B,) arrays.

    ``[c_phi s_theta c_psi + s_psi s_phi, c_phi s_theta s_psi - c_psi s_phi, c_phi c_theta]``
    """
    phi, theta, psi = angles
    sphi, cphi, stheta, ctheta, spsi, cpsi = sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi)
    cs = cphi * stheta
    return cs * cpsi + spsi * sphi, cs * spsi - cpsi * sphi, cphi * ctheta


def world_to_body(trig: Trig, v: Sequence[float]) -> tuple[float, float, float]:
    """``R^T v``: a world vector in body axes (the columns of R dotted with v)."""
    sf, cf, st, ct, sp, cp = trig
    vx, vy, vz = v[0], v[1], v[2]
    a, b = cp * st, sp * st
    return (cp * ct * vx + sp * ct * vy - st * vz,
            (a * sf - sp * cf) * vx + (b * sf + cp * cf) * vy + ct * sf * vz,
            (a * cf + sp * sf) * vx + (b * cf - cp * sf) * vy + ct * cf * vz)


def body_to_world(trig: Trig, vb: Sequence[float]) -> tuple[float, float, float]:
    """``R vb``: a body vector ``(u, v, w)`` in world axes (the rows of R dotted with it)."""
    sf, cf, st, ct, sp, cp = trig
    u, v, w = vb[0], vb[1], vb[2]
    a, b = cp * st, sp * st
    return (cp * ct * u + (a * sf - sp * cf) * v + (a * cf + sp * sf) * w,
            sp * ct * u + (b * sf + cp * cf) * v + (b * cf - cp * sf) * w,
            -st * u + ct * sf * v + ct * cf * w)


def _rates_to_body(sf: float, cf: float, st: float, ct: float, dphi: float, dtheta: float,
                   dpsi: float) -> tuple[float, float, float]:
    return dphi - st * dpsi, cf * dtheta + sf * ct * dpsi, -sf * dtheta + cf * ct * dpsi


def _rates_to_euler(sf: float, cf: float, st: float, ct: float, p: float, q: float,
                    r: float) -> tuple[float, float, float]:
    a = sf * q + cf * r  # = c_theta psi'
    return p + st * a / ct, cf * q - sf * r, a / ct


def euler_rates_to_body(angles: Sequence[float], rates: Sequence[float]) -> tuple[float, float, float]:
    """Body rates ``(p, q, r)`` from Euler angles and their rates (see the module docstring)."""
    phi, theta = angles[0], angles[1]
    return _rates_to_body(_sin(phi), _cos(phi), _sin(theta), _cos(theta), rates[0], rates[1], rates[2])


def body_rates_to_euler(angles: Sequence[float], pqr: Sequence[float]) -> tuple[float, float, float]:
    """Euler-angle rates from body rates ``(p, q, r)`` (inverse of :func:`euler_rates_to_body`)."""
    phi, theta = angles[0], angles[1]
    return _rates_to_euler(_sin(phi), _cos(phi), _sin(theta), _cos(theta), pqr[0], pqr[1], pqr[2])


def body_twist(angles: Sequence[float], velocity: Sequence[float]) -> tuple[float, ...]:
    """``(R^T v, p, q, r)`` (the REP-105 odometry twist) from the core's velocity
    ``[x', y', z', phi', theta', psi']`` (world velocity, Euler-angle rates) at ``angles``."""
    trig = attitude_trig(angles[0], angles[1], angles[2])
    sf, cf, st, ct = trig[:4]
    return (*world_to_body(trig, velocity), *_rates_to_body(sf, cf, st, ct, velocity[3], velocity[4], velocity[5]))


def world_velocity(angles: Sequence[float], twist: Sequence[float]) -> tuple[float, ...]:
    """The core's velocity (world velocity, Euler-angle rates) from a body twist ``(u, v, w, p, q, r)`` at
    ``angles`` (inverse of :func:`body_twist`)."""
    trig = attitude_trig(angles[0], angles[1], angles[2])
    sf, cf, st, ct = trig[:4]
    return (*body_to_world(trig, twist), *_rates_to_euler(sf, cf, st, ct, twist[3], twist[4], twist[5]))


def euler_accelerations(angles: Sequence[float], pqr: Sequence[float],
                        pqr_dot: Sequence[float]) -> tuple[float, float, float]:
    """Euler-angle accelerations ``(phi'', theta'', psi'')`` from the body rates and their derivative.

    The time derivative of :func:`body_rates_to_euler` (formula in the module
    docstring); singular at theta = +-90 deg like it.
    """
    phi, theta = angles[0], angles[1]
    sf, cf, st, ct = _sin(phi), _cos(phi), _sin(theta), _cos(theta)
    p, q, r = pqr[0], pqr[1], pqr[2]
    dphi, dtheta, dpsi = _rates_to_euler(sf, cf, st, ct, p, q, r)
    a = sf * q + cf * r
    b = cf * q - sf * r
    a_dot = sf * pqr_dot[1] + cf * pqr_dot[2]
    return (pqr_dot[0] + st / ct * (a_dot + dphi * b) + dtheta * a / (ct * ct),
            cf * pqr_dot[1] - sf * pqr_dot[2] - dphi * a,
            (a_dot + dphi * b) / ct + dtheta * a * st / (ct * ct))
