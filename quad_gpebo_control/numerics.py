"""Numerical building blocks shared by the core: real fractional powers and
exact discretisation of linear filters.

Fractional powers
-----------------
The sliding surfaces use powers ``v**(a/b)`` with ``a`` and ``b`` positive
integers and ``b`` odd. Over the reals these are ``(v**(1/b))**a`` with the
real (odd) ``b``-th root, so

* ``a`` odd  -> an odd function:   ``sign(v) * |v|**(a/b)``  (:func:`odd_power`)
* ``a`` even -> an even function:  ``|v|**(a/b) >= 0``       (:func:`even_power`)

:class:`RealPower` picks the right one once, from the integer ratio.

Exact discretisation
--------------------
The observers' filters are linear, ``x' = A x + B u``, and stiff (lambda = 500
and b_2 = 2000 are time constants of 2 ms and 0.5 ms against a 1 ms sample
period), so an explicit integrator at the sample rate is unstable or
inaccurate. :func:`foh_discretise` gives the exact map over one step when the
input is linear in time between samples (first-order hold; a held input is
the special case u0 == u1):

    x(h) = Phi x(0) + Gamma0 u(0) + Gamma1 u(h)

computed with one matrix exponential of an augmented matrix (:func:`expm`).

Reproducible set-up
-------------------
Every coefficient the observers and filters step with comes from :func:`expm`.
It is computed in decimal arithmetic (``EXPM_DIGITS`` significant digits) and
rounded to float64 once, so it is the same bits on every CPU. A BLAS-based
``expm`` (scipy's) is not: OpenBLAS picks matrix-product kernels by CPU
(e.g. SkylakeX with AVX-512 vs Haswell), whose sums round differently in the
last bit; the GPEBO's ``Delta = det(delta)`` cancels heavily and amplifies that
to 1e-8 after a disturbance jump. Measured: the sample bag replayed with
85 % of its 12,000 estimates equal to 1e-9 on an AVX-512 machine, and with all
of them equal once ``OPENBLAS_CORETYPE=Haswell`` forced the recording
machine's kernels.
"""

from __future__ import annotations

import decimal
import math
from dataclasses import dataclass
from fractions import Fraction
from typing import Union

import numpy as np

__all__ = ["RealPower", "odd_power", "even_power", "sat", "foh_discretise", "scalar_foh_weights", "sin", "cos",
           "sqrt", "signed_sqrt", "arcsin", "arctan", "expm1", "maximum", "clip", "select", "is_finite",
           "all_finite", "Value", "expm", "FLOAT_PATHS"]

Value = Union[float, np.ndarray]
"""A quantity of the core: a float for one run, or an array (B,) for B runs stepping together.

The core is written component by component (the paper's scalar equations,
channel by channel). With floats it runs at Python-scalar speed (a numpy call
on a tiny array costs 1-2 us here, a float operation 0.05 us); with (B,)
arrays the same code steps B runs at once, vectorised over the batch. The
functions below dispatch on the type.
"""


def _elementwise(f, v: np.ndarray) -> np.ndarray:
    """``f`` (a ``math`` function) applied to every element: the scalar path's bits, on any CPU.

    numpy's own ``sin``, ``cos``, ``arcsin``, ``arctan``, ``expm1`` and ``**``
    use SIMD kernels on AVX-512 CPUs that differ from libm in the last bit; a
    closed loop with switching (``sat``, ``nu`` crossing ``1 - rho``) amplifies
    that until run i of a batch no longer equals the same run alone. Mapping
    the scalar function keeps a batch and a single run identical by
    construction, at the cost of a Python call per element.
    """
    return np.fromiter(map(f, v.ravel().tolist()), dtype=float, count=v.size).reshape(v.shape)


def sin(v: Value) -> Value:
    return _elementwise(math.sin, v) if isinstance(v, np.ndarray) else math.sin(v)


def cos(v: Value) -> Value:
    return _elementwise(math.cos, v) if isinstance(v, np.ndarray) else math.cos(v)


def sqrt(v: Value) -> Value:
    """Square root of a non-negative value (callers guard the sign); correctly rounded on every path."""
    return np.sqrt(v) if isinstance(v, np.ndarray) else math.sqrt(v)


def arcsin(v: Value) -> Value:
    return _elementwise(math.asin, v) if isinstance(v, np.ndarray) else math.asin(v)


def arctan(v: Value) -> Value:
    return _elementwise(math.atan, v) if isinstance(v, np.ndarray) else math.atan(v)


def expm1(v: Value) -> Value:
    return _elementwise(math.expm1, v) if isinstance(v, np.ndarray) else math.expm1(v)


def _signed_sqrt_float(v: float) -> float:
    return math.copysign(math.sqrt(abs(v)), v)


