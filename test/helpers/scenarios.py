"""Scenarios the tests share (imported as ``helpers.scenarios``)."""

from __future__ import annotations

import dataclasses

from quad_gpebo_control.params import default_config_path, load_scenario
from quad_gpebo_control.params.vehicles import vehicle_path

PAPER = load_scenario(default_config_path())


def hummingbird(external: bool = True, aero: bool = True, backend: str = "rotorpy", **rotorpy):
    """The shipped Hummingbird scenario (config/vehicles/hummingbird.yaml over the paper's) on ``backend``,
    started at the helix's first point; ``rotorpy``: ``plant.rotorpy`` fields to replace."""
    sc = load_scenario([default_config_path(), vehicle_path("hummingbird")])
    rp = dataclasses.replace(sc.plant.rotorpy, aero=aero, external_disturbance=external, **rotorpy)
    plant = dataclasses.replace(sc.plant, backend=backend, rotorpy=rp, initial_state=(1.0, 0.0, 2.0) + (0.0,) * 9)
    return dataclasses.replace(sc, plant=plant)
