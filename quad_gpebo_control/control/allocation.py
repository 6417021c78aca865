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
* ``limited``: ``w^2`` clipped to ``[0, w_max^2]`` before the square root
  (the guard against ``sqrt`` of a negative square): what real rotors do.
  Torque and thrust demands beyond the limits are simply lost.
"""

from __future__ import annotations

import math

import numpy as np

from ..model import RigidBody

from ..numerics import Value, clip, signed_sqrt, sqrt

__all__ = ["ALLOCATION", "allocate", "squared_speeds", "squared_speed_demands", "rotor_speed", "signed_sqrt"]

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


def rotor_speed(w2: Value, limited: bool, w_max2: float) -> Value:
    """One rotor's speed for its demanded square ``w2``: ``sqrt(clip(w2, 0, w_max^2))`` if ``limited``, else
    :func:`~quad_gpebo_control.numerics.signed_sqrt` (see the module docstring)."""
    if limited:
        return sqrt(clip(w2, 0.0, w_max2))
    return signed_sqrt(w2)


def squared_speeds(u, body: RigidBody) -> list[Value]:
    """``w_i^2`` demanded by U (4) (:func:`squared_speed_demands`)."""
    return list(squared_speed_demands(u[0], u[1], u[2], u[3], body.arm_length, body.c_t, body.c_m))


def allocate(u, body: RigidBody, mode: str = "signed", rotor_speed_max: float = math.inf) -> list[Value]:
    """Rotor speeds [rad/s] (4) for U (4); see the module docstring for ``mode``."""
    if mode not in ("signed", "limited"):
        raise ValueError(f"unknown actuator mode {mode!r}")
    limited, w_max2 = mode == "limited", rotor_speed_max ** 2
    return [rotor_speed(v, limited, w_max2) for v in squared_speeds(u, body)]
