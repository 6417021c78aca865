"""Node-local parameters (params.NODE_LOCAL) are accepted from params files like schema ones and checked
by the same check_value; the offline loader validates and then ignores them."""

from __future__ import annotations

import pytest
import yaml

from quad_gpebo_control.bag import recorder_node, writer
from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import (NODE_LOCAL, STORAGES, TIME_SOURCES, load_scenario, node_parameters,
                                       read_params_file, split_local)
from quad_gpebo_control.ros import spin


def _file(tmp_path, doc):
    path = tmp_path / "p.yaml"
    path.write_text(yaml.dump(doc))
    return read_params_file(path), path


def test_choices_agree_with_the_modules_that_use_them():
    assert STORAGES == tuple(writer.STORAGES)
    assert TIME_SOURCES == recorder_node.TIME_SOURCES
    assert spin.EXECUTORS == ("events", "single")
    assert {"plant", "observer", "controller", "recorder", "player"} == set(NODE_LOCAL)


def test_a_node_section_takes_node_local_parameters(tmp_path):
    sections, _ = _file(tmp_path, {"/quad/observer": {"ros__parameters": {"timing": "realtime", "kind": "eso"}}})
    values = node_parameters(sections, "observer", "/quad")
    schema, local = split_local("observer", values)
    assert schema == {"kind": "eso"} and local == {"timing": "realtime"}
    sections, _ = _file(tmp_path, {"/quad/observer": {"ros__parameters": {"trace_path": "x"}}})
    with pytest.raises(ConfigError, match="'trace_path': unknown parameter in section '/quad/observer'"):
        node_parameters(sections, "observer", "/quad")  # the plant's, not the observer's
    sections, _ = _file(tmp_path, {"/**": {"ros__parameters": {"trace_path": "x", "executor": "single"}}})
    assert node_parameters(sections, "observer", "/quad") == {"executor": "single"}  # shared: any node's


def test_bad_node_local_values_are_refused_with_the_allowed_values(tmp_path):
    with pytest.raises(ConfigError, match=r"parameter 'timing': got 'fast'; allowed: a string, one of "
                                          r"'lockstep', 'realtime'"):
        split_local("controller", {"timing": "fast"})
    with pytest.raises(ConfigError, match=r"parameter 'viz_rate': got 0.0; allowed: a number, in \(0, inf\)"):
        split_local("plant", {"viz_rate": 0.0})
    with pytest.raises(ConfigError, match=r"parameter 'compress': got 'yes'; allowed: true/false"):
        split_local("recorder", {"compress": "yes"})


def test_the_offline_loader_validates_then_ignores_node_local_parameters(tmp_path):
    doc = {"/**/plant": {"ros__parameters": {"duration": 3.0, "clock_rate": 50, "viz": True}}}
    _, path = _file(tmp_path, doc)
    assert load_scenario(path).plant.duration == 3.0
    doc["/**/plant"]["ros__parameters"]["clock_rate"] = -1.0
    _, path = _file(tmp_path, doc)
    with pytest.raises(ConfigError, match="'clock_rate'"):
        load_scenario(path)
