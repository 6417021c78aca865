"""The plant model, mixer and allocation against analytic cases."""

import numpy as np
import pytest

from quad_gpebo_control.control.allocation import allocate, squared_speeds
from quad_gpebo_control.params import ModelParams
from quad_gpebo_control.profiles import Constant, Piecewise
from quad_gpebo_control.model import RigidBody, mixer
from quad_sim.plant import Plant

BODY = RigidBody.from_params(ModelParams())


def no_disturbance(t):
    return [0.0] * 6


def test_hover_is_an_equilibrium():
    w = BODY.hover_speed()
    state = [0.3, -0.2, 2.0, 0.0, 0.0, 0.7] + [0.0] * 6  # any position and yaw
    plant = Plant(BODY, no_disturbance, 1e-3, initial_state=state)
    for _ in range(1000):
        plant.step([w] * 4)
    assert np.allclose(plant.state, state, atol=1e-12)


def test_hover_thrust_balances_gravity():
    u = mixer([BODY.hover_speed()] * 4, BODY)
    assert u[0] == pytest.approx(BODY.mass * BODY.gravity)
    assert u[1:] == pytest.approx([0.0, 0.0, 0.0])


@pytest.mark.parametrize("u", [[19.6, 0.0, 0.0, 0.0], [25.0, 1.0, -2.0, 0.05], [10.0, 300.0, -150.0, 3.0]])
def test_signed_allocation_inverts_the_mixer(u):
    assert mixer(allocate(u, BODY, "signed"), BODY) == pytest.approx(u, rel=1e-12, abs=1e-9)


def test_allocation_matrix_is_the_inverse_of_the_mixing_matrix():
    rng = np.random.default_rng(0)
    for _ in range(20):
        w2 = rng.uniform(0, 1e6, 4)
        u = mixer(np.sqrt(w2), BODY)
        assert squared_speeds(u, BODY) == pytest.approx(list(w2), rel=1e-9)


def test_paper_torques_need_negative_squared_speeds():
    # a few N m is all positive speeds give; the paper's loop asks for hundreds
    w2 = squared_speeds([19.6, 300.0, 0.0, 0.0], BODY)
    assert min(w2) < 0


def test_limited_allocation_clips_to_the_rotor_range():
    w = allocate([19.6, 300.0, 0.0, 0.0], BODY, "limited", rotor_speed_max=1000.0)
    assert all(0.0 <= v <= 1000.0 for v in w)
    assert min(w) == 0.0 and max(w) == 1000.0


def test_constant_force_disturbance_accelerates_as_given():
    force = Piecewise((0.0,), (Constant(3.0),))
    plant = Plant(BODY, lambda t: [0.0, 0.0, force(t), 0.0, 0.0, 0.0], 1e-3, initial_state=[0.0] * 12)
    w = BODY.hover_speed()
    for _ in range(1000):
        plant.step([w] * 4)
    # z'' = 3 - k_t/m z': z'(1) = 3 m/k_t (1 - exp(-k_t t / m))
    a = BODY.k_t / BODY.mass
    assert plant.state[8] == pytest.approx(3.0 / a * (1 - np.exp(-a)), rel=1e-9)


def test_batched_plant_equals_single_runs():
    w = BODY.hover_speed()
    states = [[0.0] * 12, [1.0, 0, 0, 0.1, 0, 0] + [0.0] * 6]
    batch = Plant(BODY, no_disturbance, 1e-3, initial_state=np.array(states).T, batch=2)
    singles = [Plant(BODY, no_disturbance, 1e-3, initial_state=s) for s in states]
    omega = [w * 1.01, w, w * 0.99, w]
    for _ in range(200):
        batch.step([np.full(2, v) for v in omega])
        for p in singles:
            p.step(omega)
    assert np.array(batch.state).T == pytest.approx(np.array([p.state for p in singles]), rel=1e-14, abs=1e-14)


def test_a_diverged_single_run_raises_a_clear_error():
    from quad_gpebo_control.errors import DivergedError

    plant = Plant(BODY, no_disturbance, 1e-3, initial_state=[0.0] * 9 + [1e300] * 3)
    with pytest.raises(DivergedError, match="diverged at t = "):
        for _ in range(10):
            plant.step([BODY.hover_speed()] * 4)


def test_the_compiled_plant_refuses_what_it_cannot_step_instead_of_falling_back():
    """compiled=True is the offline loop's kernel or an error naming the parameter, never silently the float code."""
    with pytest.raises(ValueError, match="disturbance"):
        Plant(BODY, no_disturbance, 1e-3, compiled=True)
    with pytest.raises(ValueError, match="batch"):
        Plant(BODY, no_disturbance, 1e-3, batch=2, compiled=True)
    with pytest.raises(ValueError, match=r"rotor_limits\[0\]"):
        Plant(BODY, no_disturbance, 1e-3, rotor_limits=(10.0, 900.0), compiled=True)
    from quad_gpebo_control.params import default_config_path, load_scenario
    from quad_sim.offline.simulation import build_plant

    scenario = load_scenario(default_config_path())
    single, batch = build_plant(scenario), build_plant(scenario, batch=2)
    assert single.compiled and single._kernel is not None
    assert not batch.compiled and batch._kernel is None
    with pytest.raises(ValueError, match="disturbance"):
        single.disturbance = no_disturbance  # a run-time change to a plain callable is refused too
