"""Validating values against the schemas: one check per leaf, one builder per schema.

:func:`check_value` coerces one value to its :class:`~.spec.ParamSpec`'s type
and checks its range; :func:`build` fills a schema from dotted-name values,
checking each and refusing unknown names, so a value is validated by exactly
one piece of code whether it comes from a params file or from a node's
declared ROS parameters. Errors are
:class:`~quad_gpebo_control.errors.ConfigError` naming the dotted parameter
and the allowed values.
"""

from __future__ import annotations

import difflib
import math
import numbers
from typing import Any, Iterator

from ..errors import ConfigError, clean, show
from .spec import ROS_BUILTIN_PARAMETERS, ParamSpec, nested_specs, parameter_specs, schema_fields

__all__ = ["INT64_MIN", "INT64_MAX", "check_value", "build"]

# ROS 2 integer parameters are 64-bit.
INT64_MIN, INT64_MAX = -(2 ** 63), 2 ** 63 - 1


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

    if spec.words and isinstance(value, str) and value in spec.words:
        return value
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


def unknown_parameter(name: str, known: Iterator[str] | set[str], where: str) -> ConfigError:
    """The error for a name that is no parameter: say if it is a group, suggest a close name."""
    from .schema import MOVED_PARAMETERS

    known = sorted(known)
    name = clean(name)
    moved = next((new for old, new in MOVED_PARAMETERS.items() if name == old or name.endswith("." + old)), None)
    if moved is not None:
        return ConfigError(name, f"has moved to '{moved}' ({where}); set it there")
    if any(k.startswith(name + ".") for k in known):
        return ConfigError(name, f"is a group of parameters, not a value ({where}); give its members, "
                           f"e.g. '{next(k for k in known if k.startswith(name + '.'))}'")
    close = difflib.get_close_matches(name, known, n=1)
    hint = f"; did you mean '{close[0]}'?" if close else " (see docs/parameters.md)"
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
            raise unknown_parameter(unknown[0], known, "for this node")
    return obj


def _build(cls: type, flat: dict[str, Any], prefix: str) -> Any:
    specs = {s.name: s for s in nested_specs(cls, cls(), prefix)}
    kwargs: dict[str, Any] = {}
    ros_names = {}
    for f, name in schema_fields(cls):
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
