"""The parameter schemas: one frozen dataclass per node and per group, and the choices they allow.

Parameter names are the dotted ROS names: the dataclass field ``mass`` of the
section ``model`` is the ROS parameter ``model.mass``. Each leaf field carries
its unit, description and allowed range in its metadata (:func:`param`), from
which :mod:`.spec` derives the parameter descriptions the nodes declare and
:mod:`.validation` checks values. A schema's own cross-field checks live in
its ``__post_init__`` and raise :class:`~quad_gpebo_control.errors.ConfigError`
naming the field.

The choice tuples below are the one definition of each set of allowed
strings; the code that acts on them imports them from here.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from fractions import Fraction
from typing import Any

from ..errors import ConfigError, show
from ..profiles import parse_piece

__all__ = [
    "NODE_NAMES", "CHANNELS", "SCHEMES", "OBSERVER_KINDS", "ACTUATOR_MODES", "WATCHDOG_ACTIONS", "TIMINGS", "LOOPS",
    "PLANT_BACKENDS", "WIND_KINDS", "ROTORPY_INTEGRATORS", "ROTOR_SPEED_SOURCES", "MOVED_PARAMETERS",
    "TRAJECTORY_KINDS", "FILTER_STARTS",
    "FILTER_SCHEMES", "SMOOTHING_KINDS", "EXECUTORS", "STORAGES", "TIME_SOURCES", "param",
    "section", "ModelParams", "ActuatorParams", "RotorParams", "ROTOR_COUNT", "ProfileParams", "DisturbanceParams",
    "WatchdogParams", "RotorpyParams", "PlantParams", "GpeboParams", "EsoParams", "ObserverParams", "SmcGains",
    "TrajectoryParams",
    "CommandFilterParams", "SmoothingParams", "ControllerParams", "NODE_SCHEMAS", "Scenario",
]

NODE_NAMES = ("plant", "observer", "controller")
CHANNELS = ("x", "y", "z", "phi", "theta", "psi")

# scheme ids of the paper's study -> the observer kind each runs (no observer: the NFTSM baseline)
SCHEMES = {"nftsm": "none", "eso": "eso", "gpebo": "gpebo"}
OBSERVER_KINDS = ("gpebo", "eso", "none")
ACTUATOR_MODES = ("signed", "limited")
WATCHDOG_ACTIONS = ("hold", "hover", "cut")
TIMINGS = ("lockstep", "realtime")
LOOPS = ("sampled", "continuous")
PLANT_BACKENDS = ("numba", "rotorpy")
WIND_KINDS = ("none", "constant", "sinusoid")
ROTORPY_INTEGRATORS = ("rk45", "rk4")
ROTOR_SPEED_SOURCES = ("command", "modelled", "measured")
# parameters that moved: old dotted name (its tail) -> where it is now
MOVED_PARAMETERS = {"rotorpy.motor_time_constant": "model.motor_time_constant"}
TRAJECTORY_KINDS = ("helix", "hover", "step", "figure_eight")
FILTER_STARTS = ("command", "attitude")
FILTER_SCHEMES = ("zoh", "foh", "implicit")
SMOOTHING_KINDS = ("none", "regularised", "implicit")
# node-local parameters (.spec.NODE_LOCAL)
EXECUTORS = ("events", "single")
STORAGES = ("mcap", "sqlite3")  # == bag.writer.STORAGES (tested)
TIME_SOURCES = ("header", "receive")  # == bag.recorder_node.TIME_SOURCES (tested)


def param(default: Any, doc: str, *, unit: str = "", low: float | None = None, high: float | None = None,
          low_open: bool = False, high_open: bool = False, choices: tuple[str, ...] | None = None,
          read_only: bool = False, ros_name: str | None = None, words: tuple[str, ...] = ()) -> Any:
    """A leaf parameter: default, description, unit and allowed range.

    ``low``/``high`` bound every element (inclusive unless ``*_open``);
    ``choices`` lists the allowed strings; ``read_only`` parameters cannot be
    changed while a node runs; ``ros_name`` overrides the field name (for
    names that are Python keywords, such as ``lambda``); ``words`` are strings a
    number parameter also takes (``'auto'``: resolved by the schema).
    """
    meta = dict(doc=doc, unit=unit, low=low, high=high, low_open=low_open, high_open=high_open,
                choices=choices, read_only=read_only, ros_name=ros_name, words=words)
    return field(default=default, metadata=meta)


def section(cls: type) -> Any:
    """A nested group of parameters (a dataclass), e.g. ``model``."""
    return field(default_factory=cls, metadata=dict(section=True))


def _positive(doc: str, default: Any, unit: str = "", **kw: Any) -> Any:
    return param(default, doc, unit=unit, low=0.0, low_open=True, **kw)


def _control_rate() -> Any:
    return _positive("control (sample) rate: pose published and command held once per period", 1000.0, "Hz",
                     read_only=True)


@dataclass(frozen=True)
class ModelParams:
    """Rigid-body model of the paper (shared nominal values)."""

    mass: float = _positive("m, vehicle mass", 2.0, "kg", read_only=True)
    gravity: float = _positive("g, gravitational acceleration", 9.8, "m/s^2", read_only=True)
    inertia: tuple[float, float, float] = _positive("I_x, I_y, I_z, principal moments of inertia",
                                                    (1.25, 1.25, 2.5), "kg m^2", read_only=True)
    arm_length: float = _positive("l, rotor arm length", 0.35, "m", read_only=True)
    k_t: float = param(0.035, "k_t, translational drag coefficient", unit="N/(m/s)", low=0.0, read_only=True)
    k_c: float = param(0.011, "k_c, rotational drag coefficient", unit="N m/(rad/s)", low=0.0, read_only=True)
    c_t: float = _positive("C_T, rotor thrust coefficient (thrust = C_T w|w|)", 1.105e-5, "N/(rad/s)^2",
                           read_only=True)
    c_m: float = _positive("C_m, rotor drag-moment coefficient", 1.779e-7, "N m/(rad/s)^2", read_only=True)
    motor_time_constant: float = param(0.0, "tau_m, first-order motor lag w' = (w_cmd - w)/tau_m of every rotor "
                                       "(quad_gpebo_control/model.py); 0 = instant rotors (the paper)", unit="s",
                                       low=0.0, read_only=True)


@dataclass(frozen=True)
class ActuatorParams:
    """How rotor speeds are realised: the vehicle's rotor limits (fail safe: 'limited' unless declared)."""

    mode: str = param("limited", "'limited' (default, real rotors): w in [rotor_speed_min, rotor_speed_max]; "
                      "'signed': reversible rotors, thrust = C_T w|w|, only where declared (the paper's scenario "
                      "declares it to reproduce the paper)", choices=ACTUATOR_MODES, read_only=True)
    rotor_speed_min: float = param(0.0, "smallest rotor speed in 'limited' mode (the allocation keeps every "
                                   "rotor in [rotor_speed_min, rotor_speed_max], giving up yaw first)", unit="rad/s",
                                   low=0.0, read_only=True)
    rotor_speed_max: float = _positive("largest rotor speed in 'limited' mode", 1000.0, "rad/s", read_only=True)

    def __post_init__(self) -> None:
        if self.rotor_speed_min >= self.rotor_speed_max:
            raise ConfigError("rotor_speed_min", f"got {self.rotor_speed_min!r} rad/s with rotor_speed_max "
                              f"{self.rotor_speed_max!r} rad/s; allowed: rotor_speed_min < rotor_speed_max")


