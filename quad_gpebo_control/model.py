"""The paper's quadcopter model: rotor mixing and Newton-Euler dynamics.

State (12, world frame, Z-Y-X Euler angles)::

    x = [x, y, z, phi, theta, psi, x', y', z', phi', theta', psi']

Position loop (paper, "System Modeling")::

    x'' = U1/m (c_phi s_theta c_psi + s_psi s_phi) - k_t/m x' + F_dx
    y'' = U1/m (c_phi s_theta s_psi - c_psi s_phi) - k_t/m y' + F_dy
    z'' = U1/m  c_phi c_theta - g                  - k_t/m z' + F_dz

Attitude loop::

    phi''   = (U2 + (I_y - I_z) theta' psi') / I_x - k_c l / I_x phi'   + tau_dphi
    theta'' = (U3 + (I_z - I_x) phi' psi')   / I_y - k_c l / I_y theta' + tau_dtheta
    psi''   = (U4 + (I_x - I_y) phi' theta') / I_z - k_c / I_z psi'     + tau_dpsi

F_d and tau_d enter as accelerations, exactly as printed. Rotor mixing
(:func:`mixer`) maps rotor speeds w_i to U1..U4 with thrust ``C_T w|w|``:
for non-negative speeds this is the paper's ``C_T w^2``; negative speeds
model reversible propellers (see :mod:`quad_gpebo_control.control.allocation`).

Values are component lists (``state[i]`` a float for one run, or a (B,)
array for B runs; see :data:`quad_gpebo_control.numerics.Value`). Model
coefficients may likewise be floats or (B,) arrays (one model per run).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

from .frames import thrust_direction
from .numerics import Value, cos, sin

__all__ = ["RigidBody", "mixer", "SQRT2_2"]

SQRT2_2 = math.sqrt(2.0) / 2.0


@dataclass(frozen=True)
class RigidBody:
    """Model coefficients (floats, or (B,) arrays for one model per run).

    Build with :meth:`from_params`; units as in
    :class:`~quad_gpebo_control.params.ModelParams`.
    """

    mass: Value
    gravity: Value
    ix: Value
    iy: Value
    iz: Value
    arm_length: Value
    k_t: Value
    k_c: Value
    c_t: Value
    c_m: Value

    @classmethod
    def from_params(cls, p) -> "RigidBody":
        """From a ModelParams (or any object with its fields; ``inertia`` is (I_x, I_y, I_z))."""
        ix, iy, iz = p.inertia
        return cls(p.mass, p.gravity, ix, iy, iz, p.arm_length, p.k_t, p.k_c, p.c_t, p.c_m)

    @cached_property
    def drag(self) -> tuple[Value, ...]:
        """``A_i`` of ``x2' = A_i x2 + b_i + eta_2i`` per channel (x, y, z, phi, theta, psi)."""
        kt_m = -self.k_t / self.mass
        return (kt_m, kt_m, kt_m, -self.k_c * self.arm_length / self.ix, -self.k_c * self.arm_length / self.iy,
                -self.k_c / self.iz)

    @cached_property
    def coupling(self) -> tuple[Value, Value, Value]:
        """``[(I_y - I_z)/I_x, (I_z - I_x)/I_y, (I_x - I_y)/I_z]``."""
        return ((self.iy - self.iz) / self.ix, (self.iz - self.ix) / self.iy, (self.ix - self.iy) / self.iz)

    def channel_inputs(self, u, angles) -> list[Value]:
        """Known input ``b_i`` of each channel from U (4) and angles (3).

        ``b_x = U1/m (c_phi s_theta c_psi + s_psi s_phi)`` (= u_x), likewise
        ``b_y``, ``b_z = U1/m c_phi c_theta - g``; ``b_phi = U2/I_x`` etc.
        """
        tx, ty, tz = thrust_direction(angles)
        a = u[0] / self.mass
        return [a * tx, a * ty, a * tz - self.gravity, u[1] / self.ix, u[2] / self.iy, u[3] / self.iz]

    def gyroscopic(self, rates) -> list[Value]:
        """The coupling accelerations ``(I_y - I_z) theta' psi' / I_x`` etc."""
        p, q, r = rates
        c = self.coupling
        return [c[0] * q * r, c[1] * p * r, c[2] * p * q]

    def lumped_disturbance(self, state, external) -> list[Value]:
        """The paper's eta_2: ``[F_d, tau_d + gyroscopic coupling]`` (6)."""
        gyro = self.gyroscopic(state[9:12])
        return [external[0], external[1], external[2], external[3] + gyro[0], external[4] + gyro[1],
                external[5] + gyro[2]]

    def derivative(self, state, u, external) -> list[Value]:
        """``dx/dt`` for inputs U (4) and external disturbance (6): ``x2' = A x2 + b + eta_2`` per channel.

        The same as ``A x2 + channel_inputs(U, angles) + lumped_disturbance``,
        written out in one function: it is the innermost loop of the simulator
        (four calls per RK4 step), with
        :func:`~quad_gpebo_control.frames.thrust_direction` written inline.
        """
        _, _, _, phi, theta, psi, vx, vy, vz, p, q, r = state
        sphi, cphi, stheta, ctheta, spsi, cpsi = sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi)
        a = self.drag
        c = self.coupling
        thrust = u[0] / self.mass
        cs = cphi * stheta
        return [vx, vy, vz, p, q, r,
                a[0] * vx + thrust * (cs * cpsi + spsi * sphi) + external[0],
                a[1] * vy + thrust * (cs * spsi - cpsi * sphi) + external[1],
                a[2] * vz + thrust * cphi * ctheta - self.gravity + external[2],
                a[3] * p + u[1] / self.ix + c[0] * q * r + external[3],
                a[4] * q + u[2] / self.iy + c[1] * p * r + external[4],
                a[5] * r + u[3] / self.iz + c[2] * p * q + external[5]]

    def hover_speed(self) -> Value:
        """Rotor speed that holds the vehicle still: ``4 C_T w^2 = m g``."""
        return (self.mass * self.gravity / (4.0 * self.c_t)) ** 0.5


def mixer(omega, body: RigidBody) -> list[Value]:
    """Rotor speeds w (4) [rad/s] -> U = [U1, U2, U3, U4], the paper's mixing.

    ``U1 = C_T sum s_i``, ``U2 = sqrt2/2 l C_T (-s1 + s2 + s3 - s4)``,
    ``U3 = sqrt2/2 l C_T (s1 - s2 + s3 - s4)``, ``U4 = C_m (s1 + s2 - s3 - s4)``
    with ``s_i = w_i |w_i|`` (``= w_i^2`` for the non-negative speeds of real rotors).
    """
    s1, s2, s3, s4 = (w * abs(w) for w in omega)
    lct = SQRT2_2 * body.arm_length * body.c_t
    return [body.c_t * (s1 + s2 + s3 + s4), lct * (-s1 + s2 + s3 - s4), lct * (s1 - s2 + s3 - s4),
            body.c_m * (s1 + s2 - s3 - s4)]
