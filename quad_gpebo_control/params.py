"""Typed, validated parameters, loaded from ROS 2 params-file YAML.

One set of frozen dataclasses describes every parameter of the three nodes
(plant, observer, controller). The same classes are filled

* by the offline tools, from a params file (:func:`load_scenario`), and
* by the nodes, from their declared ROS parameters (:func:`build`),

so a value is validated by exactly one piece of code wherever it comes from.

Parameter names are the dotted ROS names: the dataclass field ``mass`` of the
section ``model`` is the ROS parameter ``model.mass``. Each leaf field carries
its unit, description and allowed range in its metadata, from which the nodes
declare their parameters with descriptors (:func:`parameter_specs`).

The params file
---------------
A standard ROS 2 params file; sections are node names with wildcards::

    /**:                 # shared by every node: nominal model, actuator, rate
      ros__parameters: {...}
    /**/plant:           # the plant simulator node, in any namespace
      ros__parameters: {...}
    /**/observer: ...
    /**/controller: ...

Keys in a node's own section must be parameters of that node; keys in a
shared section must be parameters of at least one node. Anything else is
refused with a :class:`~quad_gpebo_control.errors.ConfigError` naming it.
A node's parameters are its schema's and its node-local ones
(:data:`NODE_LOCAL`: ``timing``, ``executor``, ``trace_path``, ..., and all of
the recorder's and player's), so a params file written by launch_ros for
``Node(parameters=[{...}])`` -- one section named after the node -- may hold any
of them.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
import numbers
import re
import reprlib
from dataclasses import dataclass, field
from fractions import Fraction
from pathlib import Path
from typing import Any, Iterator

import yaml

from .errors import ConfigError

NODE_NAMES = ("plant", "observer", "controller")
CHANNELS = ("x", "y", "z", "phi", "theta", "psi")
# Parameters every rclpy node has; allowed in any section.
ROS_BUILTIN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
# ROS 2 integer parameters are 64-bit.
INT64_MIN, INT64_MAX = -(2 ** 63), 2 ** 63 - 1

_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = 60
_REPR.maxlong = 24
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 8


def clean(text: str) -> str:
    """``text`` for a one-line message: as is if printable, else escaped (``\\n``, ``\\x00``, ...)."""
    text = str(text)
    return text if text.isprintable() else repr(text)[1:-1]


def show(value: Any) -> str:
    """A short, one-line ``repr`` of a (possibly huge) value, for error messages."""
    try:
        return _REPR.repr(value).replace("\n", " ")
    except Exception:  # noqa: BLE001 - a broken __repr__ must not hide the real error
        return f"<{type(value).__name__}>"


def param(default: Any, doc: str, *, unit: str = "", low: float | None = None, high: float | None = None,
          low_open: bool = False, high_open: bool = False, choices: tuple[str, ...] | None = None,
          read_only: bool = False, ros_name: str | None = None) -> Any:
    """A leaf parameter: default, description, unit and allowed range.

    ``low``/``high`` bound every element (inclusive unless ``*_open``);
    ``choices`` lists the allowed strings; ``read_only`` parameters cannot be
    changed while a node runs; ``ros_name`` overrides the field name (for
    names that are Python keywords, such as ``lambda``).
    """
    meta = dict(doc=doc, unit=unit, low=low, high=high, low_open=low_open, high_open=high_open,
                choices=choices, read_only=read_only, ros_name=ros_name)
    return field(default=default, metadata=meta)


def section(cls: type) -> Any:
    """A nested group of parameters (a dataclass), e.g. ``model``."""
    return field(default_factory=cls, metadata=dict(section=True))


# --------------------------------------------------------------------------
# Schemas
# --------------------------------------------------------------------------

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


@dataclass(frozen=True)
class ActuatorParams:
    """How rotor speeds are realised."""

    mode: str = param("signed", "'signed': reversible rotors, thrust = C_T w|w| (reproduces the paper); "
                      "'limited': w in [0, rotor_speed_max]", choices=("signed", "limited"), read_only=True)
    rotor_speed_max: float = _positive("largest rotor speed in 'limited' mode", 1000.0, "rad/s", read_only=True)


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
        from quad_sim.disturbances import parse_piece  # validation lives with the grammar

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
                        "'cut': all rotors stopped", choices=("hold", "hover", "cut"))


@dataclass(frozen=True)
class PlantParams:
    """Parameters of the plant simulator node."""

    model: ModelParams = section(ModelParams)
    actuator: ActuatorParams = section(ActuatorParams)
    control_rate: float = _control_rate()
    integration_substeps: int = param(1, "RK4 steps per control period", low=1, read_only=True)
    duration: float = _positive("length of the run", 50.0, "s", read_only=True)
    initial_state: tuple[float, ...] = param((0.0,) * 12, "x, y, z [m], phi, theta, psi [rad], then their "
                                             "rates [m/s, rad/s]", read_only=True)
    timing: str = param("lockstep", "'lockstep': advance one period per command (deterministic); "
                        "'realtime': wall-clock timer, last command held", choices=("lockstep", "realtime"),
                        read_only=True)
    disturbance: DisturbanceParams = section(DisturbanceParams)
    watchdog: WatchdogParams = section(WatchdogParams)
    loop: str = param("sampled", "offline runner only: 'sampled' (the nodes' loop: observer and controller once "
                      "per period, rotor speeds held) or 'continuous' (the paper-style reference: controller, "
                      "command filter and observer evaluated at every RK4 stage, quad_gpebo_control/continuous.py)",
                      choices=("sampled", "continuous"), read_only=True)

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
    restart_period: float = param(0.0, "T_r, time between restarts of the dynamic extension: two staggered "
                                  "instances with a smooth hand-over keep adaptation alive in long flights "
                                  "(observers/restarting.py); 0 = off (the paper)", unit="s", low=0.0,
                                  read_only=True)
    handover: float = param(1.0, "length of the smooth blend from the old to the restarted instance "
                            "(used when restart_period > 0; 0 = switch at once)", unit="s", low=0.0,
                            read_only=True)

    def __post_init__(self) -> None:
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
    control_rate: float = _control_rate()
    kind: str = param("gpebo", "'gpebo' (ARGPEBO), 'eso' (linear ESO) or 'none' (finite-difference velocity, "
                      "no disturbance estimate)", choices=("gpebo", "eso", "none"), read_only=True)
    gpebo: GpeboParams = section(GpeboParams)
    eso: EsoParams = section(EsoParams)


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
                      choices=("helix", "hover", "step", "figure_eight"), read_only=True)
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
                       choices=("command", "attitude"), read_only=True)
    scheme: str = param("zoh", "discretisation in the sampled loop: 'zoh' (exact samples of the filter driven by "
                        "the held command), 'foh' (command linear between samples) or 'implicit' (the command "
                        "at t_k held over the period before it, the scheme before issue 9)",
                        choices=("zoh", "foh", "implicit"), read_only=True)


@dataclass(frozen=True)
class ControllerParams:
    """Parameters of the controller node."""

    model: ModelParams = section(ModelParams)
    actuator: ActuatorParams = section(ActuatorParams)
    control_rate: float = _control_rate()
    trajectory: TrajectoryParams = section(TrajectoryParams)
    position: SmcGains = section(SmcGains)
    attitude: SmcGains = field(default_factory=_attitude_gains, metadata=dict(section=True))
    boundary_layer: float = _positive("d, width of the sat(S, d) boundary layer", 0.2)
    thrust_floor: float = _positive("smallest u_z + g used for theta_d, phi_d, U_1 (guards u_z + g <= 0)",
                                    0.98, "m/s^2")
    command_filter: CommandFilterParams = section(CommandFilterParams)
    estimate_timeout: float = _positive("estimates older than this are stale: the controller falls back",
                                        0.05, "s")


NODE_SCHEMAS: dict[str, type] = {"plant": PlantParams, "observer": ObserverParams, "controller": ControllerParams}


# --------------------------------------------------------------------------
# Node-local parameters
# --------------------------------------------------------------------------
# How a node runs, not what it simulates: not part of a Scenario, but
# validated by the same check_value and accepted wherever a node's schema
# parameters are (params files -- what launch_ros writes for ``parameters=[{...}]``
# --, ``-p``, ``ros2 param set``). The recorder and player have only these.

EXECUTORS = ("events", "single")
TIMINGS = ("lockstep", "realtime")
STORAGES = ("mcap", "sqlite3")  # == bag.writer.STORAGES (tested)
TIME_SOURCES = ("header", "receive")  # == bag.recorder_node.TIME_SOURCES (tested)


def local_param(name: str, default: Any, doc: str, *, choices: tuple[str, ...] | None = None,
                low: float | None = None, low_open: bool = False, read_only: bool = True,
                unit: str = "") -> "ParamSpec":
    """A node-local parameter (see :data:`NODE_LOCAL`); ``low`` bounds it (inclusive unless ``low_open``)."""
    return ParamSpec(name=name, default=default, kind=_leaf_kind(default), doc=doc, unit=unit, low=low, high=None,
                     low_open=low_open, high_open=False, choices=choices, read_only=read_only, length=None)


def _viz_params() -> tuple["ParamSpec", ...]:
    return (
        local_param("viz", False, "publish live views for RViz / Foxglove (nav_msgs/Path, visualization_msgs/"
                    "MarkerArray, frame 'world'; see ros/viz.py)"),
        local_param("viz_rate", 20.0, "rate of the live views (decimated from the control rate)", low=0.0,
                    low_open=True, unit="Hz"),
        local_param("viz_path_length", 1000, "poses kept in each live path (oldest dropped)", low=2),
    )


def _executor(doc: str = "rclpy executor") -> "ParamSpec":
    return local_param("executor", "events", doc, choices=EXECUTORS)


def _node_local() -> dict[str, tuple["ParamSpec", ...]]:
    return {
        "plant": (
            local_param("trace_path", "", "write a .npz trace of the run here at the end (empty: no trace)"),
            local_param("wait_for_subscribers", 0, "pose subscribers to wait for before starting; 0: the "
                        "observer, plus the controller in realtime (it subscribes to pose only then)", low=0),
            _executor(),
            local_param("clock_rate", 100.0, "rate of /clock messages (at most control_rate): every "
                        "round(control_rate / clock_rate)-th step", low=1e-3, unit="Hz"),
            local_param("wait_for_recorder", False, "lockstep: wait for the recorder's recorder/ack of step k "
                        "before integrating past k"),
            *_viz_params(),
        ),
        "observer": (
            local_param("timing", "lockstep", "as the plant's 'timing': lockstep waits for the exact command",
                        choices=TIMINGS),
            _executor(),
            local_param("wait_for_subscribers", 0, "subscribe to pose only once estimate/* each have this many "
                        "matched subscribers (the controller, + a recorder, ...); 0: at once", low=0),
        ),
        "controller": (
            local_param("timing", "lockstep", "as the plant's 'timing': realtime enables the stale-estimate "
                        "fallback", choices=TIMINGS),
            _executor(),
            local_param("wait_for_subscribers", 0, "subscribe to the estimates only once rotor_speeds has this "
                        "many matched subscribers (the plant and the observer, + a recorder, ...); 0: at once",
                        low=0),
            *_viz_params(),
        ),
        "recorder": (
            local_param("output_dir", "bags", "the bag goes to <output_dir>/<scheme>-<UTC time>/"),
            local_param("scheme", "run", "name of the run, in the bag's directory name and metadata"),
            local_param("bag_path", "", "explicit bag directory (must not exist); overrides output_dir and scheme"),
            local_param("storage", "mcap", "bag storage plug-in", choices=STORAGES),
            local_param("time_source", "header", "'header': the message stamps (sim time); 'receive': the "
                        "node clock at reception", choices=TIME_SOURCES),
            local_param("flush_interval", 0.5, "data reach the file at least this often", low=0.0,
                        low_open=True, unit="s"),
            local_param("depth", 1000, "subscription queue depth", low=1),
            local_param("topics", ("",), "topics to record (default: the whole topic contract)"),
            local_param("drain_timeout", 0.5, "longest drain of delivered messages after a signal", low=0.0,
                        unit="s"),
            _executor(),
            local_param("gate_topic", "", "subscribe to this topic only once every other one is matched "
                        "(empty: off)"),
            local_param("gate_timeout", 10.0, "open the gate after this long anyway", low=0.0, unit="s"),
            local_param("compress", False, "zstd chunk compression"),
            local_param("ack", False, "publish recorder/ack (the step recorded), for a plant with "
                        "wait_for_recorder"),
        ),
        "player": (
            local_param("bag_path", "", "the bag to play (required)"),
            local_param("rate", 1.0, "playback speed factor", low=0.0, low_open=True),
            local_param("start_offset", 0.0, "bag time skipped at the start", low=0.0, unit="s"),
            local_param("topics", ("",), "topics to play (default: all; absolute names as in the bag)"),
            local_param("loop", False, "play again from the start at the end"),
            local_param("publish_clock", False, "publish /clock from the bag's timeline instead of the "
                        "recorded /clock"),
            local_param("clock_period", 0.01, "bag time between /clock ticks in gaps", low=0.0, low_open=True,
                        unit="s"),
            local_param("wait_for_subscribers", False, "wait until every replay publisher has a subscriber"),
            local_param("wait_timeout", 10.0, "longest wait for subscribers", low=0.0, unit="s"),
            local_param("delay", 0.0, "wait this long before playing", low=0.0, unit="s"),
        ),
    }


def node_local_specs(node: str) -> tuple["ParamSpec", ...]:
    """The node-local parameters of ``node`` (``plant``, ..., ``recorder``, ``player``)."""
    return NODE_LOCAL[node]


def node_parameter_names(node: str) -> set[str]:
    """Every parameter name ``node`` accepts: its schema's, its node-local ones and ROS's own."""
    names = set(ROS_BUILTIN_PARAMETERS) | {s.name for s in NODE_LOCAL.get(node, ())}
    if node in NODE_SCHEMAS:
        names |= {s.name for s in parameter_specs(NODE_SCHEMAS[node])}
    return names


def all_parameter_names() -> set[str]:
    """Every name some node accepts (what a shared ``/**`` section may hold)."""
    return set().union(*(node_parameter_names(n) for n in (*NODE_SCHEMAS, *NODE_LOCAL)))


@dataclass(frozen=True)
class Scenario:
    """Everything one run needs: the three nodes' parameters, from one file."""

    plant: PlantParams
    observer: ObserverParams
    controller: ControllerParams
    source: str = ""

    def with_observer(self, kind: str) -> "Scenario":
        return dataclasses.replace(self, observer=dataclasses.replace(self.observer, kind=kind))


# --------------------------------------------------------------------------
# Parameter descriptions (for declaring ROS parameters)
# --------------------------------------------------------------------------

@dataclass(frozen=True)
class ParamSpec:
    """One leaf parameter: dotted ROS name, default, type and constraints."""

    name: str
    default: Any
    kind: str  # 'float', 'int', 'str', 'bool', 'floats', 'ints', 'strs'
    doc: str
    unit: str
    low: float | None
    high: float | None
    low_open: bool
    high_open: bool
    choices: tuple[str, ...] | None
    read_only: bool
    length: int | None  # fixed array length, None if free

    def allowed(self) -> str:
        """The allowed values, in words, for error messages."""
        parts = []
        if self.kind in ("floats", "ints", "strs"):
            base = {"floats": "numbers", "ints": "integers", "strs": "strings"}[self.kind]
            parts.append(f"a list of {self.length} {base}" if self.length else f"a list of {base}")
        else:
            parts.append({"float": "a number", "int": "an integer", "str": "a string", "bool": "true/false"}[
                self.kind])
        if self.choices:
            parts.append("one of " + ", ".join(repr(c) for c in self.choices))
        if self.low is not None or self.high is not None:
            lo = "-inf" if self.low is None else f"{self.low:g}"
            hi = "inf" if self.high is None else f"{self.high:g}"
            lb = "(" if self.low_open or self.low is None else "["
            rb = ")" if self.high_open or self.high is None else "]"
            parts.append(f"in {lb}{lo}, {hi}{rb}")
        return ", ".join(parts)


def _leaf_kind(default: Any) -> str:
    if isinstance(default, bool):
        return "bool"
    if isinstance(default, int):
        return "int"
    if isinstance(default, float):
        return "float"
    if isinstance(default, str):
        return "str"
    if isinstance(default, tuple):
        if all(isinstance(v, str) for v in default):
            return "strs"
        if all(isinstance(v, int) and not isinstance(v, bool) for v in default):
            return "ints"
        return "floats"
    raise TypeError(f"unsupported parameter default {default!r}")


def _fields(cls: type) -> Iterator[tuple[dataclasses.Field, str]]:
    for f in dataclasses.fields(cls):
        yield f, f.metadata.get("ros_name") or f.name


def parameter_specs(cls: type, prefix: str = "") -> list[ParamSpec]:
    """Every leaf parameter of a schema, with dotted names (depth first)."""
    specs: list[ParamSpec] = []
    instance = cls()
    for f, name in _fields(cls):
        value = getattr(instance, f.name)
        if f.metadata.get("section"):
            specs.extend(_nested_specs(type(value), value, prefix + name + "."))
            continue
        specs.append(_spec(f, prefix + name, value))
    return specs


def _nested_specs(cls: type, instance: Any, prefix: str) -> list[ParamSpec]:
    specs: list[ParamSpec] = []
    for f, name in _fields(cls):
        value = getattr(instance, f.name)
        if f.metadata.get("section"):
            specs.extend(_nested_specs(type(value), value, prefix + name + "."))
        else:
            specs.append(_spec(f, prefix + name, value))
    return specs


def _spec(f: dataclasses.Field, name: str, default: Any) -> ParamSpec:
    m = f.metadata
    kind = _leaf_kind(default)
    fixed = kind in ("floats", "ints") and f.name not in ("starts",) and len(default) in (3, 6, 12)
    return ParamSpec(name=name, default=default, kind=kind, doc=m.get("doc", ""), unit=m.get("unit", ""),
                     low=m.get("low"), high=m.get("high"), low_open=m.get("low_open", False),
                     high_open=m.get("high_open", False), choices=m.get("choices"),
                     read_only=m.get("read_only", False), length=len(default) if fixed else None)


NODE_LOCAL: dict[str, tuple[ParamSpec, ...]] = _node_local()


# --------------------------------------------------------------------------
# Building and validating
# --------------------------------------------------------------------------

def check_value(spec: ParamSpec, value: Any) -> Any:
    """Coerce ``value`` to the parameter's type and check its range.

    Returns the coerced value (tuples for arrays); raises ConfigError naming
    the parameter and the allowed values. Numbers are Python (or numpy)
    reals: floats must be finite, integers fit ROS's int64; ``bool`` is never
    taken for a number.
    """
    def fail(why: str) -> ConfigError:
        return ConfigError(spec.name, f"{why}; allowed: {spec.allowed()}")

    def scalar(v: Any, kind: str) -> Any:
        if kind == "bool":
            if not isinstance(v, bool):
                raise fail(f"got {show(v)}")
            return v
        if kind == "str":
            if not isinstance(v, str):
                raise fail(f"got {show(v)}")
            if spec.choices and v not in spec.choices:
                raise fail(f"got {show(v)}")
            return v
        if isinstance(v, bool) or not isinstance(v, numbers.Real):
            raise fail(f"got {show(v)}")
        if kind == "int":
            if isinstance(v, numbers.Integral):
                v = int(v)
            else:
                f = float(v)
                if not f.is_integer():  # also nan, inf
                    raise fail(f"got {show(v)}")
                v = int(f)
            if not INT64_MIN <= v <= INT64_MAX:
                raise fail(f"got {show(v)}, outside the 64-bit integer range")
        else:
            try:
                v = float(v)
            except OverflowError:  # an int beyond the float range
                raise fail(f"got {show(v)}, beyond the float range") from None
            if not math.isfinite(v):
                raise fail(f"got {v!r}")
        if spec.low is not None and (v < spec.low or (spec.low_open and v == spec.low)):
            raise fail(f"got {v!r}")
        if spec.high is not None and (v > spec.high or (spec.high_open and v == spec.high)):
            raise fail(f"got {v!r}")
        return v

    if spec.kind in ("floats", "ints", "strs"):
        if isinstance(value, (str, bytes, dict)) or not isinstance(value, (list, tuple)) and not (
                hasattr(value, "__len__") and hasattr(value, "__iter__")):
            raise fail(f"got {show(value)}")
        items = list(value)
        if spec.length is not None and len(items) != spec.length:
            raise fail(f"got {len(items)} values")
        if not items:
            raise fail("got an empty list")
        return tuple(scalar(v, spec.kind[:-1]) for v in items)
    return scalar(value, spec.kind)


def _unknown(name: str, known: Iterator[str] | set[str], where: str) -> ConfigError:
    """The error for a name that is no parameter: say if it is a group, suggest a close name."""
    known = sorted(known)
    name = clean(name)
    if any(k.startswith(name + ".") for k in known):
        return ConfigError(name, f"is a group of parameters, not a value ({where}); give its members, "
                           f"e.g. '{next(k for k in known if k.startswith(name + '.'))}'")
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else " (see the README's parameter table)"
    return ConfigError(name, f"unknown parameter {where}{hint}")


def build(cls: type, flat: dict[str, Any], prefix: str = "", *, strict: bool = True) -> Any:
    """Build a schema instance from dotted-name values, validating each.

    Missing values take the schema default. With ``strict``, a name that is
    not a parameter of the schema raises ConfigError naming it. Every error
    is a ConfigError with the full dotted name (``prefix`` included).
    """
    for key in flat:
        if not isinstance(key, str):
            raise ConfigError(show(key), "parameter names are strings (dotted ROS names)")
    flat = dict(flat)
    obj = _build(cls, flat, prefix)
    if strict:
        unknown = sorted(k for k in flat if k.startswith(prefix) and k[len(prefix):] not in
                         ROS_BUILTIN_PARAMETERS)
        if unknown:
            known = {prefix + s.name for s in parameter_specs(cls)}
            raise _unknown(unknown[0], known, "for this node")
    return obj


def _build(cls: type, flat: dict[str, Any], prefix: str) -> Any:
    specs = {s.name: s for s in _nested_specs(cls, cls(), prefix)}
    kwargs: dict[str, Any] = {}
    ros_names = {}
    for f, name in _fields(cls):
        ros_names[f.name] = name
        if f.metadata.get("section"):
            default = getattr(cls(), f.name)
            sub_prefix = prefix + name + "."
            if any(k.startswith(sub_prefix) for k in flat):
                kwargs[f.name] = _build(type(default), flat, sub_prefix)
            continue
        key = prefix + name
        if key in flat:
            kwargs[f.name] = check_value(specs[key], flat.pop(key))
    try:
        return cls(**kwargs)
    except ConfigError as err:
        # a schema's own checks (__post_init__) name its fields; give the full ROS name
        raise ConfigError(prefix + ros_names.get(err.parameter, err.parameter), err.problem) from None


_MAX_DEPTH = 64


def flatten(tree: dict[str, Any], prefix: str = "", _parents: tuple = ()) -> dict[str, Any]:
    """Nested YAML mapping -> dotted parameter names (keys become strings), in file order.

    A self-referencing document (a YAML alias inside its own anchor) or one
    nested more than 64 levels raises ConfigError instead of recursing forever.
    """
    out: dict[str, Any] = {}
    parents = _parents + (tree,)
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, dict):
            if any(value is p for p in parents):
                raise ConfigError(clean(name), "refers to itself (a YAML alias inside its own anchor)")
            if len(parents) > _MAX_DEPTH:
                raise ConfigError(clean(name), f"nested too deeply (more than {_MAX_DEPTH} levels)")
            out.update(flatten(value, name + ".", parents))
        else:
            out[name] = value
    return out


def _section_regex(pattern: str) -> re.Pattern[str]:
    pattern = pattern if pattern.startswith("/") else "/" + pattern
    out = ""
    for token in re.split(r"(/\*\*|\*)", pattern):
        if token == "/**":
            out += r"(/[^/]+)*"
        elif token == "*":
            out += r"[^/]+"
        else:
            out += re.escape(token)
    return re.compile(out + r"$")


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """Parse a ROS 2 params file into ``{section name: {dotted name: value}}``."""
    path = Path(path)
    where = clean(str(path))
    try:
        text = path.read_text(encoding="utf-8")
    except OSError as err:
        raise ConfigError("params_file", f"cannot read {where}: {err.strerror or err}") from None
    except UnicodeDecodeError as err:
        raise ConfigError("params_file", f"{where} is not UTF-8 text (byte {err.start})") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as err:
        first = clean((str(err).strip().splitlines() or [type(err).__name__])[0])
        raise ConfigError("params_file", f"{where} is not valid YAML: {first}") from None
    except RecursionError:
        raise ConfigError("params_file", f"{where} is not valid YAML: nested too deeply") from None
    except Exception as err:  # noqa: BLE001 - PyYAML's scalar constructors raise ValueError, KeyError, ...
        raise ConfigError("params_file", f"{where} is not valid YAML: bad {type(err).__name__} scalar "
                          f"({show(str(err))})") from None
    if not isinstance(doc, dict):
        raise ConfigError("params_file", f"{where} must map node names to 'ros__parameters'; "
                          f"got {type(doc).__name__}")
    sections: dict[str, dict[str, Any]] = {}
    for node, body in doc.items():
        if not isinstance(body, dict) or set(body) != {"ros__parameters"} or not isinstance(
                body["ros__parameters"], dict):
            raise ConfigError(clean(str(node)), f"section in {where} must hold exactly one 'ros__parameters' "
                              "mapping")
        sections[str(node)] = flatten(body["ros__parameters"])
    return sections


def node_parameters(sections: dict[str, dict[str, Any]], node: str, namespace: str = "/quad",
                    *, strict: bool = True) -> dict[str, Any]:
    """The values a node ``namespace/node`` gets from a params file, in file order.

    With ``strict``, unknown names raise ConfigError (see the module docstring).
    The result holds the node's schema parameters and its node-local ones
    (:data:`NODE_LOCAL`; :func:`split_local` separates them).
    """
    fqn = namespace.rstrip("/") + "/" + node
    own = node_parameter_names(node)
    everyone = all_parameter_names()
    values: dict[str, Any] = {}
    for name, flat in sections.items():
        if not _section_regex(name).match(fqn):
            continue
        shared = "*" in name.rsplit("/", 1)[-1] or name.rstrip("/").endswith("**")
        for key, value in flat.items():
            if key in own:
                values[key] = value
            elif strict and (not shared or key not in everyone):
                raise _unknown(key, own if not shared else everyone, f"in section '{clean(name)}'")
    return values


def split_local(node: str, values: dict[str, Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``values`` -> (schema values, node-local values checked with :func:`check_value`)."""
    specs = {s.name: s for s in NODE_LOCAL.get(node, ())}
    schema_values = {k: v for k, v in values.items() if k not in specs}
    local = {k: check_value(specs[k], v) for k, v in values.items() if k in specs}
    return schema_values, local


def load_scenario(path: str | Path, namespace: str = "/quad") -> Scenario:
    """Load and validate the plant, observer and controller parameters of one file.

    Node-local parameters in the file are validated too, then left out (they are not part of a scenario).
    """
    sections = read_params_file(path)
    parts = {node: build(NODE_SCHEMAS[node], split_local(node, node_parameters(sections, node, namespace))[0])
             for node in NODE_NAMES}
    return Scenario(**parts, source=str(path))


def default_config_path() -> Path:
    """The paper scenario shipped with the package (source tree or installed share/)."""
    here = Path(__file__).resolve().parent
    candidates = [here.parent / "config" / "paper.yaml"]  # source tree / editable install
    if len(here.parents) > 3:  # <prefix>/lib/pythonX.Y/site-packages/quad_gpebo_control
        candidates.append(here.parents[3] / "share" / "quad_gpebo_control" / "config" / "paper.yaml")
    for candidate in candidates:
        if candidate.exists():
            return candidate
    try:
        from ament_index_python.packages import get_package_share_directory

        return Path(get_package_share_directory("quad_gpebo_control")) / "config" / "paper.yaml"
    except Exception:  # noqa: BLE001 - no ament index: fall back to the source-tree path
        return here.parent / "config" / "paper.yaml"