ROTOR_COUNT = 4


@dataclass(frozen=True)
class RotorParams:
    """The rotor numbering on the ``rotor_speeds`` topic (the layout itself is the paper's X, docs/vehicles.md).

    The core numbers the rotors as the paper's mixer does: 1 back-right, 2
    front-left, 3 back-left, 4 front-right (1, 2 spin clockwise seen from
    above, 3, 4 counter-clockwise; U4 > 0 turns the vehicle counter-clockwise).
    ``order[j]`` is the core rotor carried as the topic's ``rotor_{j+1}``
    (``velocity[j]``), so a plant that numbers its rotors otherwise (PX4,
    Gazebo, RotorPy) is bridged by this parameter, not by reordering code.
    """

    order: tuple[int, ...] = param((1, 2, 3, 4), "core rotor (the paper's numbering) carried as rotor_1..rotor_4 "
                                   "on rotor_speeds: a permutation of 1, 2, 3, 4 (PX4 / Gazebo x500: [4, 3, 2, 1], "
                                   "RotorPy: [2, 4, 1, 3])", low=1, high=ROTOR_COUNT, read_only=True)

    def __post_init__(self) -> None:
        if sorted(self.order) != list(range(1, ROTOR_COUNT + 1)):
            raise ConfigError("order", f"got {show(list(self.order))}; allowed: a permutation of 1, 2, 3, 4 "
                              "(each core rotor once)")


