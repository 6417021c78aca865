"""The observers are fed the achieved wrench: the mixer of the rotor speeds sent, not the law's demanded U.

On a run whose allocation saturates (the paper's model with limited rotors: its torques are far beyond what
positive speeds give), the offline loop's estimates are replayed bit for bit by a fresh observer fed the
logged rotor speeds, and differ from those of an observer fed speeds that would realise the demand.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from quad_gpebo_control.control.allocation import squared_speeds
from quad_sim.offline.experiment import replay_observer, scenario_for
from quad_gpebo_control.model import RigidBody, mixer
from quad_gpebo_control.numerics import signed_sqrt
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.simulation import simulate

DURATION = 0.3


def limited(scenario):
    rep = dataclasses.replace
    return rep(scenario, plant=rep(scenario.plant, actuator=rep(scenario.plant.actuator, mode="limited")),
               controller=rep(scenario.controller, actuator=rep(scenario.controller.actuator, mode="limited")))


def test_the_observer_gets_the_mixer_of_the_speeds_sent_not_the_demand():
    scenario = limited(scenario_for(load_scenario(default_config_path()), "gpebo"))
    log = simulate(scenario, DURATION)
    body = RigidBody.from_params(scenario.controller.model)
    omega, u = log.omega[:, 0], log.u[:, 0]
    achieved = np.array([mixer(list(w), body) for w in omega])
    saturated = ~np.all(np.isclose(achieved, u, rtol=1e-9, atol=1e-9), axis=1)
    assert saturated.mean() > 0.5  # the case that matters: the achieved wrench is not the demanded one

    logged = np.concatenate([log.velocity_hat[:, 0], log.disturbance_hat[:, 0]], axis=1)
    np.testing.assert_array_equal(replay_observer(scenario, log, omega), logged)

    demanded_speeds = np.array([[signed_sqrt(v) for v in squared_speeds(list(row), body)] for row in u])
    assert not np.allclose(replay_observer(scenario, log, demanded_speeds)[1:], logged[1:], rtol=1e-3, atol=1e-3)


def test_the_replay_feeds_the_observer_as_the_node_does_on_a_lagged_vehicle():
    """The Hummingbird (5 ms motors, ``rotor_speeds: modelled``): the replay is the live observer bit for bit
    (the adaptation health of the experiment's JSON is the node's), and a replay fed the raw commands is not."""
    from quad_gpebo_control.params import vehicle_path

    scenario = scenario_for(load_scenario([default_config_path(), vehicle_path("hummingbird")]), "gpebo")
    assert scenario.observer.model.motor_time_constant > 0 and scenario.observer.rotor_speeds == "modelled"
    log = simulate(scenario, DURATION)
    logged = np.concatenate([log.velocity_hat[:, 0], log.disturbance_hat[:, 0]], axis=1)
    np.testing.assert_array_equal(replay_observer(scenario, log), logged)
    commands = dataclasses.replace(scenario, observer=dataclasses.replace(scenario.observer, rotor_speeds="command"))
    assert not np.array_equal(replay_observer(commands, log), logged)
