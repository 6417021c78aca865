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

from ..numerics import Value, clip, sqrt

__all__ = ["ALLOCATION", "allocate", "squared_speeds"]

_S = math.sqrt(2.0) / 4.0
ALLOCATION = np.array([[0.25, -_S, _S, 0.25],
                       [0.25, _S, -_S, 0.25],
                       [0.25, _S, _S, -0.25],
                       [0.25, -_S, -_S, -0.25]])
_ROWS = ALLOCATION.tolist()


def squared_speeds(u, body: RigidBody) -> list[Value]:
    """``w_i^2`` demanded by U (4), the paper's inverse mixer. May be negative."""
    lct = body.arm_length * body.c_t
    v = (u[0] / body.c_t, u[1] / lct, u[2] / lct, u[3] / body.c_m)
    return [r[0] * v[0] + r[1] * v[1] + r[2] * v[2] + r[3] * v[3] for r in _ROWS]


def signed_sqrt(v: Value) -> Value:
    """``sign(v) sqrt(|v|)``: the speed of a reversible rotor giving thrust ``C_T w|w| = C_T v``."""
    if isinstance(v, np.ndarray):
        return np.sign(v) * np.sqrt(np.abs(v))
    return math.copysign(math.sqrt(abs(v)), v)


def allocate(u, body: RigidBody, mode: str = "signed", rotor_speed_max: float = math.inf) -> list[Value]:
    """Rotor speeds [rad/s] (4) for U (4); see the module docstring for ``mode``."""
    w2 = squared_speeds(u, body)
    if mode == "signed":
        return [signed_sqrt(v) for v in w2]
    if mode == "limited":
        return [sqrt(clip(v, 0.0, rotor_speed_max ** 2)) for v in w2]
    raise ValueError(f"unknown actuator mode {mode!r}")
