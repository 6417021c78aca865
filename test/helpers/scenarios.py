"""Scenarios the tests share (imported as ``helpers.scenarios``)."""

from __future__ import annotations

import dataclasses

from quad_gpebo_control.params import default_config_path, load_scenario

PAPER = load_scenario(default_config_path())


def _with_model(p, model, **changes):
    """A node's parameters with ``model`` fields replaced (and limited rotors where the node has an actuator)."""
    if hasattr(p, "actuator"):
        changes["actuator"] = dataclasses.replace(p.actuator, mode="limited", rotor_speed_max=1500.0)
    return dataclasses.replace(p, model=dataclasses.replace(p.model, **model), **changes)


def hummingbird(external: bool = True, aero: bool = True, **rotorpy):
    """The paper scenario on RotorPy 3.0's AscTec Hummingbird (its hummingbird_params.py numbers)."""
    model = dict(mass=0.5, gravity=9.81, inertia=(3.65e-3, 3.68e-3, 7.03e-3), arm_length=0.17, c_t=5.57e-6,
                 c_m=1.36e-7, k_t=4 * 1.19e-4 * 469.0, k_c=0.0)
    rp = dataclasses.replace(PAPER.plant.rotorpy, c_d=(0.5e-2, 0.5e-2, 1e-2), k_d=1.19e-4, k_z=2.32e-4, k_h=3.39e-3,
                             k_flap=0.0, motor_time_constant=0.005, aero=aero, external_disturbance=external,
                             **rotorpy)
    plant = _with_model(PAPER.plant, model, backend="rotorpy", rotorpy=rp, initial_state=(1.0, 0.0, 2.0) + (0.0,) * 9)
    cf = dataclasses.replace(PAPER.controller.command_filter, start="command")
    return dataclasses.replace(PAPER, plant=plant, controller=_with_model(PAPER.controller, model, command_filter=cf),
                               observer=_with_model(PAPER.observer, model))
