"""Adaptive reduced-order GPEBO (ARGPEBO), all six channels.

Implements the paper's "Design of Adaptive Reduced-Order GPEBO" for every
channel ``i`` of the form ``x1' = C x2``, ``x2' = A x2 + b + B eta_2``
(``B = C = 1``; ``A`` is the channel's drag, :attr:`quad_gpebo_control.model.RigidBody.drag`).

Dynamic extension and LRE
-------------------------
::

    eps'  = A eps + b,            eps(0) = 0
    chi'  = A chi,                chi(0) = 1         (chi_A)
    Ichi' = chi,                  Ichi(0) = 0        (int_0^t chi_A)
    x2    = chi eta_1 + B eta_2 Ichi + eps           (eta_1 = x2(0))
    kappa' = -lam kappa + lam [C chi, C B Ichi],     kappa(0) = 0
    omega' = -lam omega + lam (lam x1 + C eps),      omega(0) = lam x1(0)
    q      = lam x1 - omega = kappa^T eta             (LRE)

DREM
----
``H_j(s) = a_j / (s + b_j)``, ``q_f = H q`` (2,) and ``kappa_f = H kappa^T``
(2 x 2), so ``q_f = kappa_f eta``; then::

    r'     = -lam r + kappa_f^T q_f,          delta' = -lam delta + kappa_f^T kappa_f
    Y      = adj(delta) r,                    Delta  = det(delta)        => Y = Delta eta
    eta'   = -gamma Delta (Delta eta_hat - Y),   nu' = -gamma Delta^2 nu,   nu(0) = 1
    w_c    = 1 - rho if nu > 1 - rho else nu
    xi     = (eta_hat - w_c eta_hat(0)) / (1 - w_c)
    x2_hat = chi xi_1 + B xi_2 Ichi + eps,       eta_2_hat = xi_2

Under interval excitation ``int_0^t_c Delta^2 >= -ln(1 - rho)/gamma``,
``xi = eta`` for ``t >= t_c`` (finite-time convergence).

Structure used for speed (same equations)
-----------------------------------------
``chi, Ichi, kappa, kappa_f, delta, Delta, nu`` depend on time only, not on
the measurements: :class:`DremRegressor` steps them once per channel
parameter set, shared by every run of a batch (and by channels with equal
parameters). Per run remain ``eps, omega, q_f`` (linear in ``b``, ``x1``),
``r``, ``eta_hat``.

Discretisation (exact, or exact for inputs linear over a step)
-------------------------------------------------------------
* ``chi, Ichi, kappa, kappa_f`` form an autonomous linear system: stepped by
  its matrix exponential, exactly.
* ``eps, omega, q_f`` are linear in ``[b, x1]``: stepped exactly for inputs
  linear over the step (first-order hold; exact for the held ``b`` of the
  attitude channels). With ``lam = 500`` and ``b_2 = 2000`` (time constants
  2 ms and 0.5 ms against a 1 ms sample) an explicit integrator would be
  unstable.
* ``r``, ``delta``: linear filters of products, stepped exactly for products
  linear over the step; ``substeps`` refines this (convergence is tested).
* ``Delta`` grows to ~1e6-1e7 and ``gamma Delta^2`` to ~1e12 1/s within a
  second, so the update law is stepped *exactly* with ``Delta`` and ``Y`` held
  over the step: with ``g = -expm1(-gamma Delta^2 h)``::

      eta_hat <- (1 - g) eta_hat + (g / Delta) Y,      nu <- (1 - g) nu

  i.e. ``eta_hat = Y / Delta`` once ``gamma Delta^2 h >> 1``, never overshooting.

Numerical guards
----------------
* ``Delta -> 0`` (:func:`adaptation_step`): ``g / Delta -> gamma Delta h`` (the
  limit, no division) for ``|Delta| < 1e-150``; at ``Delta = 0`` nothing adapts.
* ``gamma Delta^2 h`` overflowing (finite ``|Delta| > ~1e154``): ``g = 1``, the
  exact limit, so ``eta_hat = Y / Delta``.
* Overflow in the regressor or the per-run filters. ``chi = e^{A t}`` grows
  without bound on a channel with ``A > 0`` (``Ichi``, ``kappa``, ``kappa_f``
  grow like ``chi``, ``delta`` like ``chi^2``, ``Delta`` like ``chi^4``, until
  ``inf - inf = nan``), and an extreme run (a pose of 1e300) overflows
  ``omega``, ``q_f``, ``r`` and so ``Y``. Then: a non-finite ``Delta`` gives
  ``g = 0`` (no adaptation, ``nu`` kept); an update of ``eta_hat`` that is not
  finite is skipped, for that run only (the last finite ``eta_hat`` is held);
  an output (``x2_hat``, ``eta_2_hat``) that is not finite is replaced by the
  channel's last finite output, again per run. Estimates therefore never
  become NaN, but after such an overflow they are frozen, i.e. wrong:
  :attr:`Gpebo.overflowed` says which channels' regressors have left the
  float range (a restart, :mod:`.restarting`, starts them afresh).

Long flights
------------
For ``A < 0`` (drag) the regressor dies out instead: ``chi -> 0``, ``Ichi ->
1/|A|`` and ``Delta`` decays like ``e^{2 A t}``. On the position channels
(``A = -k_t/m = -0.0175 1/s``) ``gamma Delta^2`` is ~1e12 1/s at 1 s, ~1 1/s
at ~7 min and ~2e-6 1/s at 10 min: the estimate stops following disturbance
changes. :class:`~.restarting.RestartingGpebo` (``gpebo.restart_period > 0``)
restarts the extension periodically.
"""

