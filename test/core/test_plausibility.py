"""The authority check (control/plausibility.py): analytic authority, tripping, and the swapped-rotor case."""

from __future__ import annotations

import math

import pytest

from quad_gpebo_control.control.plausibility import AuthorityCheck, authority
from quad_sim.offline.experiment import scenario_for
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.simulation import build_plant
from quad_sim.offline.stepped import simulate_stepped

from helpers.scenarios import hummingbird

PAPER = load_scenario(default_config_path())


def test_the_authority_is_two_rotors_at_full_speed():
    m = PAPER.controller.model  # l 0.35, C_T 1.105e-5, C_m 1.779e-7, I (1.25, 1.25, 2.5)
    roll, pitch, yaw = authority(m, 1000.0)
    assert roll == pytest.approx(math.sqrt(2) * 0.35 * 1.105e-5 * 1e6 / 1.25, rel=1e-15)
    assert pitch == roll
    assert yaw == pytest.approx(2 * 1.779e-7 * 1e6 / 2.5, rel=1e-15)


def test_it_trips_once_after_the_given_run_of_estimates_beyond_the_authority():
    check = AuthorityCheck((10.0, 10.0, 1.0), steps=3)
    beyond, within = [0.0] * 5 + [1.5], [0.0] * 5 + [0.9]
    assert [check.update(e) for e in (beyond, beyond, within, beyond, beyond)] == [None] * 5  # the run restarts
    text = check.update(beyond)
    assert text is not None and "yaw" in text and "rotor order" in text
    assert check.update(beyond) is None and check.tripped and check.count == 6


def test_it_is_off_for_signed_rotors_and_ignores_non_finite_estimates():
    assert AuthorityCheck(None, steps=1).update([1e9] * 6) is None
    check = AuthorityCheck((1.0, 1.0, 1.0), steps=1)
    assert check.update([0.0, 0.0, 0.0, math.nan, 0.0, 0.0]) is None and check.count == 0


class _Swapped:
    """Our plant with two rotors' commands exchanged (a bridge with the wrong rotor order)."""

    def __init__(self, plant):
        self.plant = plant

    def __getattr__(self, name):
        return getattr(self.plant, name)

    def step(self, omega):
        return self.plant.step([omega[1], omega[0], omega[2], omega[3]])


@pytest.mark.parametrize("scheme", ["gpebo", "eso"])
def test_a_swapped_rotor_pair_trips_the_check_within_a_fraction_of_a_second(scheme):
    sc = scenario_for(hummingbird(backend="numba"), scheme)
    limits = authority(sc.controller.model, sc.controller.actuator.rotor_speed_max)
    right, wrong = simulate_stepped(sc, 1.0), simulate_stepped(sc, 0.3, plant=_Swapped(build_plant(sc)))
    check = AuthorityCheck(limits)
    assert not any(check.update(e) for e in right.disturbance_hat[:, 0])
    check = AuthorityCheck(limits)
    assert any(check.update(e) for e in wrong.disturbance_hat[:, 0])
