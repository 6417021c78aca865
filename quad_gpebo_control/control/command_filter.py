"""Second-order command filter for the desired roll and pitch.

The paper computes ``phi_d`` and ``theta_d`` from the position loop but does
not say how their derivatives ``phi_d'``, ``phi_d''``, ``theta_d'``,
``theta_d''`` (needed by the attitude control laws) are obtained. We pass the
raw angles ``phi_c`` through a critically damped (by default) second-order
filter and use its state as the reference::

    phi_d'' = w_n^2 (phi_c - phi_d) - 2 zeta w_n phi_d'

so ``phi_d`` is smooth and its first two derivatives exist and are exact for
the filtered signal. ``w_n`` and ``zeta`` are parameters (``command_filter.*``).

Start (``command_filter.start``)
--------------------------------
* ``attitude``: ``phi_d(t_0)``, ``theta_d(t_0)`` = the measured roll and pitch,
  rates zero (a filter whose integrators start where the vehicle is: no
  step in the attitude error when the controller starts);
* ``command``: they start at the first command ``phi_c(t_0)``, ``theta_c(t_0)``,
  rates zero.

Discretisation (a linear map, coefficients computed once)
---------------------------------------------------------
With state ``s = [phi_d, phi_d']`` and the command ``c_k`` computed at ``t_k``::

    s_k = Phi s_{k-1} + Gamma0 c_{k-1} + Gamma1 c_k
    outputs at t_k: phi_d = s_k[0], phi_d' = s_k[1], phi_d'' = w_n^2 (c_k - s_k[0]) - 2 zeta w_n s_k[1]

All three schemes are exact steps of the ODE for some input over
``[t_{k-1}, t_k]``; they differ in which:

* ``zoh`` (default): ``c_{k-1}`` held over ``[t_{k-1}, t_k]`` (``Gamma1 = 0``): the
  exact samples of the continuous filter driven by the sampled, held
  command, i.e. value, rate and acceleration are those of one continuous
  filter at ``t_k`` (the acceleration at ``t_k^+``, once ``c_k`` applies);
* ``foh``: ``c`` linear from ``c_{k-1}`` to ``c_k`` (first-order hold);
* ``implicit``: ``c_k`` held over ``[t_{k-1}, t_k]``
  (``Gamma0 = 0``), i.e. the command applied one period before it was computed.

``quad-gpebo experiment --discretisation`` measures what each costs.
"""

from __future__ import annotations

import numpy as np

from ..numerics import foh_discretise
from ..params.schema import FILTER_SCHEMES, FILTER_STARTS

__all__ = ["CommandFilter", "filter_map"]


def filter_map(natural_frequency: float, damping: float, period: float,
               scheme: str = "zoh") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(Phi (2, 2), Gamma0 (2,), Gamma1 (2,))`` of ``s_k = Phi s_{k-1} + Gamma0 c_{k-1} + Gamma1 c_k``."""
    if scheme not in FILTER_SCHEMES:
        raise ValueError(f"unknown command-filter scheme {scheme!r}; choose from {', '.join(FILTER_SCHEMES)}")
    wn, zeta = float(natural_frequency), float(damping)
    a = np.array([[0.0, 1.0], [-wn ** 2, -2.0 * zeta * wn]])
    b = np.array([[0.0], [wn ** 2]])
    phi, g0, g1 = foh_discretise(a, b, period)
    g0, g1 = g0[:, 0], g1[:, 0]
    if scheme == "zoh":
        g0, g1 = g0 + g1, np.zeros(2)
    elif scheme == "implicit":
        g0, g1 = np.zeros(2), g0 + g1
    return phi, g0, g1


class CommandFilter:
    """Filters several commands (floats or (B,) arrays), all with the same ``w_n``, ``zeta``.

    Parameters
    ----------
    natural_frequency, damping : float
        ``w_n`` [rad/s], ``zeta``.
    period : float
        Sample period [s].
    start : {'attitude', 'command'}
        Initial state (module docstring).
    scheme : {'zoh', 'foh', 'implicit'}
        Discretisation (module docstring).
    """

    def __init__(self, natural_frequency: float, damping: float, period: float, start: str = "command",
                 scheme: str = "zoh"):
        if start not in FILTER_STARTS:
            raise ValueError(f"unknown command-filter start {start!r}; choose from {', '.join(FILTER_STARTS)}")
        self.wn, self.zeta = float(natural_frequency), float(damping)
        self.start, self.scheme = start, scheme
        phi, g0, g1 = filter_map(natural_frequency, damping, period, scheme)
        self.phi, self.gamma0, self.gamma1 = phi.tolist(), g0.tolist(), g1.tolist()
        self.state: list[list] | None = None  # per command: [value, rate]
        self.previous: list | None = None  # the commands of the previous call

    def reset(self, commands, attitude=None) -> None:
        """Start (rate zero) at ``attitude`` if the start is 'attitude' (and it is given), else at ``commands``."""
        origin = attitude if self.start == "attitude" and attitude is not None else commands
        self.state = [[v + 0.0 * c, 0.0 * c] for v, c in zip(origin, commands)]
        self.previous = list(commands)

    def update(self, commands, attitude=None) -> tuple[list, list, list]:
        """Advance one step to the commands at ``t_k``; returns values, rates, accelerations at ``t_k``.

        ``attitude`` (the measured angles, same order) is used only at the first call.
        """
        if self.state is None:
            self.reset(commands, attitude)
        else:
            (p00, p01), (p10, p11) = self.phi
            a0, a1 = self.gamma0
            b0, b1 = self.gamma1
            self.state = [[p00 * v + p01 * r + a0 * cp + b0 * c, p10 * v + p11 * r + a1 * cp + b1 * c]
                          for (v, r), cp, c in zip(self.state, self.previous, commands)]
            self.previous = list(commands)
        w2, zw = self.wn ** 2, 2.0 * self.zeta * self.wn
        values = [v for v, _ in self.state]
        rates = [r for _, r in self.state]
        accels = [w2 * (c - v) - zw * r for (v, r), c in zip(self.state, commands)]
        return values, rates, accels
