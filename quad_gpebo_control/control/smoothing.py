"""Remedies for the 1 kHz chattering of the CNFTSM law's ``e'^{2-p/q}`` term (docs/smoothness.md).

The law's shaping term ``beta q/p e'^{2-p/q} (1 + m/(alpha n) e^{m/n-1})`` has,
with ``2 - p/q < 1`` (1/3 in the paper's attitude loops), an unbounded slope
at ``e' = 0``: its secant ``beta q/p |e'|^{1-p/q}`` exceeds ``1/h`` for

    |e'| < w_h = (h beta q/p)^{q/(p-q)}                  (the loop's resolution width)

(``h`` the control period; 8.5e-4 rad/s in the paper's attitude loops at
1 kHz), and a loop sampled at ``h`` cannot close such a gain: the held law
alternates from step to step (measured in docs/smoothness.md; the term, the
disturbance estimate and the held law are the cause). Each remedy replaces
the power ``sign(v)|v|^r`` (``v = e'``, ``r = 2 - p/q``) of that term only,
as one plain float function the readable classes call and the kernels
compile (:mod:`quad_gpebo_control.kernels.core`, :mod:`quad_sim.offline.continuous`):

* :func:`regularised_power` (``controller.smoothing.kind: regularised``):
  the secant inside a width ``w``, a finite slope ``w^{r-1}`` at 0;
  ``w = smoothing.width x w_h`` (:func:`resolution_width`), per channel.
* :func:`implicit_power` (``implicit``): the backward-Euler (implicit,
  Acary-Brogliato-style) value of the term over one period, which has slope
  ``1/(h c)`` at 0 by construction: no width to choose.

``smoothing.kind: none`` (the default) is the paper's law, bit for bit.
"""

from __future__ import annotations

import math

import numpy as np

from ..numerics import odd_power
from ..params.schema import SMOOTHING_KINDS

__all__ = ["SMOOTHING_CODES", "resolution_width", "regularised_power", "implicit_power", "shaping_power",
           "FLOAT_PATHS"]

SMOOTHING_CODES = {kind: code for code, kind in enumerate(SMOOTHING_KINDS)}
"""``controller.smoothing.kind`` -> the code the kernels read."""

IMPLICIT_ITERATIONS = 60
"""Most Newton steps of :func:`implicit_power` (it stops earlier, once a step no longer decreases z)."""


def resolution_width(beta: float, p: int, q: int, h: float) -> float:
    """``w_h = (h beta q/p)^{q/(p-q)}``: where the secant of ``beta q/p |v|^{2-p/q}`` reaches ``1/h``.

    ``beta q/p w^{1-p/q} = 1/h`` solved for ``w`` (``p > q``; 8.5e-4 rad/s for the
    paper's attitude gains beta = 15, p/q = 5/3 at h = 1 ms).
    """
    return (h * beta * q / p) ** (q / (p - q))


def _regularised_power_float(v: float, r: float, width: float) -> float:
    a = abs(v)
    if a >= width:
        return math.copysign(a ** r, v)
    return v * width ** (r - 1.0)


def _implicit_power_float(v: float, r: float, ch: float) -> float:
    a = abs(v)
    if a == 0.0:
        return 0.0
    explicit = a ** r
    if not ch > 0.0:
        return math.copysign(explicit, v)
    q = 1.0 / r
    z = min(explicit, a / ch)
    for _ in range(IMPLICIT_ITERATIONS):
        f = z ** q + ch * z - a
        step = f / (q * z ** (q - 1.0) + ch) if z > 0.0 else 0.0
        nxt = z - step
        if not nxt < z or nxt < 0.0:
            break
        z = nxt
    return math.copysign(z, v)


def _each(f, v, r: float, w):
    """``f(v_j, r, w_j)`` for every element of (B,) arrays ``v`` / ``w`` (the float path's bits)."""
    a, b = (np.asarray(x, dtype=float) for x in np.broadcast_arrays(v, w))
    return np.array([f(x, r, y) for x, y in zip(a.ravel().tolist(), b.ravel().tolist())]).reshape(a.shape)


def regularised_power(v, r: float, width):
    """``sign(v)|v|^r`` for ``|v| >= w``, the secant ``v w^{r-1}`` inside (w = ``width`` > 0).

    Continuous at ``|v| = w`` (both ``sign(v) w^r``), odd, monotone, and its
    slope near 0 is the finite ``w^{r-1}`` instead of ``r |v|^{r-1} -> inf``.
    Floats or (B,) arrays (elementwise, the float path's bits).
    """
    if isinstance(v, np.ndarray) or isinstance(width, np.ndarray):
        return _each(_regularised_power_float, v, r, width)
    return _regularised_power_float(v, r, width)


def implicit_power(v, r: float, ch):
    """The implicit (backward-Euler) value of ``v^r`` in the reaching of ``x' = -c x^r`` over one period.

    With ``ch = h c`` (the term's gain ``c`` times the period ``h``): the term
    evaluated at the end of the period, ``x_{k+1}^r`` where
    ``x_{k+1} = x_k - h c x_{k+1}^r``, ``x_k = v`` (Acary-Brogliato: the
    set-valued or stiff part of the law evaluated implicitly). Writing
    ``z = |x_{k+1}|^r >= 0``, ``z`` is the one root of the convex, increasing

        f(z) = z^{1/r} + ch z - |v|,        f(0) = -|v| <= 0,

    found by Newton's method from ``z_0 = min(|v|^r, |v|/ch)`` (both give
    ``f >= 0``; from there the iterates decrease monotonically to the root)
    and returned with the sign of ``v``. ``|result| <= |v|^r`` and
    ``<= |v|/ch``: its slope at 0 is ``1/ch``, so ``c`` times it is at most
    ``|v|/h`` -- the largest rate one sampled period can remove. ``ch <= 0``
    gives the explicit ``sign(v)|v|^r``. Floats or (B,) arrays (elementwise).
    """
    if isinstance(v, np.ndarray) or isinstance(ch, np.ndarray):
        return _each(_implicit_power_float, v, r, ch)
    return _implicit_power_float(v, r, ch)


FLOAT_PATHS = {regularised_power: _regularised_power_float, implicit_power: _implicit_power_float}
"""The remedies' float paths, compiled for the kernels (:mod:`quad_gpebo_control.kernels.equations`), as
:data:`numerics.FLOAT_PATHS <quad_gpebo_control.numerics.FLOAT_PATHS>`."""


def shaping_power(v, r: float, kind, width, ch):
    """``v^r`` of the law's shaping term under remedy ``kind`` (:data:`SMOOTHING_CODES`).

    0: the paper's ``sign(v)|v|^r`` (:func:`~quad_gpebo_control.numerics.odd_power`, bit for bit);
    1: :func:`regularised_power` with ``width``; 2: :func:`implicit_power` with ``ch = h c``.
    Written with operators and primitives only: the law calls it on floats or (B,) arrays, the kernels
    compile it.
    """
    if kind == 1:
        return regularised_power(v, r, width)
    if kind == 2:
        return implicit_power(v, r, ch)
    return odd_power(v, r)