@dataclass(frozen=True)
class ProfileParams:
    """A disturbance profile, piecewise in time, applied to three axes.

    ``pieces[i]`` holds from ``starts[i]`` to ``starts[i+1]`` (the last one
    forever); before ``starts[0]`` the value is 0. Piece grammar, all in
    absolute time t [s]: ``constant V`` | ``ramp OFFSET SLOPE`` (OFFSET +
    SLOPE t) | ``sine OFFSET AMPLITUDE OMEGA [PHASE]`` (OFFSET + AMPLITUDE
    sin(OMEGA t + PHASE)) | ``step T0 BEFORE AFTER``.
    """

    starts: tuple[float, ...] = param((0.0,), "start time of each piece", unit="s", low=0.0)
    pieces: tuple[str, ...] = param(("constant 0",), "piece definitions (see grammar)")
    gain: tuple[float, float, float] = param((1.0, 1.0, 1.0), "per-axis factor on the profile")

    def __post_init__(self) -> None:
        if len(self.starts) != len(self.pieces):
            raise ConfigError("pieces", f"got {len(self.pieces)} pieces for {len(self.starts)} start times; "
                              "allowed: one piece per start time")
        if any(b <= a for a, b in zip(self.starts, self.starts[1:])):
            raise ConfigError("starts", f"got {show(self.starts)}; allowed: strictly increasing times in [0, inf)")
        for text in self.pieces:
            parse_piece(text)


def _paper_force() -> ProfileParams:
    return ProfileParams(starts=(0.0, 10.0, 20.0, 30.0, 40.0),
                         pieces=("constant 0", "constant 3", "ramp 3 -0.2", "sine 3 3 1", "constant 0"))


def _paper_torque() -> ProfileParams:
    return ProfileParams(starts=(0.0, 10.0, 20.0, 30.0, 40.0),
                         pieces=("constant 0", "constant 2", "sine 2 2 1", "constant -2", "constant 0"))


@dataclass(frozen=True)
class DisturbanceParams:
    """F_d (x, y, z) and tau_d (phi, theta, psi), both entering as accelerations."""

    force: ProfileParams = field(default_factory=_paper_force, metadata=dict(section=True))
    torque: ProfileParams = field(default_factory=_paper_torque, metadata=dict(section=True))


@dataclass(frozen=True)
class WatchdogParams:
    """What the plant does when commands stop arriving (real-time mode)."""

    timeout: float = _positive("time without a fresh command before the watchdog acts", 0.1, "s")
    action: str = param("hold", "'hold': keep the last command; 'hover': hover thrust, no torque; "
                        "'cut': all rotors stopped", choices=WATCHDOG_ACTIONS)


@dataclass(frozen=True)
class RotorpyParams:
    """RotorPy's own vehicle coefficients and wind (``plant.backend: rotorpy``; quad_sim/rotorpy_plant.py).

    Named as in RotorPy's ``quad_params``; mass, inertia, arm length, C_T
    (``k_eta``), C_m (``k_m``), the motor time constant (``tau_m``) and the rotor speed range come from
    ``model`` and ``actuator``. Defaults: no aerodynamics beyond the rotors' thrust.
    """

    c_d: tuple[float, float, float] = param((0.0, 0.0, 0.0), "c_Dx, c_Dy, c_Dz: parasitic (quadratic) drag "
                                            "per body axis", unit="N/(m/s)^2", low=0.0, read_only=True)
    k_d: float = param(0.0, "rotor drag (H-force) coefficient", unit="kg/rad", low=0.0, read_only=True)
    k_z: float = param(0.0, "induced inflow coefficient", unit="kg/rad", low=0.0, read_only=True)
    k_h: float = param(0.0, "translational lift coefficient", unit="kg/m", low=0.0, read_only=True)
    k_flap: float = param(0.0, "flapping moment coefficient", unit="kg m/rad", low=0.0, read_only=True)
    aero: bool = param(True, "RotorPy's aerodynamic wrenches (parasitic drag, rotor drag, lift) on",
                       read_only=True)
    integrator: str = param("rk45", "'rk45': RotorPy's own step (scipy solve_ivp, adaptive); 'rk4': one "
                            "classical RK4 step of RotorPy's derivative per control period (faster)",
                            choices=ROTORPY_INTEGRATORS, read_only=True)
    external_disturbance: bool = param(True, "apply the disturbance profiles (plant.disturbance) as well, as "
                                       "accelerations: F_d on the linear, tau_d on the body angular "
                                       "acceleration", read_only=True)
    wind: str = param("none", "RotorPy wind profile: 'none', 'constant' (wind_velocity) or 'sinusoid' "
                      "(wind_velocity + wind_amplitude sin(2 pi wind_frequency t))", choices=WIND_KINDS,
                      read_only=True)
    wind_velocity: tuple[float, float, float] = param((0.0, 0.0, 0.0), "mean wind, world frame", unit="m/s",
                                                      read_only=True)
    wind_amplitude: tuple[float, float, float] = param((0.0, 0.0, 0.0), "sinusoid wind amplitude per axis",
                                                       unit="m/s", read_only=True)
    wind_frequency: tuple[float, float, float] = param((0.0, 0.0, 0.0), "sinusoid wind frequency per axis",
                                                       unit="Hz", low=0.0, read_only=True)


