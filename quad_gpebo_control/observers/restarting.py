"""ARGPEBO for long flights: two staggered instances, periodic restarts, smooth hand-over.

Why
---
The GPEBO's regressor is built from the dynamic extension started at ``t = 0``
(:mod:`.gpebo`). On a channel with drag, ``A < 0``, ``chi = e^{A t} -> 0`` and
``Delta`` decays like ``e^{2 A t}``, so the adaptation rate ``gamma Delta^2``
decays like ``e^{4 A t}``. On the position channels (``A = -k_t/m = -0.0175
1/s``, paper gains, 1 kHz) ``gamma Delta^2`` is ~1e12 1/s at 1 s, ~6e10 at 1
min, ~1 1/s at about 7 min and ~2e-6 1/s at 10 min. While ``gamma Delta^2 h
>> 1`` the estimate is ``Y / Delta`` at every sample and a disturbance change is
followed within the DREM filters' memory (``H_1``: ``1/b_1 ~ 0.14 s``); once it
is small the estimate is a first-order filter with time constant
``1/(gamma Delta^2)``: hours at minute 10, i.e. frozen.

The scheme
----------
Two :class:`~.gpebo.Gpebo` instances (slots). One *serves* (its estimate is the
output). Every ``T_r = restart_period`` seconds (samples ``k = j T_r / h``)
the other slot is *restarted* at the current measurement: the paper's initial
conditions at ``t_r`` (``eps = 0``, ``chi = 1``, ``Ichi = 0``, ``kappa = 0``,
``omega = lambda x1(t_r)``, ``eta_hat = 0``, ``nu = 1``), so its unknown
``eta_1 = x2(t_r) - eps(t_r) = x2(t_r)`` is estimated afresh together with
``eta_2``, with a regressor as rich as at take-off. The fresh instance runs
beside the serving one and is not used until its own finite time has passed,
``nu < 1 - rho`` on every channel (its ``xi`` equals ``eta`` from then on, for
a constant ``eta``; before, ``xi = eta_hat / rho`` is not an estimate). Then the
output is blended over ``handover`` seconds::

    x_hat = (1 - w) x_hat_old + w x_hat_new,      w = s^3 (10 - 15 s + 6 s^2),  s = (t - t_ready) / handover

(``smootherstep``: ``w``, ``w'``, ``w''`` continuous, ``0 <= w <= 1``), for the
velocity and the disturbance estimate of every channel. At ``s = 1`` the fresh
slot serves and the old one is idle until the next restart. The output is
therefore continuous through a hand-over: it moves from the old to the new
estimate at most ``1.875 |new - old| / handover`` per second, and as both are
converged estimates of the same signals, ``|new - old|`` is small.

Consequences: the serving instance is never older than ``T_r + t_c +
handover`` (``t_c``: a few ms), so ``gamma Delta^2`` stays above its value at
that age (~6e10 1/s for 60 s on the position channels); two instances run
during ``t_c + handover`` after each restart (the compute cost doubles then,
the worst case for a real-time budget); a restart also clears an overflowed
regressor (``A > 0`` channels, :attr:`.gpebo.Gpebo.overflowed`). A restart
that falls due while a hand-over is still in progress is skipped (the next
grid time is used). With ``handover = 0`` the output switches at once when the
fresh instance is ready. Chosen by ``gpebo.restart_period > 0``
(:func:`~quad_gpebo_control.observers.make_observer`); 0 (the paper, default)
uses the plain :class:`~.gpebo.Gpebo`.
"""

from __future__ import annotations

from .base import Estimate
from .gpebo import Gpebo

__all__ = ["RestartingGpebo", "smootherstep"]


def smootherstep(s: float) -> float:
    """``s^3 (10 - 15 s + 6 s^2)`` on [0, 1], 0 below and 1 above: C2 from 0 to 1."""
    if s <= 0.0:
        return 0.0
    if s >= 1.0:
        return 1.0
    return s * s * s * (10.0 + s * (-15.0 + 6.0 * s))


