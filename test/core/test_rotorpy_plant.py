"""The RotorPy plant backend (quad_sim/rotorpy_plant.py) and the stepped loop (quad_sim/offline/stepped.py).

The tests that need RotorPy skip with the reason where the optional extra is
not installed (``make rotorpy``; ``make test`` installs it).
"""

from __future__ import annotations

import dataclasses
import math
import sys

import numpy as np
import pytest

from quad_gpebo_control.errors import ConfigError
from quad_sim.offline.experiment import scenario_for
from quad_gpebo_control.model import RigidBody
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.simulation import simulate
from quad_sim.offline.stepped import simulate_stepped

from helpers.scenarios import hummingbird

PAPER = load_scenario(default_config_path())
NEEDS_ROTORPY = "the optional RotorPy extra is not installed (make rotorpy, or pip install -e .[rotorpy])"


def _rotorpy():
    return pytest.importorskip("rotorpy", reason=NEEDS_ROTORPY)


# ---------------------------------------------------------------- without RotorPy

@pytest.mark.parametrize("scheme", ["gpebo", "eso", "nftsm"])
def test_the_stepped_loop_flies_our_plant_exactly_as_the_compiled_loop(scheme):
    sc = scenario_for(PAPER, scheme)
    compiled, stepped = simulate(sc, 1.5), simulate_stepped(sc, 1.5)
    for name in compiled.SERIES:
        assert np.array_equal(getattr(compiled, name), getattr(stepped, name)), name


def test_our_rotor_layout_is_read_off_the_mixer():
    from quad_sim.rotorpy_plant import rotor_layout

    pos, direction = rotor_layout(RigidBody.from_params(PAPER.plant.model))
    c = 0.35 * math.sqrt(0.5)
    back_right, front_left, back_left, front_right = (-c, -c, 0.0), (c, c, 0.0), (-c, c, 0.0), (c, -c, 0.0)
    np.testing.assert_allclose(pos, [back_right, front_left, back_left, front_right], atol=1e-15)
    assert direction.tolist() == [1.0, 1.0, -1.0, -1.0]


def test_a_missing_rotorpy_names_the_extra_to_install(monkeypatch):
    from quad_sim import rotorpy_plant

    monkeypatch.setitem(sys.modules, "rotorpy", None)
    monkeypatch.setitem(sys.modules, "rotorpy.vehicles", None)
    monkeypatch.setitem(sys.modules, "rotorpy.vehicles.multirotor", None)
    with pytest.raises(ConfigError, match=r"plant\.backend.*pip install -e \.\[rotorpy\]"):
        rotorpy_plant.require_rotorpy()


def test_reversible_rotors_are_refused_naming_the_parameter():
    from quad_sim.rotorpy_plant import quad_params

    plant = dataclasses.replace(hummingbird().plant, actuator=PAPER.plant.actuator)  # the paper's 'signed'
    with pytest.raises(ConfigError, match=r"actuator\.mode.*cannot reverse"):
        quad_params(plant)


def test_the_stepped_loop_refuses_the_continuous_loop():
    from quad_sim.offline.experiment import simulate_loop

    sc = dataclasses.replace(hummingbird(), plant=dataclasses.replace(hummingbird().plant, loop="continuous"))
    with pytest.raises(ConfigError, match="loop"):
        simulate_loop(sc, 0.01)


# ---------------------------------------------------------------- with RotorPy

def test_the_hummingbird_maps_onto_rotorpys_published_parameters():
    _rotorpy()
    from rotorpy.vehicles.hummingbird_params import quad_params as published

    from quad_sim.rotorpy_plant import quad_params

    ours = quad_params(hummingbird().plant)
    for key in ("mass", "Ixx", "Iyy", "Izz", "Ixy", "Iyz", "Ixz", "num_rotors", "c_Dx", "c_Dy", "c_Dz", "k_eta",
                "k_m", "k_d", "k_z", "k_h", "k_flap", "tau_m", "rotor_speed_min", "rotor_speed_max"):
        assert ours[key] == pytest.approx(published[key], rel=1e-12, abs=0.0), key
    # the same rotors, numbered ours: each of RotorPy's has one of ours at its place, spinning the same way
    for name, where in published["rotor_pos"].items():
        match = [i for i in range(4) if np.allclose(ours["rotor_pos"][f"r{i + 1}"], where, atol=1e-9)]
        assert len(match) == 1, name
        i = int(name[1:]) - 1
        assert ours["rotor_directions"][match[0]] == published["rotor_directions"][i], name


def test_ground_truth_is_the_applied_disturbance_at_hover_without_aerodynamics():
    _rotorpy()
    from quad_sim.rotorpy_plant import RotorpyPlant

    applied = [0.3, -0.2, 0.1, 0.05, -0.04, 0.03]  # F_d [m/s^2], tau_d [rad/s^2]
    plant = RotorpyPlant(dataclasses.replace(hummingbird(aero=False).plant, initial_state=(0.0,) * 12),
                         lambda t: applied)
    np.testing.assert_allclose(plant.lumped_disturbance(), applied, atol=1e-9)


def test_the_vehicle_hovers_still_at_hover_speed():
    _rotorpy()
    from quad_sim.rotorpy_plant import RotorpyPlant

    sc = hummingbird(external=False, integrator="rk4")
    plant = RotorpyPlant(dataclasses.replace(sc.plant, initial_state=(0.0, 0.0, 1.0) + (0.0,) * 9), lambda t: [0.0] * 6)
    hover = [float(plant.body.hover_speed())] * 4
    for _ in range(200):
        plant.step(hover)
    assert plant.t == pytest.approx(0.2)
    np.testing.assert_allclose(plant.pose(), [0.0, 0.0, 1.0, 0.0, 0.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(plant.rotor_speeds, hover, rtol=1e-9)


def test_cnftsm_argpebo_flies_the_hummingbird_on_rotorpy():
    _rotorpy()
    sc = hummingbird(integrator="rk4")
    log = simulate_stepped(scenario_for(sc, "gpebo"), 2.5)
    late = log.t >= 1.5
    tilt = np.degrees(np.abs(log.state[:, 0, 3:5]).max())
    assert tilt < 10.0
    assert np.abs(log.position_error[late, 0]).max() < 0.1
    assert 0.0 <= log.omega.min() and log.omega.max() <= 1500.0


def test_the_ground_truth_changes_nothing_of_the_flight():
    """lumped_disturbance() shares its derivative with the next RK4 step: the states stay bit for bit."""
    _rotorpy()
    from quad_sim.rotorpy_plant import RotorpyPlant

    sc = hummingbird(integrator="rk4")
    a, b = (RotorpyPlant(sc.plant, lambda t: [0.2, -0.1, 0.3, 0.05, 0.0, -0.02]) for _ in range(2))
    command = [470.0, 480.0, 460.0, 475.0]
    for _ in range(50):
        a.lumped_disturbance()
        a.step(command)
        b.step(command)
    assert a.state == b.state


def test_the_observer_can_be_fed_the_rotors_measured_speeds():
    """``observer.rotor_speeds: measured``: the plant's own rotor speeds; for instant rotors they are the command."""
    sc = scenario_for(PAPER, "gpebo")
    measured = dataclasses.replace(sc, observer=dataclasses.replace(sc.observer, rotor_speeds="measured"))
    a, b = simulate_stepped(sc, 0.5), simulate_stepped(measured, 0.5)
    assert np.array_equal(a.omega, b.omega) and np.array_equal(a.velocity_hat, b.velocity_hat)
