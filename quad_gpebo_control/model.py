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

F_d and tau_d enter as accelerations, exactly as printed.

Motors (not in the paper, whose rotors are instant): each rotor speed follows its command
``w_cmd`` through a first-order lag of time constant ``tau_m`` (``model.motor_time_constant``)::

    w_i' = (w_cmd,i - w_i) / tau_m

With the command held over a step of length ``h`` (zero-order hold) its exact solution is
:func:`motor_step`, ``w(t + s) = w_cmd + (w(t) - w_cmd) exp(-s / tau_m)`` (:func:`motor_decay`);
``tau_m = 0`` is the paper's instant rotors, ``w = w_cmd``, by an explicit branch.

Rotor mixing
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

from .frames import thrust_axis
from .numerics import Value, cos, sin

__all__ = ["RigidBody", "mixer", "rotor_mix", "motor_decay", "motor_rate", "motor_step", "hover_speed",
           "drag_coefficients", "coupling_coefficients", "channel_inputs", "lumped_disturbance", "accelerations",
           "SQRT2_2"]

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
    motor_time_constant: float = 0.0  # tau_m [s]; 0: instant rotors (the paper)

    @classmethod
    def from_params(cls, p) -> "RigidBody":
        """From a ModelParams (or any object with its fields; ``inertia`` is (I_x, I_y, I_z))."""
        ix, iy, iz = p.inertia
        return cls(p.mass, p.gravity, ix, iy, iz, p.arm_length, p.k_t, p.k_c, p.c_t, p.c_m,
                   float(getattr(p, "motor_time_constant", 0.0)))

    @cached_property
    def drag(self) -> tuple[Value, ...]:
        """``A_i`` of ``x2' = A_i x2 + b_i + eta_2i`` per channel (x, y, z, phi, theta, psi)."""
        return drag_coefficients(self.mass, self.ix, self.iy, self.iz, self.arm_length, self.k_t, self.k_c)

    @cached_property
    def coupling(self) -> tuple[Value, Value, Value]:
        """``[(I_y - I_z)/I_x, (I_z - I_x)/I_y, (I_x - I_y)/I_z]``."""
        return coupling_coefficients(self.ix, self.iy, self.iz)

    def channel_inputs(self, u, angles) -> list[Value]:
        """Known input ``b_i`` of each channel from U (4) and angles (3) (:func:`channel_inputs`)."""
        phi, theta, psi = angles
        trig = (sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi))
        return list(channel_inputs(u[0], u[1], u[2], u[3], trig, self.mass, self.gravity, self.ix, self.iy,
                                   self.iz))

    def gyroscopic(self, rates) -> list[Value]:
        """The coupling accelerations ``(I_y - I_z) theta' psi' / I_x`` etc."""
        p, q, r = rates
        c = self.coupling
        return [c[0] * q * r, c[1] * p * r, c[2] * p * q]

    def lumped_disturbance(self, state, external) -> list[Value]:
        """The paper's eta_2 (:func:`lumped_disturbance`) at ``state`` (12)."""
        return list(lumped_disturbance(external, state[9], state[10], state[11], self.coupling))

    def derivative(self, state, u, external) -> list[Value]:
        """``dx/dt`` for inputs U (4) and external disturbance (6) (:func:`accelerations`)."""
        _, _, _, phi, theta, psi, vx, vy, vz, p, q, r = state
        return [vx, vy, vz, p, q, r, *accelerations(phi, theta, psi, vx, vy, vz, p, q, r, u[0] / self.mass,
                                                    u[1] / self.ix, u[2] / self.iy, u[3] / self.iz, self.drag,
                                                    self.coupling, self.gravity, external)]

    def hover_speed(self) -> Value:
        """Rotor speed that holds the vehicle still (:func:`hover_speed`)."""
        return hover_speed(self.mass, self.gravity, self.c_t)


def drag_coefficients(mass: Value, ix: Value, iy: Value, iz: Value, arm_length: Value, k_t: Value,
                      k_c: Value) -> tuple[Value, ...]:
    """``A_i`` of ``x2' = A_i x2 + b_i + eta_2i`` per channel (x, y, z, phi, theta, psi):
    ``-k_t/m`` (3), ``-k_c l / I_x``, ``-k_c l / I_y``, ``-k_c / I_z``."""
    kt_m = -k_t / mass
    return (kt_m, kt_m, kt_m, -k_c * arm_length / ix, -k_c * arm_length / iy, -k_c / iz)


def coupling_coefficients(ix: Value, iy: Value, iz: Value) -> tuple[Value, Value, Value]:
    """The gyroscopic coupling ``[(I_y - I_z)/I_x, (I_z - I_x)/I_y, (I_x - I_y)/I_z]``."""
    return (iy - iz) / ix, (iz - ix) / iy, (ix - iy) / iz


def channel_inputs(u1: Value, u2: Value, u3: Value, u4: Value, trig, mass: Value, gravity: Value, ix: Value,
                   iy: Value, iz: Value) -> tuple[Value, ...]:
    """Known input ``b_i`` of each channel (6) from ``U1..U4`` and the attitude's
    :func:`~quad_gpebo_control.frames.attitude_trig` values ``trig``.

    ``b_x = U1/m (c_phi s_theta c_psi + s_psi s_phi)`` (= u_x), likewise ``b_y``,
    ``b_z = U1/m c_phi c_theta - g`` (:func:`~quad_gpebo_control.frames.thrust_axis`); ``b_phi = U2/I_x`` etc.
    """
    tx, ty, tz = thrust_axis(trig)
    a = u1 / mass
    return (a * tx, a * ty, a * tz - gravity, u2 / ix, u3 / iy, u4 / iz)


