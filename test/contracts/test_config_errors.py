"""A bad params file is refused with one ConfigError naming the parameter and the allowed values.

Each case changes one value of the paper's ``config/paper.yaml``; the error
must name the full dotted ROS parameter name (as ``ros2 param`` shows it on
that node) and say what is allowed. The command line turns the same errors
into a single ``error: parameter '...'`` line and exit code 2.
"""

from __future__ import annotations

import copy
import subprocess
import sys
from pathlib import Path

import pytest
import yaml

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import GpeboParams, build, default_config_path, load_scenario

REPO = Path(__file__).resolve().parents[2]
PAPER = yaml.safe_load(default_config_path().read_text())
SHARED, PLANT, OBSERVER, CONTROLLER = "/**", "/**/plant", "/**/observer", "/**/controller"


def write_with(tmp_path: Path, section: str, dotted: str, value) -> Path:
    """The paper's params file with ``dotted`` (a path inside ``section``) set to ``value``."""
    doc = copy.deepcopy(PAPER)
    node = doc[section]["ros__parameters"]
    *parents, leaf = dotted.split(".")
    for key in parents:
        node = node.setdefault(key, {})
    node[leaf] = value
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


# (section, key in the file, value, parameter named by the error, text the message must contain)
OUT_OF_RANGE = [
    (SHARED, "model.mass", -2.0, "model.mass", "in (0, inf)"),
    (SHARED, "model.mass", 0, "model.mass", "in (0, inf)"),
    (SHARED, "model.inertia", [1.25, -1.25, 2.5], "model.inertia", "in (0, inf)"),
    (SHARED, "model.inertia", [1.25, 1.25], "model.inertia", "a list of 3 numbers"),
    (SHARED, "control_rate", 0.0, "control_rate", "in (0, inf)"),
    (CONTROLLER, "position.p", [14, 15, 15], "position.p", "positive odd integers"),
    (CONTROLLER, "attitude.n", [5, 4, 5], "attitude.n", "positive odd integers"),
    (CONTROLLER, "position.q", [13, 13, 0], "position.q", "in [1, inf)"),
    (CONTROLLER, "position.p", [13, 13, 13], "position.p", "1 < p/q < m/n < 2"),  # p/q = 1
    (CONTROLLER, "position.p", [9, 15, 15], "position.p", "1 < p/q < m/n < 2"),  # p/q = 9/13 < 1
    (CONTROLLER, "attitude.p", [7, 5, 5], "attitude.p", "1 < p/q < m/n < 2"),  # p/q = 7/3 > m/n
    (CONTROLLER, "attitude.m", [11, 9, 9], "attitude.m", "1 < p/q < m/n < 2"),  # m/n = 11/5 > 2
    # the chain's ends, which are refused too (m/n = 2 cannot happen with odd m, n)
    (CONTROLLER, "position", {"m": [7] * 3, "n": [5] * 3, "p": [21, 15, 15], "q": [15, 13, 13]},
     "position.p", "1 < p/q < m/n < 2"),  # p/q = 21/15 = m/n = 7/5
    (CONTROLLER, "attitude", {"m": [9] * 3, "n": [5] * 3, "p": [5, 9, 5], "q": [3, 5, 3]},
     "attitude.p", "1 < p/q < m/n < 2"),  # channel 1: p/q = 9/5 = m/n
    (CONTROLLER, "attitude.m", [9, 9, 5], "attitude.m", "1 < p/q < m/n < 2"),  # m/n = 5/5 = 1
    (CONTROLLER, "position.k1", [1.0, 0.0, 1.0], "position.k1", "in (0, inf)"),
    (CONTROLLER, "attitude.alpha", [13.0, -1.0, 13.0], "attitude.alpha", "in (0, inf)"),
    (CONTROLLER, "boundary_layer", 0.0, "boundary_layer", "in (0, inf)"),  # d
    (CONTROLLER, "thrust_floor", -0.98, "thrust_floor", "in (0, inf)"),
    (OBSERVER, "gpebo.rho", 0.0, "gpebo.rho", "in (0, 1)"),
    (OBSERVER, "gpebo.rho", 1.0, "gpebo.rho", "in (0, 1)"),
    (OBSERVER, "gpebo.rho", 1.5, "gpebo.rho", "in (0, 1)"),
    (OBSERVER, "gpebo.lambda", 0.0, "gpebo.lambda", "in (0, inf)"),
    (OBSERVER, "gpebo.gamma", [0.44] * 5 + [-0.44], "gpebo.gamma", "in (0, inf)"),
    (OBSERVER, "gpebo.a1", [0.0] * 6, "gpebo.a1", "in (0, inf)"),
    (OBSERVER, "gpebo.b1", [7.04] * 5 + [-1.0], "gpebo.b1", "in (0, inf)"),
    (OBSERVER, "gpebo.a2", [-250.0] * 6, "gpebo.a2", "in (0, inf)"),
    (OBSERVER, "gpebo.b2", [0.0] * 6, "gpebo.b2", "in (0, inf)"),
    (OBSERVER, "gpebo.restart_period", -1.0, "gpebo.restart_period", "in [0, inf)"),
    (OBSERVER, "gpebo", {"restart_period": 60.0, "handover": 90.0}, "gpebo.handover",
     "handover < restart_period"),
    (OBSERVER, "eso.bandwidth", [0.0] * 6, "eso.bandwidth", "in (0, inf)"),
    (PLANT, "disturbance.force.pieces", ["constant 0", "constant 3", "ramp 3", "sine 3 3 1", "constant 0"],
     "disturbance.force.pieces", "'ramp OFFSET SLOPE'"),
    (PLANT, "disturbance.torque.pieces", ["constant 0", "wind 3", "sine 2 2 1", "constant -2", "constant 0"],
     "disturbance.torque.pieces", "'constant V'"),
    (PLANT, "disturbance.force.pieces", ["constant 0"], "disturbance.force.pieces", "one piece per start time"),
    (PLANT, "disturbance.force.starts", [0.0, 20.0, 10.0, 30.0, 40.0], "disturbance.force.starts",
     "strictly increasing"),
    (PLANT, "initial_state", [0.0] * 11, "initial_state", "a list of 12 numbers"),
    (PLANT, "integration_substeps", 0, "integration_substeps", "in [1, inf)"),
]

