"""Fuzzing the configuration loader: anything is either accepted or refused with ConfigError.

Three entry points take outside input: :func:`~quad_gpebo_control.params.build`
(the nodes' declared parameters and ``ros2 param set``), and
:func:`~quad_gpebo_control.params.read_params_file` +
:func:`~quad_gpebo_control.params.node_parameters` (a params file). Whatever
they get, the only exception allowed out is ConfigError, and what they accept
is a valid schema instance.
"""

from __future__ import annotations

import math
import tempfile
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import (NODE_NAMES, NODE_SCHEMAS, build, check_value, node_parameters,
                                       parameter_specs, read_params_file)

SPECS = {node: parameter_specs(schema) for node, schema in NODE_SCHEMAS.items()}
ALL_NAMES = sorted({s.name for specs in SPECS.values() for s in specs})
FUZZ = settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])

PIECE_WORDS = ["constant", "ramp", "sine", "step", "wind", "", "1", "-2.5", "nan", "inf", "1e999", "0x10", "3"]

scalars = (st.none() | st.booleans() | st.integers(-2 ** 70, 2 ** 70) | st.integers(-20, 20)
           | st.floats(allow_nan=True, allow_infinity=True) | st.floats(-1e3, 1e3) | st.text(max_size=12)
           | st.sampled_from(["gpebo", "eso", "none", "signed", "limited", "helix", "hover", "lockstep", "hold"]))
pieces = st.lists(st.sampled_from(PIECE_WORDS), min_size=0, max_size=5).map(" ".join)
values = st.recursive(scalars | pieces, lambda inner: st.lists(inner, max_size=13)
                      | st.dictionaries(st.text(max_size=6), inner, max_size=3), max_leaves=10)
odd = st.integers(1, 21).map(lambda v: 2 * v - 1)


def value_for(spec):
    """Values near what the parameter takes: the right kind, sizes and boundaries, or a bit off."""
    kind = spec.kind
    if kind == "float":
        base = st.floats(allow_nan=True, allow_infinity=True) | st.sampled_from(
            [v for v in (spec.low, spec.high, 0.0, 1.0, -1.0, 0.5) if v is not None]) | st.integers(-5, 5)
    elif kind == "int":
        base = st.integers(-3, 30) | st.integers(-2 ** 65, 2 ** 65) | st.floats(-5, 30)
    elif kind == "str":
        base = st.sampled_from(spec.choices) if spec.choices else st.text(max_size=8)
    elif kind == "bool":
        base = st.booleans()
    elif kind == "floats":
        n = spec.length
        size = st.sampled_from([n, n - 1, n + 1]) if n else st.integers(0, 6)
        base = size.flatmap(lambda k: st.lists(st.floats(-1e3, 1e3) | st.floats(allow_nan=True), min_size=max(k, 0),
                                               max_size=max(k, 0)))
    elif kind == "ints":
        n = spec.length or 3
        base = st.lists(odd | st.integers(-3, 30), min_size=n, max_size=n) | st.lists(odd, min_size=n - 1,
                                                                                      max_size=n + 1)
    else:  # strs: disturbance pieces
        base = st.lists(pieces | st.sampled_from(["constant 0", "constant 3", "ramp 3 -0.2", "sine 3 3 1"]),
                        min_size=0, max_size=6)
    return base | values


def flat_values(node: str):
    """A dict of dotted names -> values: mostly real names with plausible values, some junk."""
    specs = SPECS[node]
    known = st.sampled_from(specs).flatmap(lambda s: st.tuples(st.just(s.name), value_for(s)))
    junk = st.tuples(st.sampled_from(ALL_NAMES) | st.text(max_size=15) | st.sampled_from(
        ["model", "gpebo.", ".", "", "use_sim_time", "disturbance.force"]), values)
    return st.lists(known | junk, max_size=8).map(dict)


def assert_accepted_or_config_error(call):
    try:
        return call()
    except ConfigError as err:
        assert err.parameter is not None and str(err).startswith("parameter '")
        assert "\n" not in str(err)
        return None


@pytest.mark.parametrize("node", NODE_NAMES)
@FUZZ
@given(data=st.data())
def test_build_accepts_or_refuses_with_config_error(node, data):
    flat = data.draw(flat_values(node))
    strict = data.draw(st.booleans())
    result = assert_accepted_or_config_error(lambda: build(NODE_SCHEMAS[node], flat, strict=strict))
    if result is not None:
        assert isinstance(result, NODE_SCHEMAS[node])
        for spec in SPECS[node]:  # what was accepted passes its own check
            obj = result
            for part in spec.name.split("."):
                obj = getattr(obj, "lam" if part == "lambda" else part)
            assert check_value(spec, obj) == obj


@FUZZ
@given(name=st.sampled_from(ALL_NAMES), data=st.data())
def test_check_value_accepts_or_refuses_with_config_error(name, data):
    spec = next(s for specs in SPECS.values() for s in specs if s.name == name)
    value = data.draw(value_for(spec))
    out = assert_accepted_or_config_error(lambda: check_value(spec, value))
    if out is not None and spec.kind in ("float", "floats"):
        assert all(math.isfinite(v) for v in (out if isinstance(out, tuple) else (out,)))


def _read_and_build(text: str | bytes):
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "params.yaml"
        path.write_bytes(text if isinstance(text, bytes) else text.encode("utf-8", "surrogatepass"))
        sections = read_params_file(path)
    return [build(NODE_SCHEMAS[node], node_parameters(sections, node)) for node in NODE_NAMES]


section_names = st.sampled_from(["/**", "/**/plant", "/**/observer", "/**/controller", "/quad/observer",
                                 "/other/**", "**", "/*/controller", "plant"]) | st.text(max_size=8)


def nest(flat: dict) -> dict:
    """dotted names -> a nested mapping, as a params file writes them."""
    tree: dict = {}
    for name, value in flat.items():
        node, *rest = str(name).split(".") or [""]
        parts = [node] + rest
        cur = tree
        for part in parts[:-1]:
            nxt = cur.get(part)
            if not isinstance(nxt, dict):
                nxt = cur[part] = {}
            cur = nxt
        cur[parts[-1]] = value
    return tree


documents = st.dictionaries(
    section_names,
    st.sampled_from(NODE_NAMES).flatmap(flat_values).map(lambda flat: {"ros__parameters": nest(flat)}) | values,
    max_size=4)


@FUZZ
@given(doc=documents)
def test_random_params_files_are_accepted_or_refused_with_config_error(doc):
    try:
        text = yaml.safe_dump(doc, allow_unicode=True)
    except (yaml.YAMLError, ValueError):  # not representable (e.g. a surrogate character): nothing to test
        return
    assert_accepted_or_config_error(lambda: _read_and_build(text))


yaml_tokens = st.sampled_from(["/**:", "  ros__parameters:", "    model:", "      mass: 2.0", "    control_rate: 1e3",
                               "- ", "[", "]", "{", "}", "&a", "*a", "!!float", "!!int", "!!binary", "!!timestamp",
                               "!!python/object:os.system", "? ", ": ", "'", '"', "\t", "#", "2020-13-45", "~",
                               "0x1F", ".inf", ".nan", "<<: *a", "---", "...", "%YAML 1.1", "!!set", "\\u0000"])


@FUZZ
@given(lines=st.lists(yaml_tokens | st.text(max_size=10), max_size=12), raw=st.binary(max_size=40),
       use_raw=st.booleans())
def test_random_text_is_accepted_or_refused_with_config_error(lines, raw, use_raw):
    assert_accepted_or_config_error(lambda: _read_and_build(raw if use_raw else "\n".join(lines)))