def signed_sqrt(v: Value) -> Value:
    """``sign(v) sqrt(|v|)``: the speed of a reversible rotor giving thrust ``C_T w|w| = C_T v``."""
    if isinstance(v, np.ndarray):
        return np.sign(v) * np.sqrt(np.abs(v))
    return _signed_sqrt_float(v)


def _maximum_float(a: float, b: float) -> float:
    return a if a >= b else b


def maximum(a: Value, b: Value) -> Value:
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return np.maximum(a, b)
    return _maximum_float(a, b)


def _clip_float(v: float, low: float, high: float) -> float:
    """``low if v < low else high if v > high else v`` (NaN passes through)."""
    return low if v < low else high if v > high else v


def clip(v: Value, low: float, high: float) -> Value:
    if isinstance(v, np.ndarray):
        return np.clip(v, low, high)
    return _clip_float(v, low, high)


def _select_float(condition: bool, if_true: float, if_false: float) -> float:
    return if_true if condition else if_false


def select(condition, if_true: Value, if_false: Value) -> Value:
    """``if_true`` where ``condition`` holds, else ``if_false`` (elementwise for arrays)."""
    if isinstance(condition, np.ndarray):
        return np.where(condition, if_true, if_false)
    return _select_float(condition, if_true, if_false)


def is_finite(v: Value):
    return np.isfinite(v) if isinstance(v, np.ndarray) else math.isfinite(v)


def all_finite(values: list) -> bool:
    """Are all values (floats, or (B,) arrays) finite? One reduction on the fast path.

    A sum of finite values that overflows answers False: callers then check
    element by element (a slow path, never a wrong answer).
    """
    try:
        total = np.concatenate(values).sum() if isinstance(values[0], np.ndarray) else sum(values)
        return math.isfinite(total)
    except (TypeError, ValueError):  # mixed floats and arrays
        return all(bool(np.all(np.isfinite(v))) for v in values)


def _odd_power_float(v: float, r: float) -> float:
    return math.copysign(abs(v) ** r, v) if v else 0.0


def odd_power(v: Value, r: float) -> Value:
    """Real odd root power ``sign(v) |v|**r`` (``r = a/b`` with a, b odd); 0 at v = 0."""
    if isinstance(v, np.ndarray):
        return np.sign(v) * _elementwise(lambda x: abs(x) ** r, v)
    return _odd_power_float(v, r)


def _even_power_float(v: float, r: float) -> float:
    return abs(v) ** r


def even_power(v: Value, r: float) -> Value:
    """Real power ``|v|**r`` (``r = a/b`` with a even, b odd): never negative."""
    return _elementwise(lambda x: abs(x) ** r, v) if isinstance(v, np.ndarray) else _even_power_float(v, r)


FLOAT_PATHS = {sin: math.sin, cos: math.cos, sqrt: math.sqrt, signed_sqrt: _signed_sqrt_float, arcsin: math.asin,
               arctan: math.atan, expm1: math.expm1, maximum: _maximum_float, clip: _clip_float, select: _select_float,
               is_finite: math.isfinite, odd_power: _odd_power_float, even_power: _even_power_float}
"""Each primitive above that branches on the type, and its float path (a ``math`` function or a plain float
function).

The equations of the core are written with operators and these primitives
only, so one source serves both back ends: Python runs them on floats or
(B,) arrays (the primitives dispatch), and numba compiles the very same
functions for floats, every primitive compiled as its float path here
(:mod:`quad_gpebo_control.kernels.equations` registers them). Every other
function of this module (:func:`sat`) is written with these and operators.
"""


@dataclass(frozen=True)
class RealPower:
    """``v -> v**(num/den)`` over the reals, for integers with ``den`` odd.

    Parameters
    ----------
    num, den : int
        Numerator and denominator; the ratio is reduced first. A reduced
        denominator that is even has no real meaning for negative ``v`` and is
        refused with ``ValueError``.
    """

    num: int
    den: int

    def __post_init__(self) -> None:
        ratio = Fraction(self.num, self.den)
        if ratio.denominator % 2 == 0:
            raise ValueError(f"{self.num}/{self.den} has an even denominator: no real power")
        object.__setattr__(self, "num", ratio.numerator)
        object.__setattr__(self, "den", ratio.denominator)

    @property
    def exponent(self) -> float:
        return self.num / self.den

    @property
    def is_odd(self) -> bool:
        return self.num % 2 != 0

    def __call__(self, v: Value) -> Value:
        if self.is_odd:
            return odd_power(v, self.exponent)
        return even_power(v, self.exponent)


def sat(s: Value, d: float) -> Value:
    """Boundary-layer saturation ``sat(S, d)``: ``sign(S)`` for ``|S| > d``, ``S/d`` inside."""
    return clip(s / d, -1.0, 1.0)


