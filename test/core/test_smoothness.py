"""Smooth commands (issue 20): the window figure."""

from __future__ import annotations

import numpy as np

from quad_gpebo_control.params import default_config_path, load_scenario
from quad_gpebo_control.plots import command_window
from quad_gpebo_control.simulation import simulate

SCENARIO = load_scenario(default_config_path())


def test_command_window_draws_every_panel_and_curve(tmp_path):
    log = simulate(SCENARIO, duration=0.3)
    assert np.isfinite(log.omega).all()
    path = command_window({"sampled": {"paper law": log}, "again": {"a": log, "b": log}}, tmp_path / "w.png",
                          start=0.05, width=0.2)
    assert path == tmp_path / "w.png" and path.stat().st_size > 10_000
