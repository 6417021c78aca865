"""Disturbance profiles: small composable pieces of time, and the grammar of the params file.

Every profile is a callable ``profile(t) -> value`` with ``t`` in seconds:
a Python float (the fast path of the simulation loop) or an array of times.
Pieces are combined with :class:`Piecewise` (one piece per time interval) and
:class:`Sum`. :func:`parse_piece` reads one piece of a
:class:`~quad_gpebo_control.params.ProfileParams` (the params file validates
its pieces with it); :mod:`quad_sim.disturbances` builds the plant's F_d and
tau_d from them.

The paper's profile (its "multi-source disturbances"), as configured in
``config/paper.yaml``::

    F_d   = 0 | 3 | 3 - 0.2 t | 3 + 3 sin t | 0        on [0,10) [10,20) [20,30) [30,40) [40,inf)
    tau_d = 0 | 2 | 2 + 2 sin t | -2 | 0

Times are absolute (as in the paper), so ``ramp 3 -0.2`` starts at -1 at t = 20.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol, Sequence

import numpy as np

from .errors import ConfigError
from .numerics import sin

__all__ = ["Profile", "Constant", "Step", "Ramp", "Sine", "Piecewise", "Sum", "GRAMMAR", "parse_piece",
           "profile_from_params"]


class Profile(Protocol):
    """A scalar function of time."""

    def __call__(self, t: float | np.ndarray) -> float | np.ndarray: ...


@dataclass(frozen=True)
class Constant:
    value: float

    def __call__(self, t):
        return self.value if isinstance(t, float) else self.value + 0.0 * np.asarray(t, dtype=float)


@dataclass(frozen=True)
class Step:
    """``before`` for t < t0, ``after`` from t0 on."""

    t0: float
    before: float
    after: float

    def __call__(self, t):
        if isinstance(t, float):
            return self.before if t < self.t0 else self.after
        return np.where(np.asarray(t) < self.t0, self.before, self.after)


@dataclass(frozen=True)
class Ramp:
    """``offset + slope * t``."""

    offset: float
    slope: float

    def __call__(self, t):
        return self.offset + self.slope * (t if isinstance(t, float) else np.asarray(t, dtype=float))


@dataclass(frozen=True)
class Sine:
    """``offset + amplitude * sin(omega * t + phase)``."""

    offset: float
    amplitude: float
    omega: float
    phase: float = 0.0

    def __call__(self, t):
        if isinstance(t, float):
            return self.offset + self.amplitude * math.sin(self.omega * t + self.phase)
        return self.offset + self.amplitude * sin(self.omega * np.asarray(t, dtype=float) + self.phase)


@dataclass(frozen=True)
class Sum:
    """The sum of several profiles."""

    terms: tuple[Profile, ...]

    def __call__(self, t):
        return sum(term(t) for term in self.terms)


@dataclass(frozen=True)
class Piecewise:
    """``pieces[i](t)`` on ``[starts[i], starts[i+1])``; 0 before ``starts[0]``."""

    starts: tuple[float, ...]
    pieces: tuple[Profile, ...]

    def __call__(self, t):
        if isinstance(t, float):
            for start, piece in zip(reversed(self.starts), reversed(self.pieces)):
                if t >= start:
                    return piece(t)
            return 0.0
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        index = np.searchsorted(self.starts, t, side="right") - 1
        for i, piece in enumerate(self.pieces):
            mask = index == i
            if mask.any():
                out[mask] = piece(t[mask])
        return out


_GRAMMAR = {"constant": (Constant, 1, 1), "ramp": (Ramp, 2, 2), "sine": (Sine, 3, 4), "step": (Step, 3, 3)}
GRAMMAR = "'constant V' | 'ramp OFFSET SLOPE' | 'sine OFFSET AMPLITUDE OMEGA [PHASE]' | 'step T0 BEFORE AFTER'"


def parse_piece(text: str) -> Profile:
    """Parse one piece, e.g. ``"sine 3 3 1"`` -> ``Sine(3, 3, 1)``.

    Grammar: ``constant V`` | ``ramp OFFSET SLOPE`` | ``sine OFFSET AMPLITUDE
    OMEGA [PHASE]`` | ``step T0 BEFORE AFTER``.
    """
    text = str(text)
    shown = repr(text if len(text) <= 60 else text[:57] + "...")
    words = text.split()
    if not words or words[0] not in _GRAMMAR:
        raise ConfigError("pieces", f"got {shown}, which does not start with a piece name; allowed: {GRAMMAR}")
    cls, least, most = _GRAMMAR[words[0]]
    try:
        args = [float(w) for w in words[1:]]
    except ValueError:
        raise ConfigError("pieces", f"got {shown}, whose arguments are not all numbers; allowed: {GRAMMAR}") \
            from None
    if not least <= len(args) <= most or not all(math.isfinite(a) for a in args):
        raise ConfigError("pieces", f"got {shown}: '{words[0]}' takes {least}"
                          f"{'' if least == most else f'-{most}'} finite numbers; allowed: {GRAMMAR}")
    return cls(*args)


def profile_from_params(starts: Sequence[float], pieces: Sequence[str]) -> Piecewise:
    return Piecewise(tuple(float(s) for s in starts), tuple(parse_piece(p) for p in pieces))
