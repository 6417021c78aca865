"""Second-order command filter for the desired roll and pitch.

The paper computes ``phi_d`` and ``theta_d`` from the position loop but does
not say how their derivatives ``phi_d'``, ``phi_d''``, ``theta_d'``,
``theta_d''`` (needed by the attitude control laws) are obtained. We pass the
raw angles ``phi_c`` through a critically damped (by default) second-order
filter and use its state as the reference::

    phi_d'' = w_n^2 (phi_c - phi_d) - 2 zeta w_n phi_d'

so ``phi_d`` is smooth and its first two derivatives exist and are exact for
the filtered signal. Stepped exactly (matrix exponential, raw command held
over the step). ``w_n`` and ``zeta`` are parameters (``command_filter.*``).
"""

from __future__ import annotations

import numpy as np

from .numerics import foh_discretise

__all__ = ["CommandFilter"]


class CommandFilter:
    """Filters several commands (floats or (B,) arrays), all with the same ``w_n``, ``zeta``.

    The command given at ``t_k`` is held over the step that ends at ``t_k``
    (an implicit step), so the filter adds no sample of delay.
    """

    def __init__(self, natural_frequency: float, damping: float, period: float):
        self.wn, self.zeta = float(natural_frequency), float(damping)
        a = np.array([[0.0, 1.0], [-self.wn ** 2, -2.0 * self.zeta * self.wn]])
        b = np.array([[0.0], [self.wn ** 2]])
        phi, g0, g1 = foh_discretise(a, b, period)
        self.phi = phi.tolist()
        self.gamma = (g0 + g1)[:, 0].tolist()  # zero-order hold: u0 == u1
        self.state: list[list] | None = None  # per command: [value, rate]

    def reset(self, commands) -> None:
        self.state = [[c, 0.0 * c] for c in commands]

    def update(self, commands) -> tuple[list, list, list]:
        """Advance one step toward ``commands``; returns values, rates, accelerations."""
        if self.state is None:
            self.reset(commands)
        else:
            (p00, p01), (p10, p11) = self.phi
            g0, g1 = self.gamma
            self.state = [[p00 * v + p01 * r + g0 * c, p10 * v + p11 * r + g1 * c]
                          for (v, r), c in zip(self.state, commands)]
        w2, zw = self.wn ** 2, 2.0 * self.zeta * self.wn
        values = [v for v, _ in self.state]
        rates = [r for _, r in self.state]
        accels = [w2 * (c - v) - zw * r for (v, r), c in zip(self.state, commands)]
        return values, rates, accels