def _blend(old: Estimate, new: Estimate, w: float) -> Estimate:
    return Estimate(velocity=[a + w * (b - a) for a, b in zip(old.velocity, new.velocity)],
                    disturbance=[a + w * (b - a) for a, b in zip(old.disturbance, new.disturbance)])


def _of_serving(name: str, doc: str) -> property:
    """A read-only attribute of :class:`RestartingGpebo` that is the serving instance's attribute ``name``."""
    return property(lambda self: getattr(self.slots[self.serving], name), doc=doc)


class RestartingGpebo:
    """ARGPEBO restarted every ``restart_period`` with a smooth hand-over (module docstring).

    Same contract as :class:`~.gpebo.Gpebo` (floats or (B,) arrays): the
    restart schedule, readiness and blend weight depend on time only, so every
    run of a batch hands over at the same samples.

    Parameters
    ----------
    drag : 6 floats
        ``A_i`` per channel.
    params : GpeboParams
        ``restart_period`` (> 0) and ``handover`` [s] as well as the GPEBO gains.
    period : float
        Sample period h [s].
    """

    def __init__(self, drag, params, period: float):
        if not params.restart_period > 0.0:
            raise ValueError("RestartingGpebo needs restart_period > 0")
        self.period = float(period)
        self.params = params
        self.restart_samples = max(1, int(round(params.restart_period / self.period)))
        self.handover_samples = max(0, int(round(params.handover / self.period)))
        self.slots = [Gpebo(drag, params, period), Gpebo(drag, params, period)]
        self.rho = float(params.rho)

    def set_gains(self, gamma, rho: float) -> None:
        """Gains that may change at run time, for both instances."""
        self.rho = float(rho)
        for slot in self.slots:
            slot.set_gains(gamma, rho)

    # -- contract --------------------------------------------------------

    def reset(self, y) -> Estimate:
        """Start slot 0 from the first measurement ``y`` (6); slot 1 waits for the first restart."""
        self.k = 0
        self.serving = 0
        self.fresh: int | None = None
        self.ready_k: int | None = None
        self.next_restart = self.restart_samples
        self.restarts = 0
        self.weight = 0.0
        return self.slots[0].reset(y)

    def update(self, y, b0, b1) -> Estimate:
        self.k += 1
        old = self.slots[self.serving].update(y, b0, b1)
        if self.fresh is None:
            if self.k >= self.next_restart:
                self._restart(y)
            return old
        new = self.slots[self.fresh].update(y, b0, b1)
        if self.ready_k is None:
            if max(self.slots[self.fresh].nu) >= 1.0 - self.rho:
                return old  # before its finite time: not an estimate yet
            self.ready_k = self.k
        s = 1.0 if self.handover_samples == 0 else (self.k - self.ready_k) / self.handover_samples
        self.weight = smootherstep(s)
        if s >= 1.0:
            self.serving, self.fresh, self.ready_k, self.weight = self.fresh, None, None, 0.0
            return new
        return _blend(old, new, self.weight)

    def _restart(self, y) -> None:
        self.fresh = 1 - self.serving
        self.slots[self.fresh].reset(y)
        self.ready_k = None
        self.restarts += 1
        while self.next_restart <= self.k:  # skipped if a hand-over overran a grid time
            self.next_restart += self.restart_samples

    # -- diagnostics (of the serving instance) ----------------------------

    @property
    def phase(self) -> str:
        """'serving' (one instance), 'converging' (a fresh one before its finite time) or 'blending'."""
        if self.fresh is None:
            return "serving"
        return "converging" if self.ready_k is None else "blending"

    nu = _of_serving("nu", "The serving instance's ``nu`` (the finite-time weight's state) per channel.")
    delta_det = _of_serving("delta_det", "The serving instance's ``Delta`` per channel.")
    adaptation_rates = _of_serving("adaptation_rates", "``gamma Delta^2`` [1/s] of the serving instance "
                                   "(:func:`~.gpebo.adaptation_rate`).")
    overflowed = _of_serving("overflowed", "Whether the serving instance's ``gamma Delta^2 h`` overflowed, per "
                             "channel.")
