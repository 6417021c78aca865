"""Control allocation: ``[U1, U2, U3, U4]`` -> rotor speeds.

The paper inverts its mixer (:func:`quad_gpebo_control.model.mixer`)::

    [w1^2]   [1/4  -sqrt2/4   sqrt2/4   1/4] [U1 / C_T    ]
    [w2^2] = [1/4   sqrt2/4  -sqrt2/4   1/4] [U2 / (l C_T)]
    [w3^2]   [1/4   sqrt2/4   sqrt2/4  -1/4] [U3 / (l C_T)]
    [w4^2]   [1/4  -sqrt2/4  -sqrt2/4  -1/4] [U4 / C_m    ]

(the paper writes ``w_i`` on the left; the matrix yields the squares).

Two ways to turn squares into speeds (``actuator.mode``):

* ``signed`` (default, reproduces the paper): ``w = sign(w^2) sqrt(|w^2|)``,
  a reversible propeller whose thrust is ``C_T w|w|``. With the paper's
  inertia (1.25 kg m^2) and gains the demanded torques are hundreds of N m
  against a few N m that positive speeds could give, so ``w^2 < 0`` most of
  the time: real, one-directional rotors cannot fly the paper's scenario.
* ``limited``: one-directional rotors, ``w_i`` in ``[w_min, w_max]``
  (``actuator.rotor_speed_min``, ``rotor_speed_max``). A demand whose squares all lie in
  ``[w_min^2, w_max^2]`` is allocated exactly (the same bits as the inverse mixer); one that does not
  is desaturated by :func:`desaturated_squares`, which keeps the collective thrust and the roll/pitch
  torques and gives up yaw first.

Saturation-aware allocation (``limited``)
-----------------------------------------
Write the squares as ``w_i^2 = T + a_i + s_i Y`` with the collective ``T = U1 / (4 C_T)``, the
roll/pitch part ``a_i`` (columns 2, 3 of :data:`ALLOCATION`), the yaw part ``Y = U4 / (4 C_m)`` and
its signs ``s = (+1, +1, -1, -1)``. The yaw part adds nothing to the thrust or the roll/pitch torques
(the yaw column is orthogonal to the others), so yaw can be given up alone. The priorities are those
of PX4's sequential desaturation (``ControlAllocationSequentialDesaturation``: thrust and roll/pitch
first, yaw afterwards) and of Faessler, Falanga and Scaramuzza, "Thrust mixing, saturation, and
body-rate control for accurate aggressive quadrotor flight", IEEE RA-L 2(2), 2017 (yaw is the
least important axis of a quadrotor); with ``L = w_min^2``, ``H = w_max^2``:

1. **Keep T and roll/pitch, give up yaw first.** With ``c_i = T + a_i``, the yaw amount ``z``
   (``z = Y``: all of it) is feasible on rotor i if ``L <= c_i + s_i z <= H``, i.e. ``z`` in
   ``[z_lo, z_hi]`` with ``z_lo = max_i(s_i = +1: L - c_i; s_i = -1: c_i - H)`` and
   ``z_hi = min_i(s_i = +1: H - c_i; s_i = -1: c_i - L)``. The yaw kept is
   ``z* = clamp(Y, z_lo, z_hi)``, the feasible amount nearest the demand; it is used if it lies
   between 0 and Y (yaw is reduced, never reversed). A feasible demand gives ``z* = Y``: exact.
2. **Otherwise T or roll/pitch cannot be kept even without yaw:** roll/pitch are scaled by
   ``k = (H - L) / max(a_max - a_min, H - L)`` (1 when their spread fits: the roll/pitch ratio is
   always kept), the collective is moved into ``[L - k a_min, H - k a_max]`` (the nearest thrust
   that keeps the scaled roll/pitch), and the yaw kept is step 1's ``z*`` for the new
   ``c_i = T' + k a_i`` (0 is feasible there, so ``z*`` lies between 0 and Y).

So roll/pitch win over thrust, and both over yaw. No division by a demand (``k``'s denominator is
at least ``H - L > 0``, validated), and the result is clipped into ``[L, H]`` against rounding
before the square root. The achieved wrench is the mixer of the allocated speeds
(:func:`quad_gpebo_control.model.mixer`); it differs from the demanded U exactly when a rotor
saturates.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import RigidBody

from ..numerics import Value, clip, maximum, select, signed_sqrt, sqrt

__all__ = ["ALLOCATION", "allocate", "squared_speeds", "squared_speed_demands", "desaturated_squares",
           "rotor_speeds", "signed_sqrt"]

_S = math.sqrt(2.0) / 4.0
ALLOCATION = np.array([[0.25, -_S, _S, 0.25],
                       [0.25, _S, -_S, 0.25],
                       [0.25, _S, _S, -0.25],
                       [0.25, -_S, -_S, -0.25]])


def squared_speed_demands(u1: Value, u2: Value, u3: Value, u4: Value, arm_length: Value, c_t: Value,
                          c_m: Value) -> tuple[Value, Value, Value, Value]:
    """``w_i^2`` demanded by ``U1..U4``: the paper's inverse mixer (:data:`ALLOCATION`, written out). May be
    negative. Operators only: floats, (B,) arrays, and compiled by the kernels."""
    lct = arm_length * c_t
    v0, v1, v2, v3 = u1 / c_t, u2 / lct, u3 / lct, u4 / c_m
    return (0.25 * v0 + -_S * v1 + _S * v2 + 0.25 * v3,
            0.25 * v0 + _S * v1 + -_S * v2 + 0.25 * v3,
            0.25 * v0 + _S * v1 + _S * v2 + -0.25 * v3,
            0.25 * v0 + -_S * v1 + -_S * v2 + -0.25 * v3)


def _lower(a: Value, b: Value) -> Value:
    """The smaller of ``a`` and ``b`` (elementwise)."""
    return select(a < b, a, b)


def _clamp(v: Value, low: Value, high: Value) -> Value:
    """``max(low, min(v, high))``: the same for floats and arrays even where rounding puts ``low > high``."""
    return maximum(low, select(v > high, high, v))


def _yaw_kept(c1: Value, c2: Value, c3: Value, c4: Value, yaw: Value, low2: float, high2: float) -> Value:
    """Step 1 of the module docstring: ``z* = clamp(Y, z_lo, z_hi)`` for the squares ``c_i`` without yaw."""
    z_lo = maximum(maximum(low2 - c1, low2 - c2), maximum(c3 - high2, c4 - high2))
    z_hi = _lower(_lower(high2 - c1, high2 - c2), _lower(c3 - low2, c4 - low2))
    return _clamp(yaw, z_lo, z_hi)


def desaturated_squares(u1: Value, u2: Value, u3: Value, u4: Value, arm_length: Value, c_t: Value, c_m: Value,
                        low2: float, high2: float) -> tuple[Value, Value, Value, Value]:
    """``w_i^2`` in ``[low2, high2]`` for ``U1..U4``: the saturation-aware allocation (module docstring).

    Parameters
    ----------
    u1, u2, u3, u4 : Value
        Demanded thrust [N] and torques [N m].
    arm_length, c_t, c_m : Value
        ``l`` [m], ``C_T`` [N/(rad/s)^2], ``C_m`` [N m/(rad/s)^2] of the controller's model.
    low2, high2 : float
        ``w_min^2``, ``w_max^2`` [(rad/s)^2], ``0 <= low2 < high2``.

    Returns
    -------
    tuple of 4 Value
        The squares; equal to :func:`squared_speed_demands` (the same bits) when those all lie in
        ``[low2, high2]``.

    Notes
    -----
    Operators and :mod:`~quad_gpebo_control.numerics` primitives only: floats, (B,) arrays, and
    compiled by the kernels and the continuous loop (:mod:`quad_gpebo_control.kernels.equations`).
    """
    lct = arm_length * c_t
    v0, v1, v2, v3 = u1 / c_t, u2 / lct, u3 / lct, u4 / c_m
    thrust, yaw = 0.25 * v0, 0.25 * v3
    r1, r2, r3, r4 = -_S * v1, _S * v1, _S * v1, -_S * v1  # roll column
    p1, p2, p3, p4 = _S * v2, -_S * v2, _S * v2, -_S * v2  # pitch column
    # 1. thrust and roll/pitch as demanded, the yaw that fits
    c1, c2, c3, c4 = thrust + r1 + p1, thrust + r2 + p2, thrust + r3 + p3, thrust + r4 + p4
    z = _yaw_kept(c1, c2, c3, c4, yaw, low2, high2)
    kept = (z >= _lower(yaw, 0.0)) & (z <= maximum(yaw, 0.0))
    # 2. roll/pitch scaled into the box (ratio kept), the nearest collective, then the yaw that fits
    a1, a2, a3, a4 = r1 + p1, r2 + p2, r3 + p3, r4 + p4
    a_max = maximum(maximum(a1, a2), maximum(a3, a4))
    a_min = _lower(_lower(a1, a2), _lower(a3, a4))
    width = high2 - low2
    k = width / maximum(a_max - a_min, width)
    t2 = _clamp(thrust, low2 - k * a_min, high2 - k * a_max)
    d1, d2, d3, d4 = t2 + k * r1 + k * p1, t2 + k * r2 + k * p2, t2 + k * r3 + k * p3, t2 + k * r4 + k * p4
    z2 = _yaw_kept(d1, d2, d3, d4, yaw, low2, high2)
    return (clip(select(kept, c1 + z, d1 + z2), low2, high2), clip(select(kept, c2 + z, d2 + z2), low2, high2),
            clip(select(kept, c3 - z, d3 - z2), low2, high2), clip(select(kept, c4 - z, d4 - z2), low2, high2))


def rotor_speeds(u1: Value, u2: Value, u3: Value, u4: Value, arm_length: Value, c_t: Value, c_m: Value,
                 limited: bool, low2: float, high2: float) -> tuple[Value, Value, Value, Value]:
    """Rotor speeds [rad/s] for ``U1..U4``: ``limited``: ``sqrt`` of :func:`desaturated_squares`
    (``[sqrt(low2), sqrt(high2)]``); else ``signed``:
    :func:`~quad_gpebo_control.numerics.signed_sqrt` of :func:`squared_speed_demands`."""
    if limited:
        q1, q2, q3, q4 = desaturated_squares(u1, u2, u3, u4, arm_length, c_t, c_m, low2, high2)
        return sqrt(q1), sqrt(q2), sqrt(q3), sqrt(q4)
    w1, w2, w3, w4 = squared_speed_demands(u1, u2, u3, u4, arm_length, c_t, c_m)
    return signed_sqrt(w1), signed_sqrt(w2), signed_sqrt(w3), signed_sqrt(w4)


def squared_speeds(u, body: RigidBody) -> list[Value]:
    """``w_i^2`` demanded by U (4) (:func:`squared_speed_demands`)."""
    return list(squared_speed_demands(u[0], u[1], u[2], u[3], body.arm_length, body.c_t, body.c_m))


def allocate(u, body: RigidBody, mode: str = "signed", rotor_speed_max: float = math.inf,
             rotor_speed_min: float = 0.0) -> list[Value]:
    """Rotor speeds [rad/s] (4) for U (4); see the module docstring for ``mode``."""
    if mode not in ("signed", "limited"):
        raise ValueError(f"unknown actuator mode {mode!r}")
    if mode == "limited" and not 0.0 <= rotor_speed_min < rotor_speed_max < math.inf:
        raise ValueError(f"rotor_speed_min {rotor_speed_min!r} and rotor_speed_max {rotor_speed_max!r}: allowed "
                         "0 <= rotor_speed_min < rotor_speed_max < inf in 'limited' mode")
    return list(rotor_speeds(u[0], u[1], u[2], u[3], body.arm_length, body.c_t, body.c_m, mode == "limited",
                             rotor_speed_min ** 2, rotor_speed_max ** 2))
