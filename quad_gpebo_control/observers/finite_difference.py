"""No observer: the plain NFTSM baseline.

Velocity is the backward difference of the measured pose,
``x2_hat(t_k) = (x1(t_k) - x1(t_{k-1})) / h`` (zero at the first sample), and
no disturbance is estimated (``eta_2_hat = 0``). This is what a controller
without an observer can do when velocity is not measured: noise-free here,
it is the true velocity at the middle of the last period.
"""

from __future__ import annotations

from .base import Estimate

__all__ = ["FiniteDifference"]


class FiniteDifference:
    def __init__(self, drag, params, period: float):
        self.period = float(period)

    def set_gains(self, *args) -> None:  # nothing to tune
        pass

    def reset(self, y) -> Estimate:
        self.y = list(y)
        zero = [0.0 * v for v in y]
        return Estimate(velocity=zero, disturbance=list(zero))

    def update(self, y, b0, b1) -> Estimate:
        velocity = [(a - b) / self.period for a, b in zip(y, self.y)]
        self.y = list(y)
        return Estimate(velocity=velocity, disturbance=[0.0 * v for v in y])
