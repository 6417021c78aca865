"""Linear extended state observer (ESO), one per channel: the CNFTSM+ESO baseline.

For ``x1' = x2``, ``x2' = A x2 + b + eta_2`` with ``eta_2`` taken as a third,
slowly varying state::

    x1_hat' = x2_hat + l1 (x1 - x1_hat)
    x2_hat' = A x2_hat + b + x3_hat + l2 (x1 - x1_hat)
    x3_hat' = l3 (x1 - x1_hat)

with bandwidth parameterisation ``l1 = 3 w_o``, ``l2 = 3 w_o^2``, ``l3 = w_o^3``
(all error poles at ``-w_o``; Gao, "Scaling and bandwidth-parameterization
based controller tuning", ACC 2003). The known drag ``A`` and input ``b`` are
used, as the GPEBO uses them. Stepped exactly (the observer is linear in
``[b, x1]``) by :class:`~.base.LinearFilterBank`, so large bandwidths stay
stable at the sample rate.
"""

from __future__ import annotations

import numpy as np

from ..numerics import foh_discretise
from .base import Estimate, LinearStep

__all__ = ["Eso"]


def eso_matrices(a: float, bandwidth: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A_c, B_c)`` for state ``[x1_hat, x2_hat, x3_hat]`` and inputs ``[b, x1]``."""
    w = bandwidth
    l1, l2, l3 = 3 * w, 3 * w * w, w ** 3
    ac = np.array([[-l1, 1.0, 0.0], [-l2, a, 1.0], [-l3, 0.0, 0.0]])
    bc = np.array([[0.0, l1], [1.0, l2], [0.0, l3]])
    return ac, bc


class Eso:
    """Linear ESO over six channels, for one run (floats) or a batch ((B,) arrays)."""

    def __init__(self, drag, params, period: float):
        self.period = float(period)
        self.drag = [float(a) for a in drag]
        self.set_gains(params.bandwidth)

    def set_gains(self, bandwidth) -> None:
        """Change the bandwidth (run time); the state is kept."""
        self.bandwidth = tuple(float(w) for w in bandwidth)
        self.steps = [LinearStep(*foh_discretise(*eso_matrices(a, w), self.period))
                      for a, w in zip(self.drag, self.bandwidth)]

    def reset(self, y) -> Estimate:
        zero = 0.0 * y[0]
        self.z = [[y[i], zero, zero] for i in range(6)]
        self.y = list(y)
        return self.output()

    def update(self, y, b0, b1) -> Estimate:
        self.z = [self.steps[i](self.z[i], (b0[i], self.y[i]), (b1[i], y[i])) for i in range(6)]
        self.y = list(y)
        return self.output()

    def output(self) -> Estimate:
        return Estimate(velocity=[z[1] for z in self.z], disturbance=[z[2] for z in self.z])
