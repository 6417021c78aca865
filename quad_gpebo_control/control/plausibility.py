"""Is the vehicle answering its commands? Estimated disturbance torques beyond what the rotors can give.

The rotors of a limited vehicle can give at most the angular accelerations
(the authority, per attitude channel)::

    alpha_phi   = sqrt2 l C_T w_max^2 / I_x      (two rotors at w_max, two stopped)
    alpha_theta = sqrt2 l C_T w_max^2 / I_y
    alpha_psi   = 2 C_m w_max^2 / I_z

A vehicle that flies cannot be meeting a lumped disturbance torque larger than
that (the rotors could not reject it): an estimate ``|eta_2i| > alpha_i``
means the model of the vehicle is wrong, and a wrong rotor order or spin
direction is the common cause -- the vehicle answers some commanded torque
``b`` with ``-b``, so the observer sees ``eta_2 ~ -2 b``, which passes
``alpha`` as soon as the attitude loop saturates. On the shipped real vehicles
in the paper's schedule the estimate stays below 0.4 alpha (measured, 50 s,
CNFTSM+ARGPEBO and CNFTSM+ESO).

:class:`AuthorityCheck` trips after ``steps`` consecutive estimates beyond the
authority on any attitude channel. It needs a disturbance estimate (ARGPEBO,
ESO; NFTSM has none) and limited rotors (signed rotors have no authority
bound: the check is off).
"""

from __future__ import annotations

import math
from typing import Sequence

__all__ = ["authority", "AuthorityCheck", "AXES"]

AXES = ("roll", "pitch", "yaw")


def authority(model, rotor_speed_max: float) -> tuple[float, float, float]:
    """Largest angular accelerations [rad/s^2] the rotors give about x, y, z (module docstring)."""
    ix, iy, iz = model.inertia
    w2 = rotor_speed_max * rotor_speed_max
    lift = math.sqrt(2.0) * model.arm_length * model.c_t * w2
    return lift / ix, lift / iy, 2.0 * model.c_m * w2 / iz


class AuthorityCheck:
    """Counts estimates beyond the rotors' authority; :meth:`update` returns the fault text when it trips.

    Parameters
    ----------
    limits : 3 floats, or None
        :func:`authority` of the vehicle; ``None`` (signed rotors): the check is off.
    steps : int
        Consecutive estimates beyond the authority that trip it.
    """

    def __init__(self, limits: Sequence[float] | None, steps: int = 10):
        self.limits = None if limits is None else tuple(float(a) for a in limits)
        self.steps = int(steps)
        self.run = 0  # consecutive estimates beyond the authority
        self.count = 0  # estimates beyond the authority, in all
        self.tripped = False

    def update(self, disturbance: Sequence[float]) -> str | None:
        """Feed one estimate ``eta_2`` (6); the fault text the first time the check trips, else None."""
        if self.limits is None:
            return None
        worst, axis = 0.0, 0
        for i in range(3):
            ratio = abs(disturbance[3 + i]) / self.limits[i]
            if ratio > worst:
                worst, axis = ratio, i
        if not worst > 1.0:  # NaN counts as within (non-finite estimates are refused elsewhere)
            self.run = 0
            return None
        self.count += 1
        self.run += 1
        if self.run < self.steps or self.tripped:
            return None
        self.tripped = True
        return (f"the estimated disturbance torque on {AXES[axis]} is {worst:.2g} x what the rotors can give "
                f"({self.limits[axis]:.3g} rad/s^2) for {self.run} steps: the vehicle answers against its "
                "commands -- check the rotor order and spin directions (rotors.order, docs/vehicles.md)")
