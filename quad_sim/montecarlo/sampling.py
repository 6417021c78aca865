"""Seeded variants: everything random about one run follows from its seed.

Run ``i`` of a sweep with master seed ``S`` has the seed
``run_seed(S, i)`` (53 bits from ``numpy.random.SeedSequence([S, i])``);
:func:`sample_variant` draws every random quantity of the run from
``numpy.random.default_rng(seed)`` in a fixed order and a fixed count,
whatever the sweep enables, so re-running a seed alone reproduces the run and
widening one range does not reshuffle the others. The pose noise sequence has
its own stream, :func:`noise_generator` (seeded by ``[seed, 1]``), and is the
same for every scheme (common random numbers: the schemes are compared on
identical variants).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from quad_gpebo_control.params import CHANNELS
from .spec import SweepSpec

__all__ = ["Variant", "run_seed", "sample_variant", "sample_variants", "noise_generator", "STATE_NAMES"]

STATE_NAMES = CHANNELS + ("vx", "vy", "vz", "p", "q", "r")
"""Names of the 12 state components (initial-state offsets)."""


def run_seed(master: int, index: int) -> int:
    """The seed of run ``index`` of a sweep seeded with ``master`` (53 bits)."""
    words = np.random.SeedSequence([int(master), int(index)]).generate_state(2, np.uint32)
    return (int(words[0]) << 21) ^ (int(words[1]) >> 11)


def noise_generator(seed: int) -> np.random.Generator:
    """The pose-noise stream of run ``seed`` (independent of the parameter draws)."""
    return np.random.default_rng([int(seed), 1])


@dataclass(frozen=True)
class Variant:
    """One randomised run: the plant's true values and the measurement it sees.

    Coefficients are the plant's (the controller and observer keep the
    scenario's nominal model); ``offset`` is added to ``plant.initial_state``.
    """

    seed: int
    index: int  # run index in the sweep; -1 for a seed re-run on its own
    mass: float  # [kg]
    inertia: tuple[float, float, float]  # [kg m^2]
    k_t: float
    k_c: float
    c_t: float
    c_m: float
    offset: tuple[float, ...]  # 12, state units
    position_noise: float  # std [m]
    attitude_noise: float  # std [rad]
    latency: int  # [steps]
    control_rate: float  # [Hz]
    actuator: str
    profile: str
    force_scale: float
    torque_scale: float

    @property
    def group(self) -> tuple[float, str]:
        """Runs of one group step together in a batch (same control rate and actuator mode)."""
        return (self.control_rate, self.actuator)

    def flat(self) -> dict:
        """One level of ``name: value`` (CSV columns)."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if f.name == "inertia":
                out.update(ix=v[0], iy=v[1], iz=v[2])
            elif f.name == "offset":
                out.update({f"d_{n}": x for n, x in zip(STATE_NAMES, v)})
            else:
                out[f.name] = v
        return out


def _pick(choices: tuple, u: float):
    return choices[min(int(u * len(choices)), len(choices) - 1)]


def _between(lo_hi: tuple[float, float], u: float) -> float:
    lo, hi = lo_hi
    return lo + (hi - lo) * u if hi > lo else lo


def sample_variant(spec: SweepSpec, seed: int, index: int = -1) -> Variant:
    """The variant of run ``seed`` under ``spec`` (see the module docstring)."""
    rng = np.random.default_rng(int(seed))
    model = rng.uniform(-1.0, 1.0, 8).tolist()  # mass, ix, iy, iz, k_t, k_c, c_t, c_m
    offset = rng.uniform(-1.0, 1.0, 12).tolist()
    u = rng.uniform(0.0, 1.0, 8).tolist()  # noise x2, scales x2, latency, rate, actuator, profile

    nominal = spec.scenario.plant.model
    unc = spec.uncertainty
    widths = (unc.mass, unc.inertia, unc.inertia, unc.inertia, unc.k_t, unc.k_c, unc.c_t, unc.c_m)
    values = (nominal.mass, *nominal.inertia, nominal.k_t, nominal.k_c, nominal.c_t, nominal.c_m)
    true = [v * (1.0 + w * r) if w else v for v, w, r in zip(values, widths, model)]
    o = spec.initial_offset
    half = (o.position,) * 3 + (o.attitude,) * 3 + (o.velocity,) * 3 + (o.rate,) * 3
    m, d = spec.measurement, spec.disturbance
    return Variant(
        seed=int(seed), index=int(index), mass=true[0], inertia=(true[1], true[2], true[3]), k_t=true[4],
        k_c=true[5], c_t=true[6], c_m=true[7], offset=tuple(h * r if h else 0.0 for h, r in zip(half, offset)),
        position_noise=_between(m.position_noise, u[0]), attitude_noise=_between(m.attitude_noise, u[1]),
        force_scale=_between(d.force_scale, u[2]), torque_scale=_between(d.torque_scale, u[3]),
        latency=int(_pick(m.latency, u[4])), control_rate=float(_pick(spec.rates, u[5])),
        actuator=str(_pick(spec.actuators, u[6])), profile=str(_pick(d.profiles, u[7])))


def sample_variants(spec: SweepSpec) -> list[Variant]:
    """All ``spec.runs`` variants of the sweep, in run order."""
    return [sample_variant(spec, run_seed(spec.seed, i), i) for i in range(spec.runs)]