from __future__ import annotations

import math

import numpy as np

from ..numerics import all_finite, expm, foh_discretise, scalar_foh_weights
from .base import Estimate, LinearStep

__all__ = ["Gpebo", "DremRegressor", "adaptation_step", "drem_step", "lre_update", "adaptation_rate",
           "AdaptationHealth", "HEALTH_THRESHOLD"]

_TINY_DELTA = 1e-150


class DremRegressor:
    """The measurement-independent half of one channel's ARGPEBO.

    Holds ``chi, Ichi, kappa (2), kappa_f (2x2)`` and ``delta (2x2)``, and
    ``Delta = det(delta)``, for the current sample.
    """

    def __init__(self, a: float, lam: float, a1: float, b1: float, a2: float, b2: float, h: float):
        # autonomous state z = [chi, Ichi, k1, k2, kf11, kf12, kf21, kf22]
        m = np.zeros((8, 8))
        m[0, 0] = a
        m[1, 0] = 1.0
        m[2, 2], m[2, 0] = -lam, lam
        m[3, 3], m[3, 1] = -lam, lam
        for row, (gain, pole) in enumerate(((a1, b1), (a2, b2))):
            for col in range(2):
                k = 4 + 2 * row + col
                m[k, k], m[k, 2 + col] = -pole, gain
        self._advance = LinearStep(expm(m * h))
        self.weights = scalar_foh_weights(lam, h)
        self.restart()

    def restart(self) -> None:
        """The paper's initial conditions (``chi = 1``, all else 0), keeping the compiled step."""
        self.z = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]
        self.delta = [0.0, 0.0, 0.0]  # d11, d12 (= d21), d22
        self.products = [0.0, 0.0, 0.0]
        self.det = 0.0

    def step(self) -> None:
        """Advance one (sub)step of length h (:func:`drem_step` after the exact step of ``z``)."""
        self.z = z = self._advance(self.z)
        delta, products, self.det = drem_step((z[4], z[5], z[6], z[7]), self.delta, self.products, self.weights)
        self.delta, self.products = list(delta), list(products)

    @property
    def kappa_f(self) -> tuple[float, float, float, float]:
        return self.z[4], self.z[5], self.z[6], self.z[7]

    @property
    def overflowed(self) -> bool:
        """True once a signal has left the float range (``A > 0`` channels, long enough)."""
        return not (math.isfinite(self.det) and all(math.isfinite(v) for v in self.z)
                    and all(math.isfinite(v) for v in self.delta))


