"""Parameter descriptions: what a node declares (name, default, type, range), from the schemas and the node-local list.

:func:`parameter_specs` walks a schema (:mod:`.schema`) depth first and gives
one :class:`ParamSpec` per leaf, with its dotted ROS name. Node-local
parameters (:data:`NODE_LOCAL`: ``timing``, ``executor``, ``trace_path``, ...,
and all of the recorder's and player's) say how a node runs, not what it
simulates: they are not part of a :class:`~.schema.Scenario`, but they are
validated by the same :func:`~.validation.check_value` and accepted wherever a
node's schema parameters are (params files -- what launch_ros writes for
``Node(parameters=[{...}])`` --, ``-p``, ``ros2 param set``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Iterator

from .schema import EXECUTORS, NODE_SCHEMAS, STORAGES, TIME_SOURCES, TIMINGS

__all__ = ["ROS_BUILTIN_PARAMETERS", "ParamSpec", "parameter_specs", "local_param", "NODE_LOCAL", "node_local_specs",
           "node_parameter_names", "all_parameter_names"]

# Parameters every rclpy node has; allowed in any section.
ROS_BUILTIN_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})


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
    words: tuple[str, ...] = ()  # strings a number parameter also takes ('auto')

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
        text = ", ".join(parts)
        return text + "".join(f", or {w!r}" for w in self.words)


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


def schema_fields(cls: type) -> Iterator[tuple[dataclasses.Field, str]]:
    for f in dataclasses.fields(cls):
        yield f, f.metadata.get("ros_name") or f.name


def parameter_specs(cls: type, prefix: str = "") -> list[ParamSpec]:
    """Every leaf parameter of a schema, with dotted names (depth first)."""
    specs: list[ParamSpec] = []
    instance = cls()
    for f, name in schema_fields(cls):
        value = getattr(instance, f.name)
        if f.metadata.get("section"):
            specs.extend(nested_specs(type(value), value, prefix + name + "."))
            continue
        specs.append(_spec(f, prefix + name, value))
    return specs


def nested_specs(cls: type, instance: Any, prefix: str) -> list[ParamSpec]:
    specs: list[ParamSpec] = []
    for f, name in schema_fields(cls):
        value = getattr(instance, f.name)
        if f.metadata.get("section"):
            specs.extend(nested_specs(type(value), value, prefix + name + "."))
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
                     read_only=m.get("read_only", False), length=len(default) if fixed else None,
                     words=m.get("words", ()))


def local_param(name: str, default: Any, doc: str, *, choices: tuple[str, ...] | None = None,
                low: float | None = None, low_open: bool = False, high: float | None = None,
                read_only: bool = True, unit: str = "") -> "ParamSpec":
    """A node-local parameter (see :data:`NODE_LOCAL`); ``low`` and ``high`` bound it (inclusive; ``low``
    exclusive with ``low_open``)."""
    return ParamSpec(name=name, default=default, kind=_leaf_kind(default), doc=doc, unit=unit, low=low, high=high,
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


def _timing(doc: str) -> "ParamSpec":
    """The loop's schedule, one parameter of the three loop nodes (the launcher sets it on all of them)."""
    return local_param("timing", "lockstep", doc, choices=TIMINGS)


def _thread_priority() -> "ParamSpec":
    return local_param("thread_priority", 50, "realtime: SCHED_FIFO priority of the process's threads "
                       "(1-99; ros2_control's default 50); 0: the normal policy. Refused (no permission): a "
                       "warning, the normal policy. Lockstep never changes it", low=0, high=99)


def _cpu_affinity() -> "ParamSpec":
    return local_param("cpu_affinity", (-1,), "CPUs every thread of the process is bound to ([-1]: every CPU; "
                       "ros2_control's parameter; docs/realtime.md measures when it helps)", low=-1)


def _single_publisher() -> "ParamSpec":
    return local_param("single_publisher", True, "lockstep: stop with an error naming the topic and its "
                       "publishers when an input this node owns gets a second publisher (another run on the "
                       "ROS domain); false: allow it (fault injection)")


def _node_local() -> dict[str, tuple["ParamSpec", ...]]:
    return {
        "plant": (
            _timing("'lockstep': advance one period per command (deterministic); 'realtime': wall-clock timer, "
                    "last command held"),
            local_param("trace_path", "", "write a .npz trace of the run here at the end (empty: no trace)"),
            local_param("wait_for_subscribers", 0, "pose subscribers to wait for before starting; 0: the "
                        "observer, plus the controller in realtime (it subscribes to pose only then)", low=0),
            _executor(),
            _thread_priority(),
            _cpu_affinity(),
            local_param("clock_rate", 100.0, "rate of /clock messages (at most control_rate): every "
                        "round(control_rate / clock_rate)-th step", low=1e-3, unit="Hz"),
            local_param("wait_for_recorder", False, "lockstep: wait for the recorder's recorder/ack of step k "
                        "before integrating past k"),
            local_param("resend_after", 1.0, "lockstep: publish the current pose again when its command has not "
                        "come for this long (a lost sample; the other nodes answer a repeated stamp with their "
                        "cached output); also the real-time start handshake's", low=0.0, low_open=True, unit="s"),
            _single_publisher(),
            *_viz_params(),
        ),
        "observer": (
            _timing("as the plant's: lockstep waits for the exact command"),
            _executor(),
            _thread_priority(),
            _cpu_affinity(),
            local_param("wait_for_subscribers", 0, "subscribe to pose only once estimate/* each have this many "
                        "matched subscribers (the controller, + a recorder, ...); 0: at once", low=0),
            _single_publisher(),
        ),
        "controller": (
            _timing("as the plant's: realtime enables the stale-estimate fallback"),
            _executor(),
            _thread_priority(),
            _cpu_affinity(),
            local_param("wait_for_subscribers", 0, "subscribe to the estimates only once rotor_speeds has this "
                        "many matched subscribers (the plant and the observer, + a recorder, ...); 0: at once",
                        low=0),
            _single_publisher(),
            local_param("wrench", False, "also publish wrench/demanded and wrench/achieved (geometry_msgs/"
                        "WrenchStamped, base_link FLU: force z = U1 [N], torques [N m]) for a stack with its own "
                        "mixer"),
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


NODE_LOCAL: dict[str, tuple[ParamSpec, ...]] = _node_local()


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
