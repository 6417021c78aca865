"""The sweep file: what a Monte Carlo study varies, and by how much.

A plain YAML file (not a ROS params file) next to the scenario it perturbs,
e.g. ``config/sweep.yaml``::

    scenario: paper.yaml        # ROS 2 params file, relative to this file
    runs: 100                   # variants; every scheme runs every variant
    seed: 2024                  # master seed (run i's seed derives from it)
    duration: 20.0              # [s] per run (default: the scenario's plant.duration)
    schemes: [nftsm, eso, gpebo]
    batch_size: 512             # most runs stepped together in one process
    uncertainty:                # plant coefficient = nominal (1 + U(-x, x)); the
      mass: 0.1                 # controller and observer keep the nominal model
      inertia: 0.1              # I_x, I_y, I_z drawn independently
      k_t: 0.2
      k_c: 0.2
      c_t: 0.05
      c_m: 0.05
    measurement:                # what the observer and controller see
      position_noise: [0, 0.0005]  # std [m]: a number, or [low, high] drawn per run
      attitude_noise: [0, 0.001]   # std [rad]
      position_quantum: 0.0     # [m] rounding step (0: none)
      attitude_quantum: 0.0     # [rad]
      latency: [0, 1, 2]        # pose latency [control steps], one drawn per run
    control_rate: [1000.0]      # [Hz], one drawn per run; equal rates share batches
    actuator: [signed]          # actuator.mode per run: signed | limited
    initial_offset:             # added to plant.initial_state, U(-x, x) per component
      position: 0.1             # [m]
      attitude: 0.02            # [rad]
      velocity: 0.0             # [m/s]
      rate: 0.0                 # [rad/s]
    disturbance:
      force_scale: [0.5, 1.5]   # factor on F_d (number or [low, high])
      torque_scale: [0.5, 1.5]  # factor on tau_d
      profiles: [scenario, gusts]  # family per run; 'scenario' is the scenario's own
      families:                 # more families, in the scenario's piece grammar
        gusts:
          force: {starts: [0.0], pieces: ["sine 0 2 3"]}
          torque: {starts: [0.0], pieces: ["sine 0 1 2"]}
    divergence:                 # a run that crosses one of these is frozen and counted
      attitude: 80.0            # [deg] |phi| or |theta|
      position_error: 10.0      # [m] |p - p_d|
    settle: 5.0                 # [s] RMSE and peak are taken after this

Every key is optional except ``scenario``. Continuous quantities take a
number (fixed) or ``[low, high]`` (uniform per run); discrete ones take a
value or a list of choices (uniform per run). Any error raises
:class:`~quad_gpebo_control.errors.ConfigError` naming the key
(e.g. ``uncertainty.mass``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import SCHEMES, ProfileParams, Scenario, load_scenario

__all__ = ["SweepSpec", "Uncertainty", "Measurement", "InitialOffset", "DisturbanceSpec", "Divergence",
           "load_sweep", "sweep_from_dict", "UNCERTAIN"]

UNCERTAIN = ("mass", "inertia", "k_t", "k_c", "c_t", "c_m")
"""Model coefficients a sweep may perturb (keys of ``uncertainty``)."""


@dataclass(frozen=True)
class Uncertainty:
    """Relative half-widths: plant value = nominal (1 + U(-x, x)), 0 <= x < 1."""

    mass: float = 0.0
    inertia: float = 0.0
    k_t: float = 0.0
    k_c: float = 0.0
    c_t: float = 0.0
    c_m: float = 0.0


@dataclass(frozen=True)
class Measurement:
    """Pose corruption: delayed by ``latency`` steps, plus white noise, then rounded."""

    position_noise: tuple[float, float] = (0.0, 0.0)  # std range [m]
    attitude_noise: tuple[float, float] = (0.0, 0.0)  # std range [rad]
    position_quantum: float = 0.0  # [m]
    attitude_quantum: float = 0.0  # [rad]
    latency: tuple[int, ...] = (0,)  # choices [steps]

    @property
    def noisy(self) -> bool:
        return self.position_noise[1] > 0.0 or self.attitude_noise[1] > 0.0

    @property
    def quantised(self) -> bool:
        return self.position_quantum > 0.0 or self.attitude_quantum > 0.0

    @property
    def delayed(self) -> bool:
        return max(self.latency) > 0

    @property
    def active(self) -> bool:
        return self.noisy or self.quantised or self.delayed


@dataclass(frozen=True)
class InitialOffset:
    """Half-widths of the uniform offsets added to the initial state."""

    position: float = 0.0  # [m]
    attitude: float = 0.0  # [rad]
    velocity: float = 0.0  # [m/s]
    rate: float = 0.0  # [rad/s]


@dataclass(frozen=True)
class DisturbanceSpec:
    """Amplitude factors and profile families of F_d and tau_d."""

    force_scale: tuple[float, float] = (1.0, 1.0)
    torque_scale: tuple[float, float] = (1.0, 1.0)
    profiles: tuple[str, ...] = ("scenario",)
    families: tuple[tuple[str, ProfileParams, ProfileParams], ...] = ()  # (name, force, torque)

    def family(self, name: str) -> tuple[ProfileParams, ProfileParams] | None:
        """``(force, torque)`` of a named family; ``None`` for ``scenario``."""
        for n, force, torque in self.families:
            if n == name:
                return force, torque
        return None


@dataclass(frozen=True)
class Divergence:
    """Limits beyond which a run counts as diverged (checked every step)."""

    attitude: float = 80.0  # [deg], |phi| or |theta|
    position_error: float = 10.0  # [m], Euclidean

    @property
    def attitude_rad(self) -> float:
        return math.radians(self.attitude)


@dataclass(frozen=True)
class SweepSpec:
    """A validated sweep file (see the module docstring)."""

    scenario: Scenario
    scenario_path: str
    runs: int = 100
    seed: int = 0
    duration: float | None = None
    schemes: tuple[str, ...] = tuple(SCHEMES)
    batch_size: int = 512
    uncertainty: Uncertainty = field(default_factory=Uncertainty)
    measurement: Measurement = field(default_factory=Measurement)
    control_rate: tuple[float, ...] = ()  # empty: the scenario's
    actuator: tuple[str, ...] = ()  # empty: the scenario's
    initial_offset: InitialOffset = field(default_factory=InitialOffset)
    disturbance: DisturbanceSpec = field(default_factory=DisturbanceSpec)
    divergence: Divergence = field(default_factory=Divergence)
    settle: float = 5.0
    source: str = ""

    @property
    def run_duration(self) -> float:
        return self.scenario.plant.duration if self.duration is None else self.duration

    @property
    def rates(self) -> tuple[float, ...]:
        return self.control_rate or (self.scenario.plant.control_rate,)

    @property
    def actuators(self) -> tuple[str, ...]:
        return self.actuator or (self.scenario.plant.actuator.mode,)

    def replace(self, **changes: Any) -> SweepSpec:
        """A copy with top-level fields changed (command-line overrides), re-validated."""
        for key in ("runs", "seed", "batch_size"):
            if key in changes:
                changes[key] = _integer(key, changes[key], low=0 if key == "seed" else 1)
        if changes.get("duration") is not None:
            changes["duration"] = _number("duration", changes["duration"], low=0.0, low_open=True)
        if "schemes" in changes:
            changes["schemes"] = _schemes(changes["schemes"])
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------- validation helpers

def _number(key: str, value: Any, *, low: float | None = None, high: float | None = None,
            low_open: bool = False, high_open: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(key, f"must be a finite number, got {value!r}")
    v = float(value)
    if low is not None and (v < low or (low_open and v == low)):
        raise ConfigError(key, f"must be {'>' if low_open else '>='} {low:g}, got {v:g}")
    if high is not None and (v > high or (high_open and v == high)):
        raise ConfigError(key, f"must be {'<' if high_open else '<='} {high:g}, got {v:g}")
    return v


def _integer(key: str, value: Any, *, low: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        if isinstance(value, float) and value.is_integer():
            value = int(value)
        else:
            raise ConfigError(key, f"must be an integer, got {value!r}")
    if low is not None and value < low:
        raise ConfigError(key, f"must be >= {low}, got {value}")
    return int(value)


def _range(key: str, value: Any, *, low: float = 0.0) -> tuple[float, float]:
    """A number (fixed) or [low, high] (uniform)."""
    if isinstance(value, (list, tuple)):
        if len(value) != 2:
            raise ConfigError(key, f"must be a number or [low, high], got {len(value)} values")
        lo, hi = (_number(key, v, low=low) for v in value)
        if hi < lo:
            raise ConfigError(key, f"needs low <= high, got [{lo:g}, {hi:g}]")
        return lo, hi
    v = _number(key, value, low=low)
    return v, v


def _choices(key: str, value: Any, convert) -> tuple:
    items = list(value) if isinstance(value, (list, tuple)) else [value]
    if not items:
        raise ConfigError(key, "needs at least one value")
    return tuple(convert(f"{key}[{i}]", v) for i, v in enumerate(items))


def _schemes(value: Any) -> tuple[str, ...]:
    def scheme(key: str, v: Any) -> str:
        if v not in SCHEMES:
            raise ConfigError(key, f"unknown scheme {v!r}; allowed: {', '.join(SCHEMES)}")
        return str(v)

    out = _choices("schemes", value, scheme)
    if len(set(out)) != len(out):
        raise ConfigError("schemes", "lists a scheme twice")
    return out


def _mapping(key: str, value: Any, allowed) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(key, f"must be a mapping, got {type(value).__name__}")
    for k in value:
        if k not in allowed:
            raise ConfigError(f"{key}.{k}" if key else str(k), f"unknown key; allowed: {', '.join(allowed)}")
    return value


def _profile(key: str, value: Any) -> ProfileParams:
    body = _mapping(key, value, ("starts", "pieces", "gain"))
    kwargs: dict[str, Any] = {}
    try:
        if "starts" in body:
            kwargs["starts"] = _choices(f"{key}.starts", body["starts"], lambda k, v: _number(k, v, low=0.0))
        if "pieces" in body:
            kwargs["pieces"] = _choices(f"{key}.pieces", body["pieces"], lambda k, v: str(v))
        if "gain" in body:
            gain = _choices(f"{key}.gain", body["gain"], _number)
            if len(gain) != 3:
                raise ConfigError(f"{key}.gain", f"needs 3 values (x, y, z), got {len(gain)}")
            kwargs["gain"] = gain
        if "pieces" in kwargs and "starts" not in kwargs:
            kwargs["starts"] = (0.0,) if len(kwargs["pieces"]) == 1 else ()
        return ProfileParams(**kwargs)
    except ConfigError as err:
        if err.parameter.startswith(key):
            raise
        raise ConfigError(f"{key}.{err.parameter}", err.problem) from None


# ---------------------------------------------------------------- building

_TOP = ("scenario", "runs", "seed", "duration", "schemes", "batch_size", "uncertainty", "measurement",
        "control_rate", "actuator", "initial_offset", "disturbance", "divergence", "settle")


def sweep_from_dict(doc: Any, base: Path | None = None, source: str = "") -> SweepSpec:
    """Validate a parsed sweep file; ``base`` is the directory ``scenario`` is relative to."""
    doc = _mapping("", doc, _TOP)
    if "scenario" not in doc:
        raise ConfigError("scenario", "missing: the ROS 2 params file of the scenario to perturb")
    path = Path(str(doc["scenario"]))
    if not path.is_absolute() and base is not None:
        path = base / path
    if not path.exists():
        raise ConfigError("scenario", f"no such params file: {path}")
    scenario = load_scenario(path)
    kw: dict[str, Any] = {}

    if "runs" in doc:
        kw["runs"] = _integer("runs", doc["runs"], low=1)
    if "seed" in doc:
        kw["seed"] = _integer("seed", doc["seed"], low=0)
    if doc.get("duration") is not None:
        kw["duration"] = _number("duration", doc["duration"], low=0.0, low_open=True)
    if "schemes" in doc:
        kw["schemes"] = _schemes(doc["schemes"])
    if "batch_size" in doc:
        kw["batch_size"] = _integer("batch_size", doc["batch_size"], low=1)
    if "settle" in doc:
        kw["settle"] = _number("settle", doc["settle"], low=0.0)

    unc = _mapping("uncertainty", doc.get("uncertainty"), UNCERTAIN)
    kw["uncertainty"] = Uncertainty(**{k: _number(f"uncertainty.{k}", v, low=0.0, high=1.0, high_open=True)
                                       for k, v in unc.items()})

    meas = _mapping("measurement", doc.get("measurement"), [f.name for f in dataclasses.fields(Measurement)])
    mkw: dict[str, Any] = {}
    for k in ("position_noise", "attitude_noise"):
        if k in meas:
            mkw[k] = _range(f"measurement.{k}", meas[k])
    for k in ("position_quantum", "attitude_quantum"):
        if k in meas:
            mkw[k] = _number(f"measurement.{k}", meas[k], low=0.0)
    if "latency" in meas:
        mkw["latency"] = _choices("measurement.latency", meas["latency"], lambda k, v: _integer(k, v, low=0))
    kw["measurement"] = Measurement(**mkw)

    if "control_rate" in doc:
        kw["control_rate"] = _choices("control_rate", doc["control_rate"],
                                      lambda k, v: _number(k, v, low=0.0, low_open=True))
    if "actuator" in doc:
        def mode(k: str, v: Any) -> str:
            if v not in ("signed", "limited"):
                raise ConfigError(k, f"must be 'signed' or 'limited', got {v!r}")
            return str(v)

        kw["actuator"] = _choices("actuator", doc["actuator"], mode)

    off = _mapping("initial_offset", doc.get("initial_offset"), [f.name for f in dataclasses.fields(InitialOffset)])
    kw["initial_offset"] = InitialOffset(**{k: _number(f"initial_offset.{k}", v, low=0.0) for k, v in off.items()})

    dist = _mapping("disturbance", doc.get("disturbance"), ("force_scale", "torque_scale", "profiles", "families"))
    dkw: dict[str, Any] = {}
    for k in ("force_scale", "torque_scale"):
        if k in dist:
            dkw[k] = _range(f"disturbance.{k}", dist[k], low=-math.inf)
    families = []
    fam_doc = dist.get("families") or {}
    if not isinstance(fam_doc, dict):
        raise ConfigError("disturbance.families", "must map family names to {force, torque}")
    for name, body in fam_doc.items():
        key = f"disturbance.families.{name}"
        if name == "scenario":
            raise ConfigError(key, "'scenario' is reserved for the scenario's own profile")
        body = _mapping(key, body, ("force", "torque"))
        zero = {"pieces": ["constant 0"]}
        families.append((str(name), _profile(f"{key}.force", body.get("force", zero)),
                         _profile(f"{key}.torque", body.get("torque", zero))))
    dkw["families"] = tuple(families)
    if "profiles" in dist:
        known = ["scenario"] + [n for n, _, _ in families]

        def profile(k: str, v: Any) -> str:
            if v not in known:
                raise ConfigError(k, f"unknown profile family {v!r}; defined: {', '.join(known)}")
            return str(v)

        dkw["profiles"] = _choices("disturbance.profiles", dist["profiles"], profile)
    kw["disturbance"] = DisturbanceSpec(**dkw)

    div = _mapping("divergence", doc.get("divergence"), ("attitude", "position_error"))
    kw["divergence"] = Divergence(**{k: _number(f"divergence.{k}", v, low=0.0, low_open=True)
                                     for k, v in div.items()})
    return SweepSpec(scenario=scenario, scenario_path=str(path), source=source, **kw)


def load_sweep(path: str | Path) -> SweepSpec:
    """Read and validate a sweep file (``scenario`` is relative to the file's directory)."""
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as err:
        raise ConfigError("sweep_file", f"cannot read {path}: {err.strerror or err}") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        raise ConfigError("sweep_file", f"{path} is not valid YAML: {str(err).splitlines()[0]}") from None
    return sweep_from_dict(doc, path.resolve().parent, str(path))
