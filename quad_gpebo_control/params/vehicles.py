"""Shipped vehicles and the rules that derive a vehicle's scenario from its physical numbers.

A vehicle file ``config/vehicles/<name>.yaml`` is a ROS 2 params file layered
over a scenario (``config/paper.yaml``): a later file wins (:func:`.rosfile.merge_sections`).
It holds the vehicle's numbers (``model.*``, ``actuator.*``, ``rotors.order``),
each with its source in a comment, and the scenario settings this module
derives from them:

* :func:`auto_restart_period` -- ``gpebo.restart_period: auto``;
* :func:`disturbance_gains` -- the paper's disturbance schedule scaled to the
  vehicle's authority (``disturbance.force.gain``, ``disturbance.torque.gain``;
  written out in the file, checked against this rule by the tests).

See docs/vehicles.md ("Your own quadrotor").
"""

from __future__ import annotations

import math
from pathlib import Path

from ..errors import ConfigError, clean
from ..model import RigidBody, mixer

__all__ = ["RESTART_PERIOD_DECAY", "PAPER_FORCE_PEAK", "PAPER_TORQUE_PEAK", "vehicles_dir", "vehicle_names",
           "vehicle_path", "auto_restart_period", "hover_headroom", "disturbance_gains"]

RESTART_PERIOD_DECAY = 60.0 * 0.035 / 2.0
"""``T_r max|A_i|`` of the automatic restart period [1]: the documented 60 s on the paper's position
channels (``A = -k_t/m = -0.0175 1/s``), so that ``gamma Delta^2 ~ e^{4 A t}`` of the serving
instance decays by the same factor, ``e^{-4.2}``, before a restart on every vehicle."""

PAPER_FORCE_PEAK = 6.0
"""Peak of the paper's force schedule, ``|3 + 3 sin t|`` [m/s^2] (``config/paper.yaml``, 30-40 s)."""
PAPER_TORQUE_PEAK = 4.0
"""Peak of the paper's torque schedule, ``|2 + 2 sin t|`` [rad/s^2] (10-20 s)."""


def vehicles_dir() -> Path:
    """``config/vehicles`` beside the packaged scenario (source tree or installed share/)."""
    from .rosfile import default_config_path

    return default_config_path().parent / "vehicles"


def vehicle_names() -> list[str]:
    """The shipped vehicles (file stems in :func:`vehicles_dir`), sorted."""
    return sorted(p.stem for p in vehicles_dir().glob("*.yaml"))


def vehicle_path(name: str) -> Path:
    """The file of a shipped vehicle; an unknown name raises ConfigError naming ``vehicle``."""
    names = vehicle_names()
    if name not in names:
        raise ConfigError("vehicle", f"unknown vehicle {clean(name)!r}; allowed: {', '.join(names)} "
                          f"(files in {vehicles_dir()}), or layer your own vehicle file after the scenario")
    return vehicles_dir() / f"{name}.yaml"


def auto_restart_period(model) -> float:
    """``gpebo.restart_period: auto``: ``T_r = RESTART_PERIOD_DECAY / max_i |A_i|`` [s], 0 without drag.

    ``A_i`` are the channels' drag terms (:attr:`~quad_gpebo_control.model.RigidBody.drag`:
    ``-k_t/m`` on x, y, z, ``-k_c l/I_x``, ``-k_c l/I_y``, ``-k_c/I_z``). The DREM determinant of
    an instance of age ``t`` decays like ``e^{2 A t}`` (observers/restarting.py), so the fastest
    channel sets the period: 60 s for the paper's vehicle, 2.35 s for RotorPy's Hummingbird.
    """
    fastest = max(-a for a in RigidBody.from_params(model).drag)
    return RESTART_PERIOD_DECAY / fastest if fastest > 0.0 else 0.0


def hover_headroom(model, actuator) -> tuple[float, tuple[float, float, float]]:
    """The accelerations the rotors can add at hover, level: (collective [m/s^2], (roll, pitch, yaw) [rad/s^2]).

    Collective: all rotors from the hover speed to ``rotor_speed_max``. Each torque axis: the
    rotors' squared speeds moved by ``+-d`` from hover in that axis's mixer pattern, ``d`` the
    smaller of the room up (to ``rotor_speed_max``) and down (to ``rotor_speed_min``); the
    accelerations are the model's own (:func:`~quad_gpebo_control.model.mixer`,
    :meth:`~quad_gpebo_control.model.RigidBody.channel_inputs`). A vehicle that cannot hover
    within its rotor limits raises ConfigError naming ``actuator.rotor_speed_max``.
    """
    body = RigidBody.from_params(model)
    w_h = body.hover_speed()
    lo, hi = actuator.rotor_speed_min, actuator.rotor_speed_max
    if not lo < w_h < hi:
        raise ConfigError("actuator.rotor_speed_max", f"hover needs {w_h:.6g} rad/s, outside the rotor limits "
                          f"[{lo!r}, {hi!r}] rad/s; allowed: rotor_speed_min < hover speed < rotor_speed_max")
    level = (0.0, 0.0, 0.0)
    collective = body.channel_inputs(mixer([hi] * 4, body), level)[2]
    d = min(hi * hi - w_h * w_h, w_h * w_h - lo * lo)
    torques = []
    for axis, signs in ((3, (-1, 1, 1, -1)), (4, (1, -1, 1, -1)), (5, (1, 1, -1, -1))):  # U2, U3, U4 patterns
        omega = [math.sqrt(w_h * w_h + s * d) for s in signs]
        torques.append(abs(body.channel_inputs(mixer(omega, body), level)[axis]))
    return collective, (torques[0], torques[1], torques[2])


def _paper_share() -> float:
    """The share of its collective headroom the paper's force schedule takes on the paper's vehicle.

    The paper's model, ``rotor_speed_max`` 1000 rad/s (thrust/weight 2.25): 6 / 12.3 = 0.49.
    """
    from .schema import ActuatorParams, ModelParams

    collective, _ = hover_headroom(ModelParams(), ActuatorParams(mode="limited"))
    return PAPER_FORCE_PEAK / collective


def disturbance_gains(model, actuator) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The paper's disturbance schedule scaled to a vehicle's authority: (force gain (3), torque gain (3)).

    Rule: a channel's schedule keeps the paper's shape and times; its gain is
    ``min(1, share * headroom / peak)``, ``headroom`` from :func:`hover_headroom` (collective for
    x, y, z; per axis for roll, pitch, yaw), ``peak`` the paper schedule's peak (6 m/s^2, 4
    rad/s^2) and ``share`` = 0.49, the share of its collective headroom the paper's force schedule
    takes on the paper's own vehicle (:func:`_paper_share`). So no vehicle sees a harder schedule
    than the paper's, and a weaker one sees the same share of its authority as the paper's
    vehicle. For ``signed`` (reversible, unlimited) rotors the gains are 1: the paper's schedule.
    """
    if actuator.mode == "signed":
        return (1.0, 1.0, 1.0), (1.0, 1.0, 1.0)
    share = _paper_share()
    collective, torques = hover_headroom(model, actuator)
    force = min(1.0, share * collective / PAPER_FORCE_PEAK)
    return (force, force, force), tuple(min(1.0, share * a / PAPER_TORQUE_PEAK) for a in torques)