def drem_step(kappa_f, delta, products, weights) -> tuple:
    """The DREM part of one regressor (sub)step, after ``kappa_f`` has stepped.

    ``P = kappa_f^T kappa_f`` (entries ``p11, p12, p22``, symmetric), ``delta`` its filtered value
    (``delta' = -lam delta + P``, stepped exactly for ``P`` linear over the step: ``delta <- phi delta + c0 P_prev
    + c1 P`` with ``weights`` = ``(phi, c0, c1)``), and ``Delta = det(delta)``.

    Parameters
    ----------
    kappa_f : 4 values
        ``(kf11, kf12, kf21, kf22)`` at the end of the step.
    delta, products : 3 values each
        ``(d11, d12, d22)`` and ``P`` at the start of the step.
    weights : (phi, c0, c1)

    Returns
    -------
    delta, products : 3-tuples at the end of the step
    det : float
    """
    kf11, kf12, kf21, kf22 = kappa_f
    p0 = kf11 * kf11 + kf21 * kf21
    p1 = kf11 * kf12 + kf21 * kf22
    p2 = kf12 * kf12 + kf22 * kf22
    phi, c0, c1 = weights
    d11 = phi * delta[0] + c0 * products[0] + c1 * p0
    d12 = phi * delta[1] + c0 * products[1] + c1 * p1
    d22 = phi * delta[2] + c0 * products[2] + c1 * p2
    return (d11, d12, d22), (p0, p1, p2), d11 * d22 - d12 * d12


def lre_update(kappa_f, q_f, r, pr, delta, det, eta_hat, nu, gamma: float, h: float, weights) -> tuple:
    """One channel's LRE and update law over one (sub)step, after its filters have stepped.

    ``r' = -lam r + kappa_f^T q_f`` (stepped exactly like ``delta``: ``r <- phi r + c0 pr + c1 kappa_f^T q_f``,
    ``pr`` the previous ``kappa_f^T q_f``), ``Y = adj(delta) r``, then the exact step of the update law
    (:func:`adaptation_step`): ``nu <- (1 - g) nu``, ``eta_hat <- (1 - g) eta_hat + (g/Delta) Y``; nothing
    adapts where ``(g, g/Delta) = (0, 0)``.

    Parameters
    ----------
    kappa_f : 4 values; q_f, r, pr, eta_hat : 2 values each; delta : (d11, d12, d22)
    det : float
        ``Delta``. ``nu`` and the others: floats, or (B,) arrays.
    gamma, h : float
        Adaptation gain and step length.
    weights : (phi, c0, c1)

    Returns
    -------
    r, pr, eta_hat : 2-tuples (``pr`` is this step's ``kappa_f^T q_f``); nu
    """
    kf11, kf12, kf21, kf22 = kappa_f
    p0 = kf11 * q_f[0] + kf21 * q_f[1]  # kappa_f^T q_f
    p1 = kf12 * q_f[0] + kf22 * q_f[1]
    phi, c0, c1 = weights
    r0 = phi * r[0] + c0 * pr[0] + c1 * p0
    r1 = phi * r[1] + c0 * pr[1] + c1 * p1
    d11, d12, d22 = delta
    y_1 = d22 * r0 - d12 * r1
    y_2 = -d12 * r0 + d11 * r1
    e0, e1 = eta_hat[0], eta_hat[1]
    g, gain = adaptation_step(gamma, det, h)
    if g != 0.0 or gain != 0.0:  # else nothing adapts (Delta = 0 or not finite)
        nu = nu * (1.0 - g)
        keep = 1.0 - g
        e0, e1 = keep * e0 + gain * y_1, keep * e1 + gain * y_2
    return (r0, r1), (p0, p1), (e0, e1), nu


