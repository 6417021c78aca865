"""The compiled closed loop against the pure-Python classes, and batches against single runs (bit for bit)."""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from quad_sim.offline.experiment import scenario_for
from quad_gpebo_control.kernels.core import REC_FIELDS
from quad_gpebo_control.params import default_config_path, load_scenario
from quad_sim.offline.simulation import simulate

sys.path.insert(0, str(Path(__file__).parents[1] / "helpers"))
from reference_loop import reference_run  # noqa: E402

SCENARIO = load_scenario(default_config_path())


def kernel_run(scenario, duration: float, **kwargs) -> np.ndarray:
    log = simulate(scenario, duration, **kwargs)
    return np.concatenate([getattr(log, k) for k, _ in REC_FIELDS], axis=2)  # (N, B, 56)


def with_trajectory(scenario, kind: str):
    traj = dataclasses.replace(scenario.controller.trajectory, kind=kind, step_time=0.1)
    return dataclasses.replace(scenario, controller=dataclasses.replace(scenario.controller, trajectory=traj))


def with_actuator(scenario, mode: str):
    rep = dataclasses.replace
    return rep(scenario, plant=rep(scenario.plant, actuator=rep(scenario.plant.actuator, mode=mode)),
               controller=rep(scenario.controller, actuator=rep(scenario.controller.actuator, mode=mode)))


def restarting(scenario):
    g = dataclasses.replace(scenario.observer.gpebo, restart_period=0.1, handover=0.03)
    return dataclasses.replace(scenario, observer=dataclasses.replace(scenario.observer, gpebo=g))


def substeps(scenario):
    g = dataclasses.replace(scenario.observer.gpebo, substeps=2)
    plant = dataclasses.replace(scenario.plant, integration_substeps=2)
    return dataclasses.replace(scenario, plant=plant, observer=dataclasses.replace(scenario.observer, gpebo=g))


CASES = {
    "gpebo": scenario_for(SCENARIO, "gpebo"),
    "eso": scenario_for(SCENARIO, "eso"),
    "nftsm": scenario_for(SCENARIO, "nftsm"),
    "gpebo-restarting": restarting(scenario_for(SCENARIO, "gpebo")),
    "gpebo-substeps": substeps(scenario_for(SCENARIO, "gpebo")),
    "limited": with_actuator(scenario_for(SCENARIO, "gpebo"), "limited"),
    "hover": with_trajectory(scenario_for(SCENARIO, "eso"), "hover"),
    "step": with_trajectory(scenario_for(SCENARIO, "nftsm"), "step"),
    "figure_eight": with_trajectory(scenario_for(SCENARIO, "gpebo"), "figure_eight"),
}


@pytest.mark.parametrize("case", sorted(CASES))
def test_kernel_equals_the_python_classes_bit_for_bit(case):
    """Every observer kind (incl. the restarting wrapper), actuator mode and trajectory kind."""
    scenario = CASES[case]
    duration = 0.35 if case != "limited" else 0.2
    if case == "gpebo-restarting":
        duration = 0.4  # three restarts, two hand-overs
    mine = kernel_run(scenario, duration, roundtrip=False)[:, 0]
    ref = reference_run(scenario, duration)
    assert np.isfinite(ref).all()
    np.testing.assert_array_equal(mine, ref)


@pytest.mark.parametrize("case", ["gpebo", "eso", "nftsm"])
def test_kernel_with_the_nodes_conversions_equals_the_python_classes_and_conversions(case):
    """The default offline loop reads pose and estimate as the nodes do (ros/codec.py), bit for bit."""
    scenario = CASES[case]
    np.testing.assert_array_equal(kernel_run(scenario, 0.3)[:, 0], reference_run(scenario, 0.3, nodes=True))


def test_the_restarting_case_does_restart_and_hand_over():
    """The restart test above exercises the hand-over: its estimate differs from the plain GPEBO's."""
    plain = kernel_run(CASES["gpebo"], 0.4, roundtrip=False)[:, 0, 18:30]
    restarted = kernel_run(CASES["gpebo-restarting"], 0.4, roundtrip=False)[:, 0, 18:30]
    assert np.array_equal(plain[:100], restarted[:100])  # before the first restart
    assert not np.array_equal(plain[150:], restarted[150:])


@pytest.mark.parametrize("parallel", [False, True])
def test_run_i_of_a_batch_is_the_single_run_bit_for_bit(parallel):
    one = kernel_run(CASES["gpebo"], 0.5)
    batch = kernel_run(CASES["gpebo"], 0.5, batch=3, parallel=parallel)
    assert one.shape[1] == 1 and batch.shape[1] == 3
    for i in range(3):
        np.testing.assert_array_equal(batch[:, i], one[:, 0])
    np.testing.assert_array_equal(kernel_run(CASES["gpebo"], 0.5, batch=1), one)  # a batch of one


def test_quaternion_round_trip_moves_the_measurement_only_in_the_last_bits():
    plain = kernel_run(CASES["eso"], 0.3, roundtrip=False)[:, 0]
    seen = kernel_run(CASES["eso"], 0.3)[:, 0]
    assert not np.array_equal(plain, seen)
    np.testing.assert_allclose(seen, plain, rtol=1e-6, atol=1e-9)


