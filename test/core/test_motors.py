"""Motor dynamics (``model.motor_time_constant``): the model, our plant, the loops and the observers' input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quad_sim.offline.continuous import simulate_continuous
from quad_gpebo_control.errors import ConfigError
from quad_sim.offline.experiment import scenario_for
from quad_gpebo_control.kernels.layout import ROTOR_SOURCE_CODES
from quad_gpebo_control.model import RigidBody, motor_decay, motor_rate, motor_step
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_gpebo_control.params.schema import ROTOR_SPEED_SOURCES, ModelParams, ObserverParams
from quad_gpebo_control.params.validation import build
from quad_gpebo_control.params.vehicles import vehicle_path
from quad_sim.offline.simulation import build_plant, simulate
from quad_sim.offline.stepped import simulate_stepped

from quad_sim.disturbances import external_disturbance
from quad_sim.plant import Plant

PAPER = load_scenario(default_config_path())
HUMMINGBIRD = load_scenario([default_config_path(), vehicle_path("hummingbird")])
CRAZYFLIE = load_scenario([default_config_path(), vehicle_path("crazyflie")])


def _source(sc, source: str):
    return dataclasses.replace(sc, observer=dataclasses.replace(sc.observer, rotor_speeds=source))


# ---------------------------------------------------------------- the model

def test_the_motor_step_is_the_exact_solution_of_the_lag():
    tau, h, w0, c = 0.005, 1e-3, 300.0, 500.0
    w = w0
    for n in range(1, 51):
        w = motor_step(w, c, motor_decay(h, tau))
        assert w == pytest.approx(c + (w0 - c) * math.exp(-n * h / tau), rel=1e-13)
    # and it solves w' = (w_cmd - w) / tau: the slope at the start is motor_rate
    eps = 1e-9
    assert (motor_step(w0, c, motor_decay(eps, tau)) - w0) / eps == pytest.approx(motor_rate(w0, c, tau), rel=1e-5)


def test_instant_rotors_are_an_explicit_branch_not_a_division():
    assert motor_decay(1e-3, 0.0) == 0.0
    assert motor_step(123.0, 456.0, motor_decay(1e-3, 0.0)) == 456.0


def test_the_shipped_vehicles_carry_their_motor_time_constant_in_the_model():
    assert PAPER.plant.model.motor_time_constant == 0.0
    assert HUMMINGBIRD.plant.model.motor_time_constant == 0.005
    assert HUMMINGBIRD.observer.model.motor_time_constant == 0.005  # one number, every node
    assert CRAZYFLIE.plant.model.motor_time_constant == 0.072


def test_a_negative_motor_time_constant_is_refused_naming_it():
    with pytest.raises(ConfigError, match=r"motor_time_constant"):
        build(ModelParams, {"motor_time_constant": -0.01})


def test_the_old_rotorpy_motor_time_constant_is_refused_with_where_it_went(tmp_path):
    f = tmp_path / "old.yaml"
    f.write_text("/**/plant:\n  ros__parameters:\n    rotorpy:\n      motor_time_constant: 0.005\n")
    with pytest.raises(ConfigError, match=r"rotorpy\.motor_time_constant.*moved to 'model\.motor_time_constant'"):
        load_scenario([default_config_path(), f])


def test_the_rotor_speed_sources_are_the_kernels_codes():
    assert tuple(ROTOR_SOURCE_CODES) == ROTOR_SPEED_SOURCES
    assert ObserverParams().rotor_speeds == "modelled"


# ---------------------------------------------------------------- our plant

def _plant(sc, compiled: bool) -> Plant:
    p = sc.plant
    return Plant(RigidBody.from_params(p.model), external_disturbance(p.disturbance), 1.0 / p.control_rate,
                 p.integration_substeps, p.initial_state, None, (0.0, p.actuator.rotor_speed_max), compiled=compiled)


@pytest.mark.parametrize("substeps", [1, 3])
def test_the_compiled_plant_steps_the_motors_as_the_readable_plant(substeps):
    sc = dataclasses.replace(HUMMINGBIRD, plant=dataclasses.replace(HUMMINGBIRD.plant, integration_substeps=substeps))
    a, b = _plant(sc, compiled=False), _plant(sc, compiled=True)
    assert a.rotor_speeds == b.rotor_speeds
    rng = np.random.default_rng(1)
    for _ in range(200):
        cmd = (470.0 + 60.0 * rng.standard_normal(4)).tolist()
        a.step(cmd)
        b.step(cmd)
        assert a.state == b.state and a.rotor_speeds == b.rotor_speeds


def test_the_plants_rotors_lag_their_command_from_hover():
    plant = _plant(HUMMINGBIRD, compiled=True)
    hover = RigidBody.from_params(HUMMINGBIRD.plant.model).hover_speed()
    assert plant.rotor_speeds == [hover] * 4
    for n in range(1, 21):
        plant.step([600.0, 600.0, 2000.0, -5.0])  # limits apply to the command: 2000 -> 1500, -5 -> 0
        for w, c in zip(plant.rotor_speeds, [600.0, 600.0, 1500.0, 0.0]):
            assert w == pytest.approx(c + (hover - c) * math.exp(-n * 1e-3 / 0.005), rel=1e-12)


def test_instant_rotors_turn_at_the_clipped_command():
    plant = build_plant(dataclasses.replace(PAPER, plant=dataclasses.replace(
        PAPER.plant, actuator=dataclasses.replace(PAPER.plant.actuator, mode="limited"))))
    plant.step([100.0, -3.0, 2000.0, 400.0])
    assert plant.rotor_speeds == [100.0, 0.0, 1000.0, 400.0]


def test_the_motor_lag_changes_the_flight():
    sc = scenario_for(HUMMINGBIRD, "gpebo")
    instant = dataclasses.replace(sc, plant=dataclasses.replace(
        sc.plant, model=dataclasses.replace(sc.plant.model, motor_time_constant=0.0)))
    a, b = simulate(sc, 0.3), simulate(instant, 0.3)
    assert not np.array_equal(a.state, b.state)


# ---------------------------------------------------------------- the loops and the observers' input

@pytest.mark.parametrize("source", ROTOR_SPEED_SOURCES)
@pytest.mark.parametrize("scheme", ["gpebo", "eso"])
def test_the_stepped_loop_flies_the_motors_exactly_as_the_compiled_loop(source, scheme):
    sc = _source(scenario_for(HUMMINGBIRD, scheme), source)
    compiled, stepped = simulate(sc, 0.8), simulate_stepped(sc, 0.8)
    for name in compiled.SERIES:
        assert np.array_equal(getattr(compiled, name), getattr(stepped, name)), name


def test_modelled_is_command_bit_for_bit_for_instant_rotors():
    sc = scenario_for(PAPER, "gpebo")
    a, b = simulate(_source(sc, "command"), 1.0), simulate(_source(sc, "modelled"), 1.0)
    assert np.array_equal(a.velocity_hat, b.velocity_hat) and np.array_equal(a.state, b.state)


def test_modelled_is_measured_on_our_plant_when_the_models_agree():
    """The observer's motor model of the commands is our plant's motors: the same speeds, the same estimates."""
    sc = scenario_for(HUMMINGBIRD, "gpebo")
    a, b, c = (simulate(_source(sc, s), 1.0) for s in ("modelled", "measured", "command"))
    assert np.array_equal(a.velocity_hat, b.velocity_hat) and np.array_equal(a.disturbance_hat, b.disturbance_hat)
    assert not np.array_equal(a.velocity_hat, c.velocity_hat)


def test_the_motor_model_makes_the_observers_disturbance_estimate_right():
    """Fed the commands on a lagging plant, the estimate carries the lag's thrust error; modelled, it does not."""
    sc = scenario_for(CRAZYFLIE, "eso")
    modelled, command = simulate(_source(sc, "modelled"), 3.0), simulate(_source(sc, "command"), 3.0)
    late = modelled.t >= 1.0

    def error(log):
        return np.abs(log.disturbance_hat[late, 0, :3] - log.disturbance[late, 0, :3]).mean()

    assert error(modelled) < 0.5 * error(command)


def test_the_continuous_loop_has_the_motors():
    sc = scenario_for(HUMMINGBIRD, "gpebo")
    instant = dataclasses.replace(sc, plant=dataclasses.replace(
        sc.plant, model=dataclasses.replace(sc.plant.model, motor_time_constant=0.0)))
    a, b = simulate_continuous(sc, 0.5), simulate_continuous(instant, 0.5)
    assert np.isfinite(a.state).all() and not np.array_equal(a.state, b.state)
    fast = dataclasses.replace(sc, plant=dataclasses.replace(
        sc.plant, model=dataclasses.replace(sc.plant.model, motor_time_constant=1e-4)))
    with pytest.raises(ConfigError, match=r"model\.motor_time_constant"):
        simulate_continuous(fast, 0.1)