def adaptation_step(gamma: float, det: float, h: float) -> tuple[float, float]:
    """``(g, g/Delta)`` of the exact update-law step, ``g = -expm1(-gamma Delta^2 h)``.

    Guards: ``g/Delta -> gamma Delta h`` for ``|Delta| < 1e-150`` (no division
    by a vanishing ``Delta``; ``(0, 0)`` at ``Delta = 0``); an overflowing
    ``gamma Delta^2 h`` with finite ``Delta`` gives the limit ``g = 1``; a
    non-finite ``Delta`` gives ``(0, 0)``: no adaptation. The result is always
    finite, with ``0 <= g <= 1``.
    """
    if not math.isfinite(det):
        return 0.0, 0.0
    a = gamma * det * det * h  # may be inf: then g = 1 exactly
    g = -math.expm1(-a)
    return g, (gamma * det * h if abs(det) < _TINY_DELTA else g / det)


def _finite_or(new, old):
    """``new`` where finite, else ``old`` (elementwise for (B,) arrays): the overflow hold."""
    if isinstance(new, np.ndarray):
        ok = np.isfinite(new)
        return new if ok.all() else np.where(ok, new, old)
    return new if math.isfinite(new) else old


class Gpebo:
    """ARGPEBO over six channels, for one run (floats) or a batch ((B,) arrays).

    Parameters
    ----------
    drag : 6 floats
        ``A_i`` per channel.
    params : GpeboParams
    period : float
        Sample period h [s].
    """

    def __init__(self, drag, params, period: float):
        self.period = float(period)
        self.params = params
        self.drag = [float(a) for a in drag]
        self.substeps = int(params.substeps)
        self.h = self.period / self.substeps
        self.set_gains(params.gamma, params.rho)
        # per-run linear part: s = [eps, omega, qf1, qf2], inputs [b, x1]
        self.steps = []
        for i in range(6):
            lam, a1, b1, a2, b2 = params.lam, params.a1[i], params.b1[i], params.a2[i], params.b2[i]
            ac = np.array([[self.drag[i], 0, 0, 0], [lam, -lam, 0, 0], [0, -a1, -b1, 0], [0, -a2, 0, -b2]], float)
            bc = np.array([[1, 0], [0, lam * lam], [0, a1 * lam], [0, a2 * lam]], float)
            self.steps.append(LinearStep(*foh_discretise(ac, bc, self.h)))
        self.r_weights = scalar_foh_weights(params.lam, self.h)
        self.regressors = self._make_regressors()  # compiled once: reset() only restarts them

    def set_gains(self, gamma, rho: float) -> None:
        """Gains that may change at run time (validated by the caller)."""
        self.gamma = tuple(float(g) for g in gamma)
        self.rho = float(rho)

    def _make_regressors(self) -> list[DremRegressor]:
        """One regressor per distinct channel parameter set (x, y, z share one in the paper)."""
        p = self.params
        unique: dict[tuple, DremRegressor] = {}
        for i in range(6):
            key = (self.drag[i], p.lam, p.a1[i], p.b1[i], p.a2[i], p.b2[i])
            if key not in unique:
                unique[key] = DremRegressor(*key, self.h)
        self._unique = list(unique.values())
        return [unique[(self.drag[i], p.lam, p.a1[i], p.b1[i], p.a2[i], p.b2[i])] for i in range(6)]

    def reset(self, y) -> Estimate:
        """The paper's initial conditions at the first sample ``y`` (6).

        Cheap (tens of us: the regressors keep their compiled steps),
        so :class:`~.restarting.RestartingGpebo` can restart mid-flight.
        """
        for reg in self._unique:
            reg.restart()
        lam = self.params.lam
        zero = 0.0 * y[0]
        self.s = [[zero, lam * y[i], zero, zero] for i in range(6)]
        self.r = [[zero, zero] for _ in range(6)]
        self.pr = [[zero, zero] for _ in range(6)]  # last kappa_f^T q_f
        self.eta_hat = [[zero, zero] for _ in range(6)]
        self.nu = [1.0] * 6
        self.y = list(y)
        self._last = est = self.output()
        return est

    def update(self, y, b0, b1) -> Estimate:
        n = self.substeps
        old_eta = list(self.eta_hat)
        for sub in range(n):
            w0, w1 = sub / n, (sub + 1) / n
            for reg in self._unique:
                reg.step()
            for i in range(6):
                y0, y1, bb0, bb1 = self.y[i], y[i], b0[i], b1[i]
                u0 = (bb0 + (bb1 - bb0) * w0, y0 + (y1 - y0) * w0)
                u1 = (bb0 + (bb1 - bb0) * w1, y0 + (y1 - y0) * w1)
                s = self.s[i] = self.steps[i](self.s[i], u0, u1)
                reg = self.regressors[i]
                r, pr, eta, self.nu[i] = lre_update(reg.kappa_f, (s[2], s[3]), self.r[i], self.pr[i], reg.delta,
                                                    reg.det, self.eta_hat[i], self.nu[i], self.gamma[i], self.h,
                                                    self.r_weights)
                self.r[i], self.pr[i], self.eta_hat[i] = list(r), pr, list(eta)
        self.y = list(y)
        est = self.output()
        if not all_finite(est.velocity + est.disturbance):
            # overflow guard (module docstring): per run, skip the non-finite updates and hold the outputs
            self.eta_hat = [[_finite_or(e, o) for e, o in zip(new, old)] for new, old in zip(self.eta_hat, old_eta)]
            est = self.output()
            last = self._last
            est = Estimate(velocity=[_finite_or(v, o) for v, o in zip(est.velocity, last.velocity)],
                           disturbance=[_finite_or(v, o) for v, o in zip(est.disturbance, last.disturbance)])
        self._last = est
        return est

    @property
    def delta_det(self) -> list[float]:
        """``Delta`` per channel at the current sample."""
        return [reg.det for reg in self.regressors]

    @property
    def adaptation_rates(self) -> list[float]:
        """``gamma Delta^2`` [1/s] per channel at the current sample (:func:`adaptation_rate`)."""
        return [adaptation_rate(g, reg.det) for g, reg in zip(self.gamma, self.regressors)]

    @property
    def overflowed(self) -> list[bool]:
        """Per channel: has the regressor left the float range (estimates frozen)?"""
        return [reg.overflowed for reg in self.regressors]

    def output_gain(self, i: int) -> float:
        """``1 / (1 - w_c)``, ``w_c = 1 - rho`` while ``nu > 1 - rho``, else ``nu`` (eta_hat(0) = 0)."""
        w = 1.0 - self.rho if self.nu[i] > 1.0 - self.rho else self.nu[i]
        return 1.0 / (1.0 - w)

    def output(self) -> Estimate:
        velocity, disturbance = [], []
        for i in range(6):
            reg = self.regressors[i]
            k = self.output_gain(i)
            xi1, xi2 = k * self.eta_hat[i][0], k * self.eta_hat[i][1]
            velocity.append(reg.z[0] * xi1 + reg.z[1] * xi2 + self.s[i][0])
            disturbance.append(xi2)
        return Estimate(velocity=velocity, disturbance=disturbance)


