"""Smooth commands (issue 20): the window figure, the remedies of control/smoothing.py, their parameters."""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_gpebo_control.control.smoothing import implicit_power, regularised_power, resolution_width, shaping_power
from quad_sim.offline.experiment import metrics_of, scenario_for
from quad_gpebo_control.kernels.core import REC_FIELDS
from quad_gpebo_control.numerics import odd_power
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.plots import command_window
from quad_sim.offline.simulation import simulate

sys.path.insert(0, str(Path(__file__).parents[1] / "helpers"))
from reference_loop import reference_run  # noqa: E402

SCENARIO = load_scenario(default_config_path())


def test_command_window_draws_every_panel_and_curve(tmp_path):
    log = simulate(SCENARIO, duration=0.3)
    assert np.isfinite(log.omega).all()
    path = command_window({"sampled": {"paper law": log}, "again": {"a": log, "b": log}}, tmp_path / "w.png",
                          start=0.05, width=0.2)
    assert path == tmp_path / "w.png" and path.stat().st_size > 10_000


# ---------------------------------------------------------------- the remedies (control/smoothing.py)

R = 1.0 / 3.0  # 2 - p/q of the paper's attitude loops


def test_resolution_width_is_where_the_secant_slope_is_one_over_h():
    h, beta, p, q = 1e-3, 15.0, 5, 3
    w = resolution_width(beta, p, q, h)
    assert w == pytest.approx(8.5e-4, rel=0.01)
    assert beta * q / p * w ** (1.0 - p / q) == pytest.approx(1.0 / h, rel=1e-12)


@pytest.mark.parametrize("v", [-3.0, -0.2, 0.1, 0.5, 7.0])
def test_regularised_power_is_the_paper_power_outside_the_width(v):
    assert regularised_power(v, R, 0.1) == odd_power(v, R)


def test_regularised_power_is_continuous_odd_and_of_finite_slope_inside():
    w = 0.1
    assert regularised_power(w * (1 - 1e-12), R, w) == pytest.approx(odd_power(w, R), rel=1e-9)
    assert regularised_power(-0.03, R, w) == -regularised_power(0.03, R, w)
    assert regularised_power(1e-9, R, w) / 1e-9 == pytest.approx(w ** (R - 1.0))  # 4.64, not 1e6
    assert regularised_power(0.0, R, w) == 0.0


@pytest.mark.parametrize("v, ch", [(1e-6, 0.009), (3e-4, 0.009), (0.05, 0.009), (2.0, 0.009), (-0.7, 0.02),
                                   (1e3, 1e-4), (0.1, 5.0)])
def test_implicit_power_is_the_backward_euler_step(v, ch):
    """z = |x_{k+1}|^r solves x_{k+1} + ch x_{k+1}^r = v: |x| = z^(1/r) and z^(1/r) + ch z = |v|."""
    y = implicit_power(v, R, ch)
    z = abs(y)
    assert math.copysign(1.0, y) == math.copysign(1.0, v)
    assert z ** (1.0 / R) + ch * z == pytest.approx(abs(v), rel=1e-12)
    assert z <= abs(v) ** R and z <= abs(v) / ch  # never beyond the explicit term nor a period's worth


def test_implicit_power_has_slope_one_over_ch_at_zero_and_is_explicit_without_a_period():
    assert implicit_power(1e-12, R, 0.009) / 1e-12 == pytest.approx(1.0 / 0.009, rel=1e-6)
    assert implicit_power(0.0, R, 0.009) == 0.0
    assert implicit_power(0.3, R, 0.0) == odd_power(0.3, R)


def test_shaping_power_maps_arrays_element_by_element():
    v = np.array([-0.5, -1e-4, 0.0, 2e-3, 0.2])
    assert shaping_power(v, R, 1, 0.01, None).tolist() == [regularised_power(x, R, 0.01) for x in v]
    ch = np.array([0.009, 0.01, 0.02, 0.009, 0.5])
    assert shaping_power(v, R, 2, 0.0, ch).tolist() == [implicit_power(x, R, c) for x, c in zip(v, ch)]
    assert shaping_power(v, R, 0, 0.01, ch).tolist() == [odd_power(x, R) for x in v]  # the paper's term


def smoothed(scenario, kind: str, width: float = 100.0):
    sm = dataclasses.replace(scenario.controller.smoothing, kind=kind, width=width)
    return dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, smoothing=sm))


@pytest.mark.parametrize("kind", ["regularised", "implicit"])
def test_kernel_with_a_remedy_equals_the_python_classes_bit_for_bit(kind):
    """The compiled law and the readable one call the same remedy function; and the remedy acts."""
    scenario = smoothed(scenario_for(SCENARIO, "gpebo"), kind)
    log = simulate(scenario, 0.35, roundtrip=False)
    mine = np.concatenate([getattr(log, k) for k, _ in REC_FIELDS], axis=2)[:, 0]
    ref = reference_run(scenario, 0.35)
    assert np.isfinite(ref).all()
    np.testing.assert_array_equal(mine, ref)
    paper = simulate(scenario_for(SCENARIO, "gpebo"), 0.35, roundtrip=False)
    assert not np.array_equal(paper.omega, log.omega)


def test_the_paper_scenario_keeps_the_paper_law():
    assert SCENARIO.controller.smoothing.kind == "none"


@pytest.mark.parametrize("value, key, allowed", [("smooth", "smoothing.kind", "'none', 'regularised', 'implicit'"),
                                                 (0.0, "smoothing.width", "in (0, inf)"),
                                                 (-1.0, "smoothing.width", "in (0, inf)")])
def test_a_bad_remedy_is_one_line_naming_the_parameter(tmp_path, value, key, allowed):
    doc = yaml.safe_load(default_config_path().read_text())
    doc["/**/controller"]["ros__parameters"].setdefault("smoothing", {})[key.split(".")[1]] = value
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(doc))
    done = subprocess.run([sys.executable, "-m", "quad_sim.cli", "experiment", "--config", str(path),
                           "--no-figures", "--no-progress", "--duration", "0.01"], capture_output=True, text=True)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:") and f"'{key}'" in lines[0] and allowed in lines[0]


def test_the_experiments_smoothing_override_is_validated_as_a_params_file(tmp_path):
    done = subprocess.run([sys.executable, "-m", "quad_sim.cli", "experiment", "--smoothing", "regularised",
                           "--smoothing-width", "-1", "--no-figures", "--no-progress", "--duration", "0.01"],
                          capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.strip() == (
        "error: parameter 'smoothing.width': got -1.0; allowed: a number, in (0, inf)")
    out = tmp_path / "r.json"
    done = subprocess.run([sys.executable, "-m", "quad_sim.cli", "experiment", "--smoothing", "implicit",
                           "--schemes", "gpebo", "--no-figures", "--no-progress", "--duration", "0.2", "--json",
                           str(out)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    log = simulate(smoothed(scenario_for(SCENARIO, "gpebo"), "implicit"), 0.2)
    assert json.loads(out.read_text())["schemes"]["gpebo"]["ISE"]["x"] == metrics_of(log)["ISE"]["x"]
