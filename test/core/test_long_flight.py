"""Long flights: without restarts the ARGPEBO stops adapting; RestartingGpebo keeps it alive.

The open-loop test flies one position channel ``x1' = x2, x2' = A x2 + b +
eta`` (``A = -k_t/m``) for 10 minutes at 200 Hz, with a known input ``b`` and
a disturbance ``eta`` that changes every 30 s, integrated exactly for the
input the observer assumes (``b`` linear, ``eta`` constant over each sample).
The closed-loop, 1 kHz version of the same demonstration is
``scripts/long_flight.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from quad_sim.offline.metrics import convergence_time
from quad_gpebo_control.numerics import foh_discretise
from quad_gpebo_control.observers import Gpebo, RestartingGpebo, make_observer
from quad_gpebo_control.observers.restarting import smootherstep
from quad_gpebo_control.params import GpeboParams, default_config_path, load_scenario

SCENARIO = load_scenario(default_config_path())
A = -SCENARIO.plant.model.k_t / SCENARIO.plant.model.mass  # -0.0175 1/s
RATE, DURATION, EVERY = 200.0, 600.0, 30.0
H = 1.0 / RATE
LEVELS = (3.0, -1.0, 2.0, -3.0, 1.0, 0.0)
CHANGES = np.arange(EVERY / 2, DURATION, EVERY)  # 15, 45, ..., 585 s: never on a restart time
TOLERANCE = 0.05  # m/s^2


def eta_at(k: int) -> float:
    """Piecewise constant, changes at 15 s + 30 s j (right-continuous at the samples)."""
    j = int(np.searchsorted(CHANGES, k * H + 1e-9, side="right"))
    return 0.0 if j == 0 else LEVELS[(j - 1) % len(LEVELS)]


def truth():
    """Exact samples of x1, x2 for b = 2 sin(0.5 t) - eta (b linear and eta held over each step)."""
    n = int(DURATION * RATE)
    phi, g0, g1 = foh_discretise(np.array([[0.0, 1.0], [0.0, A]]), np.array([[0.0, 0.0], [1.0, 1.0]]), H)
    x = np.zeros(2)
    x1, x2, eta, b0, b1 = (np.empty(n) for _ in range(5))
    for k in range(n):
        e = eta_at(k)
        x1[k], x2[k], eta[k] = x[0], x[1], e
        b0[k], b1[k] = 2.0 * math.sin(0.5 * k * H) - e, 2.0 * math.sin(0.5 * (k + 1) * H) - e
        x = phi @ x + g0 @ (b0[k], e) + g1 @ (b1[k], e)
    return x1, x2, eta, b0, b1


@pytest.fixture(scope="module")
def flights():
    """The ten-minute channel, observed without and with restarts: disturbance estimate error per sample."""
    x1, x2, eta, b0, b1 = truth()
    out = {}
    for name, params in (("plain", GpeboParams()), ("restarting", GpeboParams(restart_period=60.0, handover=1.0))):
        obs = RestartingGpebo([A] * 6, params, H) if params.restart_period else Gpebo([A] * 6, params, H)
        est = obs.reset([x1[0]] * 6)
        d, v = np.empty(len(x1)), np.empty(len(x1))
        d[0], v[0] = est.disturbance[0], est.velocity[0]
        for k in range(1, len(x1)):
            est = obs.update([x1[k]] * 6, [b0[k - 1]] * 6, [b1[k - 1]] * 6)
            d[k], v[k] = est.disturbance[0], est.velocity[0]
        out[name] = dict(eta_error=d - eta, velocity_error=v - x2, observer=obs)
    out["t"] = np.arange(len(x1)) * H
    return out


def settling(flights, name):
    return np.array(convergence_time(flights["t"], flights[name]["eta_error"], CHANGES, TOLERANCE, EVERY - H))


def test_without_restarts_the_estimate_stops_following_changes(flights):
    s = settling(flights, "plain")
    minute1, minute10 = s[CHANGES < 120.0], s[CHANGES >= 540.0]
    assert np.all(minute1 < 1.0)  # fast at first: Y / Delta, through the DREM filters
    assert np.all(np.isnan(minute10))  # not settled within the 30 s to the next change
    # the cause: gamma Delta^2 has decayed like e^{4 A t}
    plain = flights["plain"]["observer"]
    assert plain.gamma[0] * plain.delta_det[0] ** 2 < 1e-3


def test_with_restarts_minute_ten_settles_as_fast_as_minute_one(flights):
    s = settling(flights, "restarting")
    assert not np.any(np.isnan(s))
    minute1, minute10 = s[CHANGES < 120.0], s[CHANGES >= 540.0]
    assert np.all(minute1 < 1.0)
    assert minute10.max() <= 1.2 * minute1.max()
    restarting = flights["restarting"]["observer"]
    assert restarting.restarts == 9  # at 60, 120, ..., 540 s
    assert min(restarting.slots[restarting.serving].gamma) * restarting.delta_det[0] ** 2 > 1e6  # still adapting
    # and the velocity estimate is exact between changes, as at take-off
    t, ev = flights["t"], flights["restarting"]["velocity_error"]
    late = np.zeros(len(t), bool)
    for tc in CHANGES:
        late |= (t > tc + 5.0) & (t < tc + EVERY - 1.0)
    assert np.abs(ev[late]).max() < 1e-3


def test_hand_overs_do_not_make_the_estimate_jump(flights):
    """Per-sample changes of the estimate in hand-over windows are no larger than between them."""
    t, e = flights["t"], flights["restarting"]["eta_error"]
    step = np.abs(np.diff(e))
    t = t[1:]
    near_change = np.zeros(len(t), bool)
    for tc in CHANGES:
        near_change |= (t >= tc) & (t < tc + EVERY / 2)
    handover = np.zeros(len(t), bool)
    for tr in np.arange(60.0, DURATION, 60.0):
        handover |= (t >= tr) & (t < tr + 1.2)
    quiet = ~near_change & ~handover
    assert step[handover & ~near_change].max() <= max(step[quiet].max(), 1e-9) * 10
    assert step[handover & ~near_change].max() < 1e-6


# ---------------------------------------------------------------- the wrapper itself

def test_make_observer_restarts_only_when_asked():
    assert type(make_observer(SCENARIO.observer, [A] * 6)) is Gpebo  # the paper scenario: unchanged
    on = dataclasses.replace(SCENARIO.observer, gpebo=dataclasses.replace(SCENARIO.observer.gpebo,
                                                                          restart_period=60.0))
    assert type(make_observer(on, [A] * 6)) is RestartingGpebo


def test_smootherstep():
    s = np.linspace(0.0, 1.0, 1001)
    w = np.array([smootherstep(v) for v in s])
    assert w[0] == 0.0 and w[-1] == 1.0 and np.all(np.diff(w) >= 0)
    assert np.abs(np.diff(w)).max() <= 1.875 / 1000 + 1e-12  # max slope 15/8
    assert smootherstep(-1.0) == 0.0 and smootherstep(2.0) == 1.0


def test_a_soft_hand_over_spreads_the_switch_from_a_wrong_to_a_right_estimate():
    """The serving instance is made useless (gamma ~ 0: it never adapts, eta_hat = 0); the fresh one is right.

    A constant eta = 3 at 1 kHz, restart at 0.6 s. With handover = 0 the output jumps by ~3 in one
    sample; with handover = 0.5 s no sample moves it by more than 15/8 * 3 / 500 (smootherstep).
    """
    h, eta, n = 1e-3, 3.0, 1200
    phi, g0, g1 = foh_discretise(np.array([[0.0, 1.0], [0.0, A]]), np.array([[0.0, 0.0], [1.0, 1.0]]), h)
    x, x1, bs = np.zeros(2), [], []
    for k in range(n):
        b0, b1 = 2.0 * math.sin(3.0 * k * h), 2.0 * math.sin(3.0 * (k + 1) * h)
        x1.append(x[0])
        bs.append((b0, b1))
        x = phi @ x + g0 @ (b0, eta) + g1 @ (b1, eta)
    steps = {}
    for handover in (0.0, 0.5):
        obs = RestartingGpebo([A] * 6, GpeboParams(restart_period=0.6, handover=handover), h)
        series = [obs.reset([x1[0]] * 6).disturbance[0]]
        obs.slots[0].set_gains([1e-300] * 6, obs.rho)  # the serving instance never adapts
        for k in range(1, n):
            series.append(obs.update([x1[k]] * 6, [bs[k - 1][0]] * 6, [bs[k - 1][1]] * 6).disturbance[0])
        assert abs(series[599]) < 1e-9 and series[-1] == pytest.approx(eta, rel=1e-6)
        steps[handover] = np.abs(np.diff(series)).max()
    assert steps[0.0] > 0.9 * eta
    assert steps[0.5] <= 1.875 * eta / 500 * 1.01


def test_restarting_gpebo_keeps_the_contract_for_batches():
    """Floats and (B,) arrays agree through restarts and hand-overs (schedule shared by the batch)."""
    params = GpeboParams(restart_period=0.05, handover=0.02)
    single, batch = RestartingGpebo([A] * 6, params, 1e-3), RestartingGpebo([A] * 6, params, 1e-3)
    ys = [[0.01 * k * (i + 1) + 0.001 * k * k for i in range(6)] for k in range(200)]
    b = [0.5] * 6
    est1 = single.reset(ys[0])
    estb = batch.reset([np.full(3, v) for v in ys[0]])
    phases = set()
    for y in ys[1:]:
        est1 = single.update(y, b, b)
        estb = batch.update([np.full(3, v) for v in y], [np.full(3, v) for v in b], [np.full(3, v) for v in b])
        phases.add(single.phase)
        for i in range(6):
            assert np.allclose(estb.velocity[i], est1.velocity[i], rtol=1e-12, atol=1e-12)
            assert np.allclose(estb.disturbance[i], est1.disturbance[i], rtol=1e-12, atol=1e-12)
    assert phases == {"serving", "converging", "blending"} and single.restarts == 3