# ---------------------------------------------------------------- adaptation health

HEALTH_THRESHOLD = 10.0
"""Default ``gpebo.health_threshold`` [1/s]: a decade above the fastest component of the paper's
disturbance schedule (``3 + 3 sin(t)``, 1 rad/s). See :class:`AdaptationHealth`."""


def adaptation_rate(gamma: float, det: float) -> float:
    """``gamma Delta^2`` [1/s]: the rate of the update law ``eta_hat' = -gamma Delta (Delta eta_hat - Y)``.

    With ``Delta`` and ``Y`` held, ``eta_hat`` approaches ``Y / Delta`` like ``exp(-gamma Delta^2 t)``
    (and ``nu' = -gamma Delta^2 nu``): the estimate follows a change of the disturbance within about
    ``1 / (gamma Delta^2)`` seconds.
    """
    return gamma * det * det


class AdaptationHealth:
    """Adaptation-health counter of an ARGPEBO: the steps on which ``gamma Delta^2`` is below a threshold.

    ``Delta = det(delta)`` decays like ``exp(2 A t)`` once the dynamic extension's excitation has passed
    (``chi = exp(A t)``, ``A = -k_t / m``): ``gamma Delta^2`` falls like ``exp(4 A t)``, from ~1e12 1/s a
    second after a start. Below the threshold the estimate takes longer than ``1 / threshold`` seconds to
    follow the disturbance: the observer has stopped adapting (a restart, ``gpebo.restart_period``,
    starts a fresh extension). The default :data:`HEALTH_THRESHOLD` (10 1/s, a time constant of 0.1 s) is a
    decade above the paper's fastest disturbance component (1 rad/s). With the paper's drag
    (``A = -0.0175 1/s``) the rate stays above 1e10 1/s over its 50 s; with the Hummingbird's
    (``A = -0.447 1/s``, no restarts) it crosses 10 1/s about 15 s after the start.

    A channel is counted from the step its rate first reached the threshold (``reached``): the first
    milliseconds after a start, while ``Delta`` grows from 0, are not a loss of adaptation.

    Parameters
    ----------
    threshold : float
        [1/s], > 0.
    """

    def __init__(self, threshold: float = HEALTH_THRESHOLD):
        if not threshold > 0.0:
            raise ValueError(f"health_threshold: got {threshold!r} 1/s; allowed: > 0")
        self.threshold = float(threshold)
        self.reached = [False] * 6
        self.low = [False] * 6
        self.steps_below = [0] * 6
        self.lowest = math.inf  # smallest rate of a counted channel [1/s]
        self.count = 0  # steps counted
        self.any_below = 0  # steps on which some channel was below
        self.first_below: int | None = None  # index of the first such step
        self._calm = False  # every channel reached, none below: the fast path

    def update(self, rates, lowest: float | None = None) -> list[int]:
        """Count one step of the six channels' ``gamma Delta^2`` (``rates``, 6; ``lowest``: their smallest,
        if the caller has it); returns the channels that have just fallen below the threshold (to warn
        once per episode)."""
        if lowest is None:
            lowest = min(float(v) for v in rates) if all(v == v for v in rates) else math.nan
        if self._calm and lowest >= self.threshold:  # (NaN: not >=) the usual step, under a microsecond
            if lowest < self.lowest:
                self.lowest = lowest
            self.count += 1
            return []
        fallen = []
        for i in range(6):
            rate = float(rates[i])
            ok = rate >= self.threshold  # NaN (an overflowed regressor) counts as below
            if ok:
                self.reached[i] = True
            if not self.reached[i]:
                continue
            if rate < self.lowest:
                self.lowest = rate
            if not ok:
                self.steps_below[i] += 1
                if not self.low[i]:
                    fallen.append(i)
            self.low[i] = not ok
        if any(self.low):
            self.any_below += 1
            if self.first_below is None:
                self.first_below = self.count
        self.count += 1
        self._calm = all(self.reached) and not any(self.low)
        return fallen

    def report(self) -> dict:
        """Threshold [1/s], steps below per channel, whether each channel reached the threshold, the lowest
        rate of a channel since it reached it [1/s], the steps on which some channel was below and the
        first of them (None: never)."""
        return {"threshold": self.threshold, "steps_below": list(self.steps_below), "reached": list(self.reached),
                "lowest_rate": self.lowest if math.isfinite(self.lowest) else None,
                "steps_any_below": self.any_below, "first_below_step": self.first_below}