def lumped_disturbance(external, p: Value, q: Value, r: Value, coupling) -> tuple[Value, ...]:
    """The paper's eta_2: ``[F_d, tau_d + gyroscopic coupling]`` (6); ``coupling`` = :attr:`RigidBody.coupling`."""
    return (external[0], external[1], external[2], external[3] + coupling[0] * q * r,
            external[4] + coupling[1] * p * r, external[5] + coupling[2] * p * q)


def accelerations(phi: Value, theta: Value, psi: Value, vx: Value, vy: Value, vz: Value, p: Value, q: Value,
                  r: Value, thrust: Value, a_phi: Value, a_theta: Value, a_psi: Value, drag, coupling,
                  gravity: Value, external) -> tuple[Value, ...]:
    """``x2' = A x2 + b + eta_2`` per channel (6): the module docstring's model.

    ``thrust = U1/m``, ``a_phi = U2/I_x``, ``a_theta = U3/I_y``, ``a_psi = U4/I_z``; ``drag`` (6) and
    ``coupling`` (3) as :attr:`RigidBody.drag` and :attr:`RigidBody.coupling`, ``external`` the 6 disturbance
    accelerations. The same as ``A x2 + channel_inputs + lumped_disturbance``, written out in one function
    (the simulator's innermost loop, four calls per RK4 step) with the thrust axis inline.
    """
    sphi, cphi, stheta, ctheta, spsi, cpsi = sin(phi), cos(phi), sin(theta), cos(theta), sin(psi), cos(psi)
    cs = cphi * stheta
    return (drag[0] * vx + thrust * (cs * cpsi + spsi * sphi) + external[0],
            drag[1] * vy + thrust * (cs * spsi - cpsi * sphi) + external[1],
            drag[2] * vz + thrust * cphi * ctheta - gravity + external[2],
            drag[3] * p + a_phi + coupling[0] * q * r + external[3],
            drag[4] * q + a_theta + coupling[1] * p * r + external[4],
            drag[5] * r + a_psi + coupling[2] * p * q + external[5])


def rotor_mix(w1: Value, w2: Value, w3: Value, w4: Value, arm_length: Value, c_t: Value,
              c_m: Value) -> tuple[Value, Value, Value, Value]:
    """Rotor speeds w1..w4 [rad/s] -> (U1, U2, U3, U4), the paper's mixing.

    ``U1 = C_T sum s_i``, ``U2 = sqrt2/2 l C_T (-s1 + s2 + s3 - s4)``,
    ``U3 = sqrt2/2 l C_T (s1 - s2 + s3 - s4)``, ``U4 = C_m (s1 + s2 - s3 - s4)``
    with ``s_i = w_i |w_i|`` (``= w_i^2`` for the non-negative speeds of real rotors). Operators only: floats,
    (B,) arrays, and compiled by the kernels.
    """
    s1, s2, s3, s4 = w1 * abs(w1), w2 * abs(w2), w3 * abs(w3), w4 * abs(w4)
    lct = SQRT2_2 * arm_length * c_t
    return (c_t * (s1 + s2 + s3 + s4), lct * (-s1 + s2 + s3 - s4), lct * (s1 - s2 + s3 - s4),
            c_m * (s1 + s2 - s3 - s4))


def mixer(omega, body: RigidBody) -> list[Value]:
    """Rotor speeds w (4) [rad/s] -> U = [U1, U2, U3, U4] (:func:`rotor_mix`)."""
    return list(rotor_mix(omega[0], omega[1], omega[2], omega[3], body.arm_length, body.c_t, body.c_m))


def hover_speed(mass: Value, gravity: Value, c_t: Value) -> Value:
    """Rotor speed that holds the vehicle still: ``4 C_T w^2 = m g``, ``w = (m g / (4 C_T))^(1/2)``."""
    return (mass * gravity / (4.0 * c_t)) ** 0.5


def motor_decay(h: float, tau_m: float) -> float:
    """``exp(-h / tau_m)``: what is left after ``h`` seconds of a rotor speed's distance to its command.

    ``tau_m = 0`` (instant rotors) gives 0 by an explicit branch (no division).
    """
    if tau_m == 0.0:
        return 0.0
    return math.exp(-h / tau_m)


def motor_rate(w: Value, w_cmd: Value, tau_m: float) -> Value:
    """``w' = (w_cmd - w) / tau_m``, the motor model itself (for a loop that integrates it with the body, as the
    continuous loop does); ``tau_m > 0`` (the caller branches on instant rotors)."""
    return (w_cmd - w) / tau_m


def motor_step(w: Value, w_cmd: Value, decay: float) -> Value:
    """The motor ``w' = (w_cmd - w) / tau_m`` stepped exactly over ``h`` with ``w_cmd`` held (module docstring).

    ``w(t + h) = w_cmd + (w(t) - w_cmd) decay``, ``decay`` = :func:`motor_decay` ``(h, tau_m)``. The exact
    zero-order-hold step for any ``h / tau_m`` (RK4 of the same ODE is unstable beyond ``h / tau_m = 2.79``),
    and equal to ``w_cmd`` for ``decay = 0``. Operators only: floats, (B,) arrays, and compiled by the kernels.
    """
    return w_cmd + (w - w_cmd) * decay
