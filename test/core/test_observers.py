"""Observers against analytic cases: a channel with a constant disturbance.

Every channel has the form x1' = x2, x2' = A x2 + b + eta. The truth is
integrated with 100 RK4 substeps per sample and the input b held over each
sample, as the plant does.
"""

import math

import numpy as np
import pytest

from quad_gpebo_control.observers import OBSERVER_KINDS, Eso, FiniteDifference, Gpebo
from quad_gpebo_control.params import EsoParams, GpeboParams

A, ETA, H = -0.0175, 3.0, 1e-3


def exciting_input(t):
    return 2.0 * math.sin(3.0 * t)


def channel_run(observer, steps, x1=0.5, x2=-0.4, sub=100):
    """Feed the same scalar channel to all six channels; yield (k, x2 true, estimate)."""
    est = observer.reset([x1] * 6)
    yield 0, x2, est
    hh = H / sub
    for k in range(1, steps):
        b = exciting_input((k - 1) * H)

        def f(p, v, b=b):
            return v, A * v + b + ETA

        for _ in range(sub):
            k1 = f(x1, x2)
            k2 = f(x1 + hh / 2 * k1[0], x2 + hh / 2 * k1[1])
            k3 = f(x1 + hh / 2 * k2[0], x2 + hh / 2 * k2[1])
            k4 = f(x1 + hh * k3[0], x2 + hh * k3[1])
            x1 += hh / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
            x2 += hh / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        yield k, x2, observer.update([x1] * 6, [b] * 6, [b] * 6)


def test_gpebo_equals_the_true_eta_after_the_finite_time():
    obs = Gpebo([A] * 6, GpeboParams(), H)
    errors = {k: (est.disturbance[0] - ETA, est.velocity[0] - x2) for k, x2, est in channel_run(obs, 1500)}
    late = [errors[k] for k in range(1000, 1500)]
    # exact up to the sampling of x1 (first-order hold): 1e-6 relative
    assert max(abs(d) for d, _ in late) < 1e-6 * ETA
    assert max(abs(v) for _, v in late) < 1e-6
    assert abs(errors[5][0]) > 1.0  # before the finite time: far off


def test_nu_crosses_one_minus_rho_when_the_excitation_integral_predicts():
    p = GpeboParams()
    obs = Gpebo([A] * 6, p, H)
    integral, predicted, crossed = 0.0, None, None
    for k, _, _ in channel_run(obs, 200):
        if k == 0:
            continue
        integral += obs.delta_det[0] ** 2 * H  # int_0^t Delta^2, Delta held over each step
        if predicted is None and integral >= -math.log(1 - p.rho) / p.gamma[0]:
            predicted = k
        if crossed is None and obs.nu[0] < 1 - p.rho:
            crossed = k
    assert predicted is not None and crossed == predicted


def test_eso_error_converges_for_a_constant_disturbance():
    obs = Eso([A] * 6, EsoParams(bandwidth=(50.0,) * 6), H)
    errors = [(est.disturbance[0] - ETA, est.velocity[0] - x2) for _, x2, est in channel_run(obs, 2000)]
    assert abs(errors[0][0]) == ETA  # starts at zero
    assert max(abs(d) for d, _ in errors[1500:]) < 1e-4
    assert max(abs(v) for _, v in errors[1500:]) < 1e-5


def test_finite_difference_gives_the_mean_velocity_and_no_disturbance():
    obs = FiniteDifference([A] * 6, None, H)
    obs.reset([0.0] * 6)
    est = obs.update([0.002] * 6, [0.0] * 6, [0.0] * 6)
    assert est.velocity == pytest.approx([2.0] * 6) and est.disturbance == [0.0] * 6


@pytest.mark.parametrize("kind", sorted(OBSERVER_KINDS))
def test_every_observer_keeps_the_contract(kind):
    """Six channels in, six velocities and six disturbances out; batches of (B,) arrays work too."""
    params = {"gpebo": GpeboParams(), "eso": EsoParams(), "none": None}[kind]
    single = OBSERVER_KINDS[kind]([A] * 6, params, H)
    batch = OBSERVER_KINDS[kind]([A] * 6, params, H)
    ys = [[0.01 * k * (i + 1) for i in range(6)] for k in range(30)]
    b = [0.5] * 6
    est1 = single.reset(ys[0])
    estb = batch.reset([np.full(3, v) for v in ys[0]])
    for y in ys[1:]:
        est1 = single.update(y, b, b)
        estb = batch.update([np.full(3, v) for v in y], [np.full(3, v) for v in b], [np.full(3, v) for v in b])
    assert len(est1.velocity) == 6 and len(est1.disturbance) == 6
    assert all(np.isfinite(est1.velocity)) and all(np.isfinite(est1.disturbance))
    for i in range(6):
        assert np.allclose(estb.velocity[i], est1.velocity[i], rtol=1e-13, atol=1e-13)
        assert np.allclose(estb.disturbance[i], est1.disturbance[i], rtol=1e-13, atol=1e-13)