EXPM_DIGITS = 60
"""Significant decimal digits of :func:`expm`'s arithmetic (float64 holds ~16)."""


def expm(a: np.ndarray) -> np.ndarray:
    """Matrix exponential ``e^A`` of a small real matrix, the same bits on every machine.

    Scaling and squaring with a Taylor series, in ``decimal`` arithmetic of
    :data:`EXPM_DIGITS` digits (no BLAS, no platform maths): the entries of
    ``A`` are converted exactly, ``B = A / 2^s`` with ``||B||_inf <= 1/2``, the
    series ``sum_k B^k / k!`` is summed until a term's norm is below
    ``10^-EXPM_DIGITS`` times the sum's, then squared ``s`` times, and every
    entry is rounded to float64 once at the end. The truncation and the
    ``~2^s`` growth of rounding errors in the squarings stay tens of digits
    below float64's resolution for the well-scaled matrices of this package
    (norms up to ~1e3), so the result is the correctly rounded ``e^A`` but for
    ties (see the module docstring for why scipy's is not used).

    Raises
    ------
    ValueError
        If ``A`` is not square or not finite.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    n = a.shape[0]
    if a.shape != (n, n) or not np.all(np.isfinite(a)):
        raise ValueError(f"expm needs a finite square matrix, got shape {a.shape}")
    with decimal.localcontext() as ctx:
        ctx.prec = EXPM_DIGITS
        m = [[decimal.Decimal(float(v)) for v in row] for row in a]
        norm = max(sum(abs(v) for v in row) for row in m)
        s = 0
        while norm > decimal.Decimal("0.5"):
            norm /= 2
            s += 1
        scale = decimal.Decimal(2) ** s
        b = [[v / scale for v in row] for row in m]
        total = [[decimal.Decimal(int(i == j)) for j in range(n)] for i in range(n)]
        term = [row[:] for row in total]
        tiny = decimal.Decimal(10) ** -EXPM_DIGITS
        for k in range(1, 200):
            term = [[v / k for v in row] for row in _decimal_matmul(term, b)]
            total = [[x + y for x, y in zip(r1, r2)] for r1, r2 in zip(total, term)]
            if max(sum(abs(v) for v in row) for row in term) <= tiny:
                break
        for _ in range(s):
            total = _decimal_matmul(total, total)
        return np.array([[float(v) for v in row] for row in total])


def _decimal_matmul(x: list, y: list) -> list:
    """Product of two square matrices of Decimals (lists of rows)."""
    cols = list(zip(*y))
    return [[sum(p * q for p, q in zip(row, col)) for col in cols] for row in x]


def foh_discretise(a: np.ndarray, b: np.ndarray, h: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Exact one-step map of ``x' = a x + b u`` for ``u`` linear over the step.

    Parameters
    ----------
    a : (n, n) array
    b : (n, m) array
    h : float
        Step length [s].

    Returns
    -------
    phi, gamma0, gamma1 : arrays (n, n), (n, m), (n, m)
        ``x(h) = phi x(0) + gamma0 u(0) + gamma1 u(h)``.

    Notes
    -----
    With ``M = [[a h, b h, 0], [0, 0, I], [0, 0, 0]]``, ``expm(M)`` has blocks
    ``Phi = e^{a h}``, ``Theta1 = int_0^h e^{a s} ds b`` and
    ``Theta2 = int_0^h e^{a s} (h - s)/h ds b``; for ``u(s) = u0 + (u1 - u0) s/h``
    the convolution gives ``Gamma0 = Theta1 - Theta2`` and ``Gamma1 = Theta2``.
    """
    a = np.atleast_2d(np.asarray(a, dtype=float))
    b = np.asarray(b, dtype=float).reshape(a.shape[0], -1)
    n, m = b.shape
    big = np.zeros((n + 2 * m, n + 2 * m))
    big[:n, :n] = a * h
    big[:n, n:n + m] = b * h
    big[n:n + m, n + m:] = np.eye(m)
    e = expm(big)
    phi = e[:n, :n]
    theta1 = e[:n, n:n + m]
    theta2 = e[:n, n + m:]
    return phi, theta1 - theta2, theta2


def scalar_foh_weights(decay: float, h: float) -> tuple[float, float, float]:
    """Exact step of ``r' = -decay r + p(t)`` with ``p`` linear over the step.

    Returns ``(phi, c0, c1)`` with ``r(h) = phi r(0) + c0 p(0) + c1 p(h)``.
    """
    phi, g0, g1 = foh_discretise(np.array([[-decay]]), np.array([[1.0]]), h)
    return float(phi[0, 0]), float(g0[0, 0]), float(g1[0, 0])
