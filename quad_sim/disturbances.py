"""The plant's external disturbance: F_d and tau_d (three axes each) as functions of time.

:func:`external_disturbance` builds them from a
:class:`~quad_gpebo_control.params.DisturbanceParams`, each axis a gain times
a piecewise profile (:mod:`quad_gpebo_control.profiles`: the pieces and their
grammar). Both enter the model as accelerations.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from quad_gpebo_control.profiles import Piecewise, profile_from_params

__all__ = ["ExternalDisturbance", "external_disturbance"]


@dataclass(frozen=True)
class ExternalDisturbance:
    """F_d (m/s^2, world x, y, z) and tau_d (rad/s^2 on phi, theta, psi) as functions of time."""

    force: Piecewise
    force_gain: tuple[float, float, float]
    torque: Piecewise
    torque_gain: tuple[float, float, float]

    def __call__(self, t: float) -> list[float]:
        """``[F_dx, F_dy, F_dz, tau_dphi, tau_dtheta, tau_dpsi]`` at time ``t`` (float)."""
        f = self.force(t)
        tau = self.torque(t)
        g, h = self.force_gain, self.torque_gain
        return [g[0] * f, g[1] * f, g[2] * f, h[0] * tau, h[1] * tau, h[2] * tau]

    def sample(self, t: np.ndarray) -> np.ndarray:
        """Vectorised over times: shape ``(len(t), 6)``."""
        t = np.asarray(t, dtype=float)
        f = self.force(t)
        tau = self.torque(t)
        return np.stack([f * self.force_gain[0], f * self.force_gain[1], f * self.force_gain[2],
                         tau * self.torque_gain[0], tau * self.torque_gain[1], tau * self.torque_gain[2]], axis=-1)


def external_disturbance(params) -> ExternalDisturbance:
    """Build F_d and tau_d from a :class:`~quad_gpebo_control.params.DisturbanceParams`."""
    return ExternalDisturbance(profile_from_params(params.force.starts, params.force.pieces), params.force.gain,
                               profile_from_params(params.torque.starts, params.torque.pieces), params.torque.gain)