@dataclass(frozen=True)
class VehicleParams:
    """The vehicle as both ends of the rotor speeds see it: model, rotor order, actuator, control rate (the
    first fields of the plant's and the controller's parameters)."""

    model: ModelParams = section(ModelParams)
    rotors: RotorParams = section(RotorParams)
    actuator: ActuatorParams = section(ActuatorParams)
    control_rate: float = _control_rate()


@dataclass(frozen=True)
class PlantParams(VehicleParams):
    """Parameters of the plant simulator node."""

    integration_substeps: int = param(1, "RK4 steps per control period", low=1, read_only=True)
    duration: float = _positive("length of the run", 50.0, "s", read_only=True)
    initial_state: tuple[float, ...] = param((0.0,) * 12, "x, y, z [m], phi, theta, psi [rad], then their "
                                             "rates [m/s, rad/s]", read_only=True)
    disturbance: DisturbanceParams = section(DisturbanceParams)
    watchdog: WatchdogParams = section(WatchdogParams)
    backend: str = param("numba", "the simulated vehicle: 'numba' (the paper's model, compiled; quad_sim/plant.py) "
                         "or 'rotorpy' (RotorPy's Multirotor, an optional extra: pip install -e .[rotorpy]; "
                         "quad_sim/rotorpy_plant.py)", choices=PLANT_BACKENDS, read_only=True)
    rotorpy: RotorpyParams = section(RotorpyParams)
    loop: str = param("sampled", "offline runner only: 'sampled' (the nodes' loop: observer and controller once "
                      "per period, rotor speeds held) or 'continuous' (the paper-style reference: controller, "
                      "command filter and observer evaluated at every RK4 stage, quad_sim/offline/continuous.py)",
                      choices=LOOPS, read_only=True)

    def __post_init__(self) -> None:
        if len(self.initial_state) != 12:
            raise ConfigError("initial_state", f"needs 12 values, got {len(self.initial_state)}")


@dataclass(frozen=True)
class GpeboParams:
    """Adaptive reduced-order GPEBO, per channel (x, y, z, phi, theta, psi)."""

    lam: float = _positive("lambda, LRE filter and DREM forgetting rate", 500.0, "1/s", read_only=True,
                           ros_name="lambda")
    gamma: tuple[float, ...] = _positive("gamma, adaptation gain per channel", (0.44,) * 6)
    rho: float = param(0.5, "rho, finite-time output threshold", low=0.0, high=1.0, low_open=True,
                       high_open=True)
    a1: tuple[float, ...] = _positive("a_i1, gain of DREM filter H_1 = a_1/(s + b_1)", (144914.0,) * 6,
                                      read_only=True)
    b1: tuple[float, ...] = _positive("b_i1, pole of DREM filter H_1", (7.04,) * 6, "1/s", read_only=True)
    a2: tuple[float, ...] = _positive("a_i2, gain of DREM filter H_2", (250.0,) * 6, read_only=True)
    b2: tuple[float, ...] = _positive("b_i2, pole of DREM filter H_2", (2000.0,) * 6, "1/s", read_only=True)
    substeps: int = param(1, "substeps per sample for the DREM products (filters are exact)", low=1,
                          read_only=True)
    restart_period: float | str = param(0.0, "T_r, time between restarts of the dynamic extension: two staggered "
                                        "instances with a smooth hand-over keep adaptation alive in long flights "
                                        "(observers/restarting.py); 0 = off (the paper); 'auto': from the "
                                        "vehicle's drag, T_r = 1.05 / max|A_i| (params/vehicles.py)", unit="s",
                                        low=0.0, read_only=True, words=("auto",))
    handover: float = param(1.0, "length of the smooth blend from the old to the restarted instance "
                            "(used when restart_period > 0; 0 = switch at once)", unit="s", low=0.0,
                            read_only=True)
    health_threshold: float = _positive("adaptation health: the observer node warns and counts the steps on which "
                                        "gamma Delta^2 of a channel is below this (it has stopped adapting; default: "
                                        "a decade above the paper's fastest disturbance, 1 rad/s)", 10.0, "1/s")

    def __post_init__(self) -> None:
        if isinstance(self.restart_period, str):
            return  # 'auto': resolved (and checked against handover) by ObserverParams, which knows the model
        if self.restart_period > 0.0 and self.handover >= self.restart_period:
            raise ConfigError("handover", f"got {self.handover!r} s with restart_period {self.restart_period!r} s; "
                              "allowed: handover < restart_period")