WRONG_TYPE = [
    (SHARED, "control_rate", "fast", "control_rate", "a number"),
    (SHARED, "model.mass", True, "model.mass", "a number"),
    (SHARED, "model.mass", [2.0], "model.mass", "a number"),
    (SHARED, "model.inertia", 1.25, "model.inertia", "a list of 3 numbers"),
    (SHARED, "actuator.mode", "reversible", "actuator.mode", "one of 'signed', 'limited'"),
    (OBSERVER, "kind", "kalman", "kind", "one of 'gpebo', 'eso', 'none'"),
    (OBSERVER, "gpebo.substeps", 1.5, "gpebo.substeps", "an integer"),
    (OBSERVER, "gpebo.substeps", 2 ** 64, "gpebo.substeps", "64-bit"),
    (OBSERVER, "gpebo.gamma", "0.44", "gpebo.gamma", "a list of 6 numbers"),
    (OBSERVER, "gpebo.rho", None, "gpebo.rho", "a number"),
    (CONTROLLER, "position.m", [7.0, 7.5, 7.0], "position.m", "a list of 3 integers"),
    (CONTROLLER, "trajectory.kind", 3, "trajectory.kind", "a string"),
    (PLANT, "disturbance.force.pieces", "constant 3", "disturbance.force.pieces", "a list of strings"),
    (PLANT, "duration", float("nan"), "duration", "a number"),
    (PLANT, "duration", float("inf"), "duration", "a number"),
]

UNKNOWN = [
    (OBSERVER, "gpebo.rhoo", 0.5, "gpebo.rhoo", "did you mean 'gpebo.rho'"),
    (OBSERVER, "boundary_layer", 0.2, "boundary_layer", "unknown parameter in section '/**/observer'"),
    (SHARED, "model.masss", 2.0, "model.masss", "did you mean 'model.mass'"),
    (CONTROLLER, "position", 1.0, "position", "is a group of parameters"),
    (PLANT, "disturbance.wind.gain", [1.0, 1.0, 1.0], "disturbance.wind.gain", "unknown parameter"),
]


@pytest.mark.parametrize("section,key,value,name,allowed", OUT_OF_RANGE + WRONG_TYPE + UNKNOWN,
                         ids=lambda v: v if isinstance(v, str) and "." in v else None)
def test_a_bad_value_is_refused_naming_the_parameter(tmp_path, section, key, value, name, allowed):
    with pytest.raises(ConfigError) as caught:
        load_scenario(write_with(tmp_path, section, key, value))
    err = caught.value
    assert err.parameter == name
    assert str(err).startswith(f"parameter '{name}': ")
    assert allowed in str(err)
    assert "\n" not in str(err)