def test_the_plant_nodes_compiled_step_equals_the_float_code():
    from quad_sim.offline.simulation import build_plant
    from quad_sim.plant import Plant

    compiled = build_plant(SCENARIO)
    assert compiled._kernel is not None
    p = SCENARIO.plant
    floats = Plant(compiled.body, compiled.disturbance, 1.0 / p.control_rate, p.integration_substeps, p.initial_state,
                   compiled=False)
    rng = np.random.default_rng(3)
    for _ in range(12_000):  # through the disturbance switches at 10 s
        omega = list(400.0 + 50.0 * rng.standard_normal(4))
        assert compiled.step(omega) == floats.step(omega)
        assert compiled.lumped_disturbance() == floats.lumped_disturbance()


def test_compiled_controller_keeps_the_guards_of_the_python_law():
    """Huge measured attitude (filter started there): finite speeds, and the Python law's numbers."""
    from quad_gpebo_control.control.cnftsm import Cnftsm
    from quad_gpebo_control.kernels.stages import CompiledController
    from quad_gpebo_control.observers import Estimate
    from quad_gpebo_control.model import RigidBody

    body = RigidBody.from_params(SCENARIO.controller.model)
    assert SCENARIO.controller.command_filter.start == "attitude"
    for y in ([0.0, 0.0, 0.0, 0.0, 5.562062559264004e+298, 0.0], [1e300, -1e300, 3.0, 1e200, -2.0, 1e250]):
        est = Estimate([0.0] * 6, [0.0] * 6)
        mine = CompiledController(SCENARIO.controller, body).update(0.0, y, est)
        ref = Cnftsm(SCENARIO.controller, body).update(0.0, y, est)
        assert all(np.isfinite(mine.omega))
        assert mine.omega == ref.omega and mine.u == ref.u and mine.surface == ref.surface


def test_the_kernels_math_calls_give_pythons_values_bit_for_bit():
    """pow, atan2 and asin are bound to glibc's bare implementations (kernels/libm.py): the values of ``**`` and
    ``math.atan2`` here, including underflow, zeros, NaN and the edges of the kernels' domain (asin: the
    closed-loop comparisons above)."""
    import math

    from numba import njit

    from quad_gpebo_control import numerics
    from quad_gpebo_control.kernels import core, libm

    odd_power = njit(error_model="numpy")(lambda v, r: numerics.odd_power(v, r))  # the kernels' compiled float path
    even_power = njit(error_model="numpy")(lambda v, r: numerics.even_power(v, r))
    if sys.platform.startswith("linux"):
        assert set(libm.BOUND) == {"pow", "atan2", "asin"}
    rng = np.random.default_rng(7)
    values = np.concatenate([rng.standard_normal(2000) * 10.0 ** rng.integers(-12, 7, 2000),
                             [0.0, -0.0, 5e-324, -5e-324, 1e-310, 1e-160, 1e6, -1e6, math.nan, 1.0, -1.0]])
    for r in (7 / 5, 2 / 5, 15 / 13, 11 / 13, 9 / 5, 4 / 5, 5 / 3, 1 / 3):
        for v in values:
            got, want = odd_power(v, r), (math.copysign(abs(v) ** r, v) if v else 0.0)
            assert got == want or (math.isnan(got) and math.isnan(want)), (v, r)
            got, want = even_power(v, r), abs(v) ** r
            assert got == want or (math.isnan(got) and math.isnan(want)), (v, r)
    rt = np.empty(3)
    for phi, theta, psi in zip(values[:300] % 3.0, values[300:600] % 1.5, values[600:900] % 6.0):
        core.quaternion_round_trip(phi, theta, psi, rt)  # three atan2 and a sqrt, against the codec's float code
        cr, sr, cp, sp = math.cos(0.5 * phi), math.sin(0.5 * phi), math.cos(0.5 * theta), math.sin(0.5 * theta)
        cy, sy = math.cos(0.5 * psi), math.sin(0.5 * psi)
        x, y = sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy
        z, w = cr * cp * sy - sr * sp * cy, cr * cp * cy + sr * sp * sy
        n2 = x * x + y * y + z * z + w * w
        if abs(n2 - 1.0) > 1e-12:
            n = math.sqrt(n2)
            x, y, z, w = x / n, y / n, z / n, w / n
        r32, r33 = 2.0 * (w * x + y * z), 1.0 - 2.0 * (x * x + y * y)
        want = (math.atan2(r32, r33), math.atan2(-2.0 * (x * z - w * y), math.sqrt(r32 * r32 + r33 * r33)),
                math.atan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))
        assert tuple(rt) == want


def test_warming_the_node_stages_changes_nothing_they_compute():
    """``warm()`` (the nodes call it at start-up) steps a copy: a warmed stage, controller and plant give a cold
    one's numbers bit for bit."""
    from quad_gpebo_control.kernels.stages import CompiledController, ObserverStage
    from quad_gpebo_control.model import RigidBody
    from quad_gpebo_control.observers import make_observer
    from quad_sim.offline.simulation import build_plant

    def parts(warm: bool):
        nominal = RigidBody.from_params(SCENARIO.observer.model)
        stage = ObserverStage(make_observer(SCENARIO.observer, nominal.drag), nominal, "modelled")
        law = CompiledController(SCENARIO.controller, RigidBody.from_params(SCENARIO.controller.model))
        plant = build_plant(SCENARIO)
        if warm:
            stage.warm(), law.warm(), plant.warm()
        return stage, law, plant

    runs = []
    for warm in (False, True):
        stage, law, plant = parts(warm)
        omega, out = None, []
        for k in range(50):
            y = plant.pose()
            est = stage.step(y, omega)
            omega = law.update(k * plant.period, y, est).omega
            out.append((est, omega, plant.step(omega), stage.adaptation_rates().tolist()))
        runs.append(out)
    assert runs[0] == runs[1]
