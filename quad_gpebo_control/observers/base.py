"""The observer contract and the exact linear filter bank the observers share.

Every observer sees, once per sample ``k`` (time ``t_k = k h``):

* ``y``: the measured pose ``[x, y, z, phi, theta, psi]`` at ``t_k`` (6 values:
  floats, or (B,) arrays for a batch; see :data:`~quad_gpebo_control.numerics.Value`);
* ``b0``, ``b1``: the known channel inputs ``b_i`` (see
  :meth:`quad_gpebo_control.model.RigidBody.channel_inputs`) at ``t_{k-1}`` and
  ``t_k`` for the command that was held over ``[t_{k-1}, t_k]``;

and returns an :class:`Estimate` of the unmeasured velocities ``x_2`` and the
lumped disturbances ``eta_2`` at ``t_k``. Channels are the paper's
``i = x, y, z, phi, theta, psi``, each of the form

    x1' = x2,    x2' = A_i x2 + b_i + eta_2i.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import numpy as np

__all__ = ["Estimate", "Observer", "LinearStep"]


@dataclass(frozen=True)
class Estimate:
    """Observer output at one sample, 6 values over (x, y, z, phi, theta, psi)."""

    velocity: list  # x_2 hat: m/s (world) and Euler-angle rates rad/s
    disturbance: list  # eta_2 hat: m/s^2 and rad/s^2


class Observer(Protocol):
    """What the controller needs from an observer."""

    period: float

    def reset(self, y) -> Estimate:
        """Start from the first measurement ``y`` (6) at ``t_0``."""

    def update(self, y, b0, b1) -> Estimate:
        """Advance one sample: ``y`` at ``t_k``, inputs ``b0``/``b1`` at the ends of the held interval."""


class LinearStep:
    """One exact step of ``s' = A s + B u`` for ``u`` linear over the step.

    Built from :func:`~quad_gpebo_control.numerics.foh_discretise`'s
    ``(Phi, Gamma0, Gamma1)``: ``s <- Phi s + Gamma0 u(0) + Gamma1 u(h)``.

    The map is evaluated component by component so that it works on floats
    (one run) and (B,) arrays (a batch) alike. For speed it is compiled once
    into a Python function whose sums of products have the coefficients as
    literals (``repr`` of a float round-trips exactly) and skip exact zeros;
    a generic loop over coefficient lists costs about five times more.
    """

    def __init__(self, phi: np.ndarray, gamma0: np.ndarray | None = None, gamma1: np.ndarray | None = None):
        # [Phi, Gamma0, Gamma1] side by side: what the compiled kernels step (quad_gpebo_control.kernels)
        self.matrix = np.hstack([np.asarray(m, dtype=float) for m in (phi, gamma0, gamma1) if m is not None])
        terms = []
        for i in range(len(phi)):
            row = [f"{float(c)!r} * s[{j}]" for j, c in enumerate(phi[i]) if c != 0.0]
            for name, g in (("u0", gamma0), ("u1", gamma1)):
                if g is not None:
                    row += [f"{float(c)!r} * {name}[{j}]" for j, c in enumerate(g[i]) if c != 0.0]
            terms.append(" + ".join(row) or "0.0 * s[0]")
        source = "def step(s, u0=None, u1=None):\n    return [" + ",\n            ".join(terms) + "]\n"
        namespace: dict = {}
        exec(compile(source, "<LinearStep>", "exec"), namespace)  # noqa: S102 - generated from numbers only
        self.source = source
        self._step = namespace["step"]

    def __call__(self, s, u0=None, u1=None) -> list:
        return self._step(s, u0, u1)