def test_every_value_error_says_what_is_allowed(tmp_path):
    for section, key, value, _name, _ in OUT_OF_RANGE + WRONG_TYPE:
        with pytest.raises(ConfigError, match="allowed: "):
            load_scenario(write_with(tmp_path, section, key, value))


def test_the_shipped_file_and_the_defaults_load():
    scenario = load_scenario(default_config_path())
    assert scenario.observer.gpebo.restart_period == 0.0  # the paper: no restarts
    assert build(GpeboParams, {}) == GpeboParams()


def test_a_missing_file_is_refused(tmp_path):
    with pytest.raises(ConfigError, match=r"^parameter 'params_file': cannot read .*missing\.yaml"):
        load_scenario(tmp_path / "missing.yaml")


@pytest.mark.parametrize("text", ["/**: {ros__parameters: {control_rate: [1000.0}}\n",  # unbalanced
                                  "/**:\n  ros__parameters:\n    model:\n   mass: 2.0\n",  # bad indentation
                                  "/**: {ros__parameters: {control_rate: !!float fast}}\n",  # bad tagged scalar
                                  "/**: {ros__parameters: {duration: 2020-13-45}}\n",  # impossible date
                                  "[" * 3000])
def test_invalid_yaml_is_refused(tmp_path, text):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    with pytest.raises(ConfigError, match=r"^parameter 'params_file': .* is not valid YAML: "):
        load_scenario(path)


@pytest.mark.parametrize("content", [b"", b"- 1\n- 2\n", b"\xff\xfe\x00bad", b"just text\n",
                                     b"/**: {ros__parameters: 3}\n", b"/**: {params: {}}\n"])
def test_a_file_that_is_no_params_file_is_refused(tmp_path, content):
    path = tmp_path / "bad.yaml"
    path.write_bytes(content)
    with pytest.raises(ConfigError):
        load_scenario(path)


def test_a_self_referencing_document_is_refused(tmp_path):
    path = tmp_path / "loop.yaml"
    path.write_text("/**:\n  ros__parameters: &a\n    model: *a\n")
    with pytest.raises(ConfigError, match="refers to itself"):
        load_scenario(path)


@pytest.mark.parametrize("digits", [200, 5000])  # 5000: beyond Python's int-from-text limit
def test_huge_values_are_shown_shortly(tmp_path, digits):
    path = tmp_path / "huge.yaml"
    path.write_text("/**/controller:\n  ros__parameters:\n    position:\n      p: [1" + "0" * digits + "1, 15, 15]\n")
    with pytest.raises(ConfigError) as caught:
        load_scenario(path)
    assert len(str(caught.value)) < 300


def test_non_string_parameter_names_are_refused():
    with pytest.raises(ConfigError, match="parameter names are strings"):
        build(GpeboParams, {1: 2.0})


# ---------------------------------------------------------------- the command line

def run_cli(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "quad_sim.cli", *args], cwd=REPO, capture_output=True,
                          text=True, timeout=120)


@pytest.mark.parametrize("case", ["negative-mass", "rho", "unknown-key", "invalid-yaml", "missing-file",
                                  "odd-powers", "rotorpy-signed"])
def test_experiment_prints_one_error_line_and_exits_2(tmp_path, case):
    if case == "negative-mass":
        path, name = write_with(tmp_path, SHARED, "model.mass", -1.0), "model.mass"
    elif case == "rho":
        path, name = write_with(tmp_path, OBSERVER, "gpebo.rho", 2.0), "gpebo.rho"
    elif case == "unknown-key":
        path, name = write_with(tmp_path, OBSERVER, "gpebo.gama", [0.4] * 6), "gpebo.gama"
    elif case == "odd-powers":
        path, name = write_with(tmp_path, CONTROLLER, "attitude.m", [3, 9, 9]), "attitude.m"
    elif case == "rotorpy-signed":  # RotorPy's rotors cannot reverse (or RotorPy is not installed)
        import importlib.util

        path = write_with(tmp_path, PLANT, "backend", "rotorpy")
        name = "actuator.mode" if importlib.util.find_spec("rotorpy") else "plant.backend"
    elif case == "invalid-yaml":
        path, name = tmp_path / "bad.yaml", "params_file"
        path.write_text("/**: {ros__parameters: {control_rate: [}\n")
    else:
        path, name = tmp_path / "missing.yaml", "params_file"
    result = run_cli("experiment", "--config", str(path), "--no-figures", "--no-progress")
    assert result.returncode == 2, result.stderr
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith(f"error: parameter '{name}': ")
    assert "Traceback" not in result.stderr + result.stdout