@dataclass(frozen=True)
class EsoParams:
    """Linear extended state observer, bandwidth-parameterised (gains 3w, 3w^2, w^3)."""

    bandwidth: tuple[float, ...] = _positive("w_o, observer bandwidth per channel", (500.0,) * 6, "rad/s")


@dataclass(frozen=True)
class ObserverParams:
    """Parameters of the observer node."""

    model: ModelParams = section(ModelParams)
    rotors: RotorParams = section(RotorParams)
    control_rate: float = _control_rate()
    kind: str = param("gpebo", "'gpebo' (ARGPEBO), 'eso' (linear ESO) or 'none' (finite-difference velocity, "
                      "no disturbance estimate)", choices=OBSERVER_KINDS, read_only=True)
    gpebo: GpeboParams = section(GpeboParams)
    eso: EsoParams = section(EsoParams)
    rotor_speeds: str = param("modelled", "the rotor speeds the observer's model is fed at each pose: 'command' "
                              "(what the controller sent, held over the period: instant rotors, the paper), "
                              "'modelled' (default: the command through the motor model of "
                              "model.motor_time_constant; equal to 'command' when it is 0) or 'measured' (what the "
                              "rotors report at the pose's stamp, topic rotor_speeds/measured of the plant)",
                              choices=ROTOR_SPEED_SOURCES, read_only=True)

    def __post_init__(self) -> None:
        if self.gpebo.restart_period != "auto":
            return
        from .vehicles import auto_restart_period

        period = auto_restart_period(self.model)
        if 0.0 < period <= self.gpebo.handover:
            raise ConfigError("gpebo.restart_period", f"'auto' gives {period:.3g} s for this vehicle, not above "
                              f"gpebo.handover {self.gpebo.handover!r} s; allowed: a number > handover, or a "
                              "shorter handover")
        object.__setattr__(self, "gpebo", dataclasses.replace(self.gpebo, restart_period=period))


@dataclass(frozen=True)
class SmcGains:
    """CNFTSM gains of one loop (three channels): see :mod:`quad_gpebo_control.control.cnftsm`."""

    alpha: tuple[float, float, float] = _positive("alpha_i", (1.0, 1.0, 1.0))
    beta: tuple[float, float, float] = _positive("beta_i", (1.0, 1.0, 1.0))
    m: tuple[int, int, int] = param((7, 7, 7), "m_i, odd, 1 < p/q < m/n < 2", low=1)
    n: tuple[int, int, int] = param((5, 5, 5), "n_i, odd", low=1)
    p: tuple[int, int, int] = param((15, 15, 15), "p_i, odd", low=1)
    q: tuple[int, int, int] = param((13, 13, 13), "q_i, odd", low=1)
    k1: tuple[float, float, float] = _positive("k_i1, linear reaching gain", (1.0, 1.0, 1.0))
    k2: tuple[float, float, float] = _positive("k_i2, switching gain", (0.8, 0.8, 0.8))

    def __post_init__(self) -> None:
        rule = "positive odd integers with 1 < p/q < m/n < 2 (each channel)"
        for name in ("m", "n", "p", "q"):
            if any(v % 2 == 0 for v in getattr(self, name)):
                raise ConfigError(name, f"got {show(getattr(self, name))}, not all odd; allowed: {rule}")
        for i in range(3):
            pq = Fraction(self.p[i], self.q[i])
            mn = Fraction(self.m[i], self.n[i])
            if 1 < pq < mn < 2:
                continue
            # name the ratio that breaks the chain: m/n outside (1, 2), else p/q
            name = "m" if not 1 < mn < 2 else "p"
            raise ConfigError(name, f"got p/q = {self.p[i]}/{self.q[i]}, m/n = {self.m[i]}/{self.n[i]} "
                              f"(channel {i}); allowed: {rule}")


