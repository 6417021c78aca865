"""Reference trajectories: position, velocity, acceleration and yaw.

Each trajectory is a callable ``traj(t) -> Reference``; ``t`` may be a float
or an array of times (fields then gain a leading time axis).

* ``helix`` (the paper): ``x_d = cx + R cos(w t)``, ``y_d = cy + R sin(w t)``,
  ``z_d = cz + v_z t``, ``psi_d = A_psi sin(w_psi t)``; with the defaults
  ``R = 1``, ``w = 0.5``, ``(cx, cy, cz) = (0, 0, 2)``, ``v_z = 0.1``,
  ``A_psi = pi/3``, ``w_psi = 0.5`` this is ``x_d = cos 0.5t``, ``y_d = sin 0.5t``,
  ``z_d = 0.1t + 2``, ``psi_d = pi/3 sin 0.5t``.
* ``hover``: the centre, yaw 0.
* ``step``: the centre, plus ``step`` from ``step_time`` on, yaw 0.
* ``figure_eight``: ``x_d = cx + R sin(w t)``, ``y_d = cy + R/2 sin(2 w t)``, ``z_d = cz``,
  yaw as the helix.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable


import numpy as np

from ..numerics import cos, sin

__all__ = ["Reference", "make_trajectory"]


@dataclass(frozen=True)
class Reference:
    """Reference at time t: 3-tuples and floats for one time, arrays (N, 3) and (N,) for N times."""

    position: np.ndarray  # m, world
    velocity: np.ndarray  # m/s
    acceleration: np.ndarray  # m/s^2
    yaw: np.ndarray  # rad
    yaw_rate: np.ndarray  # rad/s
    yaw_acceleration: np.ndarray  # rad/s^2


def _sine(amplitude: float, rate: float, t, phase: float = 0.0):
    """``A sin(w t + phase)`` and its first two derivatives."""
    arg = rate * t + phase
    s, c = sin(arg), cos(arg)
    return amplitude * s, amplitude * rate * c, -amplitude * rate * rate * s


def make_trajectory(p) -> Callable[[float | np.ndarray], Reference]:
    """The trajectory described by a :class:`~quad_gpebo_control.params.TrajectoryParams` (kept as ``.params``)."""
    traj = _make_trajectory(p)
    traj.params = p  # what the compiled controller (quad_gpebo_control.kernels) steps
    return traj


def _make_trajectory(p) -> Callable[[float | np.ndarray], Reference]:
    center = np.asarray(p.center, dtype=float)

    def yaw(t):
        return _sine(p.yaw_amplitude, p.yaw_rate, t)

    def still(t, offset):
        if isinstance(t, float):
            return Reference(tuple((center + offset).tolist()), (0.0,) * 3, (0.0,) * 3, 0.0, 0.0, 0.0)
        zeros = np.zeros(np.shape(t) + (3,))
        return Reference(center + offset + zeros, zeros, zeros, *(np.zeros(np.shape(t)),) * 3)

    if p.kind == "hover":
        return lambda t: still(t, 0.0)
    if p.kind == "step":
        step = np.asarray(p.step, dtype=float)
        return lambda t: still(t, (t >= p.step_time) * step if isinstance(t, float)
                               else np.multiply.outer(np.asarray(t) >= p.step_time, step))

    def helix(t):
        x = _sine(p.radius, p.angular_rate, t, np.pi / 2)
        y = _sine(p.radius, p.angular_rate, t)
        z = (p.climb_rate * t, p.climb_rate, 0.0)
        return _assemble(center, x, y, z, yaw(t))

    def figure_eight(t):
        x = _sine(p.radius, p.angular_rate, t)
        y = _sine(p.radius / 2, 2 * p.angular_rate, t)
        return _assemble(center, x, y, (0.0, 0.0, 0.0), yaw(t))

    return {"helix": helix, "figure_eight": figure_eight}[p.kind]


def _assemble(center, x, y, z, yaw) -> Reference:
    if np.ndim(x[0]) == 0:  # one time: tuples of floats (the fast path of the control loop)
        cx, cy, cz = center.tolist()
        return Reference((cx + x[0], cy + y[0], cz + z[0]), (x[1], y[1], z[1]), (x[2], y[2], z[2]), *yaw)
    pos, vel, acc = (np.stack(np.broadcast_arrays(x[i], y[i], z[i]), axis=-1) for i in range(3))
    return Reference(center + pos, vel, acc, *yaw)
