"""One rule for every observer (quad-gpebo tune) and the batch benchmark."""

from __future__ import annotations

import math
import types

import pytest

from quad_gpebo_control.errors import ConfigError
from quad_sim.offline.metrics import AXES
from quad_sim.montecarlo.bench import batch_bench
from quad_sim.montecarlo.tune import (command_noise, format_tune, plan_tune, run_tune_jobs, select,
                                                with_eso_bandwidth, with_gpebo_scale)
from quad_gpebo_control.params import default_config_path, load_scenario

import numpy as np


def row(scheme, value, noise, ise, diverged=False):
    per_axis = {a: ise / 3 for a in AXES}
    metrics = {m: dict(per_axis) for m in ("ISE", "IAE", "RMSE", "peak")}
    return {"scheme": scheme, "parameter": "" if scheme == "nftsm" else "w_o", "value": value, "lambda": None,
            "command_noise": math.inf if diverged else noise, "diverged": diverged, "reason": "",
            "noisy": metrics, "clean": metrics}


ROWS = [row("nftsm", None, 900.0, 30.0),
        row("eso", 50.0, 50.0, 9.0), row("eso", 100.0, 90.0, 6.0), row("eso", 200.0, 300.0, 1.0),
        row("eso", 500.0, 0.0, 0.5, diverged=True),
        row("gpebo", 0.5, 40.0, 8.0), row("gpebo", 1.0, 100.0, 5.0), row("gpebo", 2.0, 250.0, 2.0)]


def test_the_rule_picks_the_least_ise_within_one_bound_for_every_observer():
    choice = select(ROWS)
    assert choice["bound"] == 100.0  # the paper's ARGPEBO (scale 1)
    assert choice["chosen"]["eso"]["value"] == 100.0  # 200 is beyond the bound, 500 diverged
    assert choice["chosen"]["gpebo"]["value"] == 1.0
    loose = select(ROWS, bound=1000.0)
    assert loose["chosen"]["eso"]["value"] == 200.0 and loose["chosen"]["gpebo"]["value"] == 2.0
    tight = select(ROWS, bound=45.0)
    assert tight["chosen"]["eso"] is None and tight["chosen"]["gpebo"]["value"] == 0.5
    text = format_tune(ROWS, choice)
    assert "CNFTSM+ESO: w_o = 100 rad/s" in text
    # chosen: NFTSM ISE 30 > ESO 6 > ARGPEBO 5 on every axis (10 > 2 > 1.67 each): the ranking survives
    for metric in ("ISE", "IAE"):
        assert (f"paper's ranking NFTSM > CNFTSM+ESO > CNFTSM+ARGPEBO ({metric}) survives: "
                "x holds, y holds, z holds;") in text, text
    # loose bound: ESO 200 (ISE 1) beats ARGPEBO 2 (ISE 2) on every axis: the ranking does not survive
    loose_text = format_tune(ROWS, loose)
    for metric in ("ISE", "IAE"):
        assert (f"paper's ranking NFTSM > CNFTSM+ESO > CNFTSM+ARGPEBO ({metric}) does not survive: "
                "x fails, y fails, z fails;") in loose_text, loose_text
    # ARGPEBO better than ESO on x only: the ranking partly survives
    partly = [dict(r) for r in ROWS]
    for r in partly:
        if r["scheme"] == "gpebo" and r["value"] == 1.0:
            worse = {"x": 1.0, "y": 3.0, "z": 3.0}  # ESO 100 has 2.0 per axis
            r["noisy"] = r["clean"] = {m: dict(worse) for m in ("ISE", "IAE", "RMSE", "peak")}
    partly_text = format_tune(partly, select(partly))
    assert ("paper's ranking NFTSM > CNFTSM+ESO > CNFTSM+ARGPEBO (ISE) partly survives: "
            "x holds, y fails, z fails;") in partly_text, partly_text


def test_the_default_bound_needs_the_papers_gpebo():
    with pytest.raises(ConfigError, match="lambda_scales"):
        select([r for r in ROWS if r["value"] != 1.0])


def test_bandwidth_settings_change_only_what_they_say():
    sc = load_scenario(default_config_path())
    eso = with_eso_bandwidth(sc, 70.0).observer
    assert eso.eso.bandwidth == (70.0,) * 6 and eso.gpebo == sc.observer.gpebo
    g = with_gpebo_scale(sc, 0.5).observer.gpebo
    p = sc.observer.gpebo
    assert g.lam == p.lam / 2 and g.b1 == tuple(v / 2 for v in p.b1) and g.a2 == tuple(v / 2 for v in p.a2)
    assert g.gamma == p.gamma and g.rho == p.rho


def test_command_noise_is_the_rms_difference_after_settling():
    clean = np.zeros((2000, 4))
    noisy = clean.copy()
    noisy[1000:] = 3.0
    noisy[:1000] = 100.0  # before settle: ignored
    assert command_noise(clean, noisy, rate=1000.0, settle=1.0) == pytest.approx(3.0)


def test_a_tiny_tune_runs_end_to_end():
    sc = load_scenario(default_config_path())
    plan = plan_tune(sc, eso_bandwidths=[100.0], lambda_scales=[1.0], duration=0.3, settle=0.1)
    assert len(plan.jobs) == 6 and plan.run_steps == 6 * 300
    rows = run_tune_jobs(plan, executor="serial")
    assert [r["scheme"] for r in rows] == ["nftsm", "eso", "gpebo"]
    for r in rows:
        assert r["command_noise"] > 0.0 and not r["diverged"]
        assert r["noisy"]["ISE"]["x"] != r["clean"]["ISE"]["x"]
    nftsm = rows[0]["command_noise"]
    assert nftsm > rows[1]["command_noise"]  # finite differences pass the most noise
    assert "The paper's table under the rule" in format_tune(rows, select(rows))


def test_batch_bench_measures_one_run_and_both_batch_paths(monkeypatch):
    """The bench times one run alone and one batch of B serially and over threads: a clock advanced only by them."""
    from quad_sim.montecarlo import bench

    now = [0.0]
    calls = []

    def timed(fn, name, cost):
        def run(*args, **kwargs):
            out = fn(*args, **kwargs)
            job = args[0] if name == "simulate_job" else None
            calls.append((name, len(job.variants) if job is not None else 1, kwargs.get("parallel", False)))
            now[0] += cost(calls[-1])  # the time this call "took"
            return out
        return run

    clock = types.SimpleNamespace(perf_counter=lambda: now[0], process_time=lambda: now[0])
    monkeypatch.setattr(bench, "time", clock)
    monkeypatch.setattr(bench, "run_variant", timed(bench.run_variant, "run_variant", lambda c: 0.5))
    monkeypatch.setattr(bench, "simulate_job", timed(bench.simulate_job, "simulate_job",
                                                     lambda c: 2.0 if not c[2] else 1.0))
    r = batch_bench(load_scenario(default_config_path()), batch=16, seconds=0.05)
    assert r["steps"] == 50 and r["batch"] == 16
    timed_calls = [c for c in calls if c[0] == "run_variant" or c[1] == 16]
    assert timed_calls == [("run_variant", 1, False), ("run_variant", 1, False), ("simulate_job", 16, False),
                           ("simulate_job", 16, True)]
    assert r["single"] == 50 / 0.5 and r["serial"] == 50 * 16 / 2.0 and r["threads"] == 50 * 16 / 1.0
    assert r["serial_cpu_us"] == 2.0 / (50 * 16) * 1e6