def _attitude_gains() -> SmcGains:
    return SmcGains(alpha=(13.0,) * 3, beta=(15.0,) * 3, m=(9,) * 3, n=(5,) * 3, p=(5,) * 3, q=(3,) * 3,
                    k1=(40.0, 40.0, 30.0), k2=(3.0,) * 3)


@dataclass(frozen=True)
class TrajectoryParams:
    """Reference trajectory: see :mod:`quad_gpebo_control.control.trajectories`."""

    kind: str = param("helix", "'helix' (paper), 'hover', 'step' or 'figure_eight'",
                      choices=TRAJECTORY_KINDS, read_only=True)
    center: tuple[float, float, float] = param((0.0, 0.0, 2.0), "centre (helix: at t = 0)", unit="m")
    radius: float = param(1.0, "helix / figure-eight radius", unit="m", low=0.0)
    angular_rate: float = param(0.5, "angular rate along the path", unit="rad/s")
    climb_rate: float = param(0.1, "helix climb rate", unit="m/s")
    yaw_amplitude: float = param(math.pi / 3, "yaw reference amplitude psi_d = A sin(w t)", unit="rad")
    yaw_rate: float = param(0.5, "yaw reference angular rate w", unit="rad/s")
    step: tuple[float, float, float] = param((1.0, 1.0, 1.0), "step size (kind 'step')", unit="m")
    step_time: float = param(1.0, "time of the step (kind 'step')", unit="s", low=0.0)


@dataclass(frozen=True)
class CommandFilterParams:
    """Second-order filter giving phi_d, theta_d and their first two derivatives."""

    natural_frequency: float = _positive("w_n", 100.0, "rad/s")
    damping: float = _positive("zeta", 1.0)
    start: str = param("command", "initial filter state: 'command' (phi_d, theta_d start at the first command) or "
                       "'attitude' (at the measured roll and pitch); rates zero in both",
                       choices=FILTER_STARTS, read_only=True)
    scheme: str = param("zoh", "discretisation in the sampled loop: 'zoh' (exact samples of the filter driven by "
                        "the held command), 'foh' (command linear between samples) or 'implicit' (the command "
                        "at t_k held over the period before it: a direct feed-through that costs Y ISE x5.8 at 1 kHz)",
                        choices=FILTER_SCHEMES, read_only=True)


@dataclass(frozen=True)
class SmoothingParams:
    """Remedy for the sampled law's chattering: how the shaping term's e'^{2-p/q} is evaluated (docs/smoothness.md)."""

    kind: str = param("none", "'none' (the paper's sign(e')|e'|^(2-p/q)), 'regularised' (its secant inside "
                      "|e'| < width w_h, a finite slope at 0) or 'implicit' (its backward-Euler value over one "
                      "period, slope 1/(h c) at 0); control/smoothing.py", choices=SMOOTHING_KINDS, read_only=True)
    width: float = _positive("'regularised': the secant's width per channel in units of the loop's resolution "
                             "width w_h = (h beta q/p)^(q/(p-q)), where the term's secant slope is 1/h "
                             "(8.5e-4 rad/s in the paper's attitude loops at 1 kHz)", 100.0, read_only=True)


@dataclass(frozen=True)
class ControllerParams(VehicleParams):
    """Parameters of the controller node."""

    trajectory: TrajectoryParams = section(TrajectoryParams)
    position: SmcGains = section(SmcGains)
    attitude: SmcGains = field(default_factory=_attitude_gains, metadata=dict(section=True))
    boundary_layer: float = _positive("d, width of the sat(S, d) boundary layer", 0.2)
    thrust_floor: float = _positive("smallest u_z + g used for theta_d, phi_d, U_1 (guards u_z + g <= 0)",
                                    0.98, "m/s^2")
    command_filter: CommandFilterParams = section(CommandFilterParams)
    smoothing: SmoothingParams = section(SmoothingParams)
    estimate_timeout: float = _positive("estimates older than this are stale: the controller falls back",
                                        0.05, "s")


NODE_SCHEMAS: dict[str, type] = {"plant": PlantParams, "observer": ObserverParams, "controller": ControllerParams}


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs: the three nodes' parameters, from one file."""

    plant: PlantParams
    observer: ObserverParams
    controller: ControllerParams
    source: str = ""

    def with_observer(self, kind: str) -> "Scenario":
        return dataclasses.replace(self, observer=dataclasses.replace(self.observer, kind=kind))
