"""Monte Carlo sweeps: seeded variants, batched == one at a time, divergence masking, executors, CLI."""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from quad_sim.cli import main
from quad_gpebo_control.errors import ConfigError
from quad_sim.offline.experiment import metrics_of, scenario_for
from quad_sim.offline.metrics import AXES
from quad_sim.montecarlo.report import compare_runs, summarise
from quad_gpebo_control.kernels import core
from quad_gpebo_control.kernels.program import family_table
from quad_sim.montecarlo.runner import Job, execute, measure, plan_jobs, run_batch, run_variant
from quad_sim.montecarlo.sampling import run_seed, sample_variant, sample_variants
from quad_sim.montecarlo.spec import sweep_from_dict
from quad_gpebo_control.params import DisturbanceParams, ProfileParams, default_config_path
from quad_sim.offline.simulation import simulate

CONFIG_DIR = default_config_path().parent

EVERYTHING = {
    "scenario": "paper.yaml", "runs": 4, "seed": 11, "duration": 0.3,
    "uncertainty": {"mass": 0.1, "inertia": 0.1, "k_t": 0.2, "k_c": 0.2, "c_t": 0.05, "c_m": 0.05},
    "measurement": {"position_noise": [0.0, 5e-4], "attitude_noise": [0.0, 1e-3], "position_quantum": 1e-4,
                    "attitude_quantum": 1e-4, "latency": [0, 1, 2]},
    "initial_offset": {"position": 0.2, "attitude": 0.05, "velocity": 0.1, "rate": 0.1},
    "disturbance": {"force_scale": [0.5, 1.5], "torque_scale": [0.5, 1.5], "profiles": ["scenario", "gusts"],
                    "families": {"gusts": {"force": {"pieces": ["sine 0 2 30"]},
                                           "torque": {"starts": [0.0, 0.1], "pieces": ["constant 0", "sine 0 1 20"]}}}},
}


def spec_of(doc=None, **changes):
    return sweep_from_dict({**(doc or EVERYTHING), **changes}, CONFIG_DIR)


def assert_same(batched: dict, alone: dict, rtol: float = 1e-12) -> None:
    assert batched["diverged"] == alone["diverged"]
    assert batched["reason"] == alone["reason"]
    np.testing.assert_equal(batched["t_diverged"], alone["t_diverged"])
    for metric in ("ISE", "IAE", "RMSE", "peak"):
        np.testing.assert_allclose([batched[metric][a] for a in AXES], [alone[metric][a] for a in AXES],
                                   rtol=rtol, atol=0.0, err_msg=metric)


# ---------------------------------------------------------------- seeds and variants

def test_run_i_is_its_seed_alone_and_ranges_do_not_reshuffle_each_other():
    spec = spec_of()
    variants = sample_variants(spec)
    assert len({v.seed for v in variants}) == len(variants)
    for i, v in enumerate(variants):
        assert v == sample_variant(spec, run_seed(spec.seed, i), i)
    wider = spec_of(uncertainty={"mass": 0.3})
    for a, b in zip(variants, sample_variants(wider), strict=True):
        assert a.position_noise == b.position_noise and a.offset == b.offset and a.latency == b.latency
        assert (b.mass - 2.0) == pytest.approx(3.0 * (a.mass - 2.0))
        assert b.inertia == (1.25, 1.25, 2.5)  # inertia no longer perturbed in `wider`
    assert [v.seed for v in sample_variants(spec_of(seed=12))] != [v.seed for v in variants]


def test_sampled_values_stay_in_their_ranges():
    spec = spec_of(runs=50)
    for v in sample_variants(spec):
        assert abs(v.mass / 2.0 - 1) <= 0.1 and abs(v.c_t / 1.105e-5 - 1) <= 0.05
        assert 0.0 <= v.position_noise <= 5e-4 and v.latency in (0, 1, 2)
        assert 0.5 <= v.force_scale <= 1.5 and v.profile in ("scenario", "gusts")
        assert all(abs(o) <= 0.2 for o in v.offset[:3])


# ---------------------------------------------------------------- batched == one at a time

@pytest.mark.parametrize("scheme", ["nftsm", "eso", "gpebo"])
def test_batched_runs_equal_one_at_a_time_runs(scheme):
    spec = spec_of()
    variants = sample_variants(spec)
    assert len({v.latency for v in variants}) > 1 and len({v.profile for v in variants}) > 1  # mixed batch
    (job,) = plan_jobs(spec, variants, [scheme])
    assert len(job.variants) == len(variants)
    batched = run_batch(job)
    assert len(batched) == len(job.variants)  # one result per run (zip alone would hide a short list)
    for v, r in zip(job.variants, batched, strict=True):
        assert r["seed"] == v.seed and r["scheme"] == scheme
        assert_same(r, run_variant(spec, v, scheme))
    # and the perturbations do something
    assert len({r["ISE"]["x"] for r in batched}) == len(batched)


def test_diverged_runs_are_frozen_counted_and_do_not_poison_the_batch():
    spec = spec_of(duration=0.2)
    good = sample_variants(spec)
    nan_model = dataclasses.replace(good[1], mass=math.nan)
    tilted = dataclasses.replace(good[2], offset=(0.0,) * 3 + (1.5,) + (0.0,) * 8)  # 86 deg roll
    far = dataclasses.replace(good[3], offset=(11.0,) + (0.0,) * 11)
    variants = (good[0], nan_model, tilted, far)
    batched = run_batch(Job("gpebo", spec, variants))
    assert [r["reason"] for r in batched] == ["", "non-finite state", "attitude limit", "position error limit"]
    assert [r["diverged"] for r in batched] == [False, True, True, True]
    assert batched[2]["t_diverged"] == pytest.approx(0.001)
    assert all(math.isnan(r["ISE"]["x"]) for r in batched[1:])
    for v, r in zip(variants, batched, strict=True):
        assert_same(r, run_variant(spec, v, "gpebo"))
    summary = summarise(batched)["gpebo"]
    assert summary["diverged"] == 3 and summary["reasons"]["attitude limit"] == 1
    assert summary["ISE"]["x"]["worst"] == batched[0]["ISE"]["x"]


def test_on_the_fly_metrics_equal_metrics_of_a_recorded_log():
    spec = sweep_from_dict({"scenario": "paper.yaml", "runs": 1, "duration": 5.5}, CONFIG_DIR)
    (v,) = sample_variants(spec)
    mine = run_variant(spec, v, "eso")
    log = simulate(scenario_for(spec.scenario, "eso"), 5.5)
    ref = metrics_of(log)
    for metric in ("ISE", "IAE", "RMSE", "peak"):
        for a in AXES:
            assert mine[metric][a] == pytest.approx(ref[metric][a], rel=1e-9), (metric, a)


def test_a_sweeps_smoothness_equals_the_smoothness_of_a_recorded_log():
    """``sweep --smoothness``: the kernel's rotor speeds give the experiment's figures (one definition)."""
    from quad_sim.montecarlo.runner import run_batch_smooth

    spec = sweep_from_dict({"scenario": "paper.yaml", "runs": 1, "duration": 5.5}, CONFIG_DIR)
    (mine,) = run_batch_smooth(Job("gpebo", spec, tuple(sample_variants(spec))))
    ref = metrics_of(simulate(scenario_for(spec.scenario, "gpebo"), 5.5), model=spec.scenario.plant.model)
    for group in ("U", "omega"):
        for stat, per in ref["smoothness"][group].items():
            for key, value in per.items():
                assert mine["smoothness"][group][stat][key] == pytest.approx(value, rel=1e-9), (group, stat, key)
    assert mine["smoothness"]["effort"] == pytest.approx(ref["smoothness"]["effort"], rel=1e-9)
    assert mine["smoothness"]["omega"]["mean_abs_step"]["w1"] > 0.0


# ---------------------------------------------------------------- measurement and disturbance blocks

def test_latency_noise_and_quantisation_of_the_pose():
    spec = spec_of(measurement={"latency": [0, 1, 2], "position_quantum": 0.5})
    variants = tuple(dataclasses.replace(sample_variants(spec)[0], latency=lag) for lag in (0, 1, 2))
    poses = np.array([[[float(k) + 0.2] * 6] * 3 for k in range(5)])  # (N, B, 6)
    batched = measure(Job("gpebo", spec, variants), poses)
    alone = [measure(Job("gpebo", spec, (v,), single=True), poses[:, i:i + 1]) for i, v in enumerate(variants)]
    for k in range(5):
        for i, lag in enumerate((0, 1, 2)):
            expected = float(max(k - lag, 0))  # k - lag + 0.2, rounded to 0.5 steps
            assert batched[k, i, 0] == expected and batched[k, i, 3] == max(k - lag, 0) + 0.2  # attitude: no quantum
            assert alone[i][k, 0, 0] == expected

    noisy = spec_of(measurement={"position_noise": 0.01, "attitude_noise": 0.0})
    (v,) = sample_variants(noisy)[:1]
    job = Job("gpebo", noisy, (v,), single=True)
    samples = measure(job, np.zeros((3000, 1, 6)))[:, 0]
    assert samples[:, :3].std() == pytest.approx(0.01, rel=0.05)
    assert not samples[:, 3:].any()
    again = measure(job, np.zeros((100, 1, 6)))[:, 0]
    assert again.tolist() == samples[:100].tolist()


def test_the_compiled_pose_noise_is_numpys_stream_draw_for_draw():
    """core.standard_normal_into draws what Generator.standard_normal draws, the ziggurat's tails included."""
    from quad_sim.montecarlo.sampling import noise_generator

    for seed in (0, 7, 2024):
        ours, numpys = np.empty((50_000, 6)), np.empty((50_000, 6))
        core.standard_normal_into(noise_generator(seed), ours)
        noise_generator(seed).standard_normal(out=numpys)
        assert ours.tobytes() == numpys.tobytes()
        assert np.abs(ours).max() > 3.7  # past the ziggurat's last layer (r = 3.654): its tail was drawn too


def test_family_disturbance_picks_each_runs_family_and_scale():
    def const(value):
        piece = ProfileParams(starts=(0.0,), pieces=(f"constant {value}",), gain=(1.0, 1.0, 1.0))
        return DisturbanceParams(force=piece, torque=piece)

    tab, n, gain = family_table([const(1.0), const(-2.0)])
    prof = np.empty((2, 1, 3, 2))
    core.profile_table(tab, n, 0.3, 1, 1, 2, prof)  # both families at t = 0.3 (step 1 of period 0.3)
    got = []
    for family, fs, ts in ((0, 1.0, 0.5), (1, 2.0, 0.5), (1, 3.0, 1.0)):
        got.append(np.array(core.scaled_values(gain, family, fs, ts, *prof[family, 0, 0])))
    np.testing.assert_array_equal([g[0] for g in got], [1.0, -4.0, -6.0])
    np.testing.assert_array_equal([g[5] for g in got], [0.5, -1.0, -2.0])


# ---------------------------------------------------------------- the sweep file

@pytest.mark.parametrize("change, key", [
    ({"uncertainty": {"mass": 1.5}}, "uncertainty.mass"),
    ({"uncertainty": {"masss": 0.1}}, "uncertainty.masss"),
    ({"measurement": {"latency": [0, -1]}}, r"measurement.latency\[1\]"),
    ({"measurement": {"position_noise": [0.2, 0.1]}}, "measurement.position_noise"),
    ({"disturbance": {"profiles": ["storm"]}}, r"disturbance.profiles\[0\]"),
    ({"disturbance": {"families": {"gusts": {"force": {"pieces": ["wobble 3"]}}}}},
     "disturbance.families.gusts.force.pieces"),
    ({"schemes": ["pid"]}, r"schemes\[0\]"),
    ({"runs": 0}, "runs"),
    ({"actuator": ["reversed"]}, r"actuator\[0\]"),
    ({"scenario": "missing.yaml"}, "scenario"),
    ({"extra": 1}, "extra"),
])
def test_a_bad_sweep_file_names_the_key(change, key):
    doc = {"scenario": "paper.yaml", **change}
    with pytest.raises(ConfigError, match=rf"parameter '{key}'"):
        sweep_from_dict(doc, CONFIG_DIR)


def test_the_shipped_sweep_file_is_valid():
    from quad_sim.montecarlo.spec import load_sweep

    spec = load_sweep(CONFIG_DIR / "sweep.yaml")
    assert spec.schemes == ("nftsm", "eso", "gpebo") and spec.runs >= 100
    assert spec.uncertainty.mass > 0 and "gusts" in spec.disturbance.profiles


def test_groups_of_equal_rate_and_actuator_share_batches():
    spec = spec_of(runs=12, control_rate=[500.0, 1000.0], actuator=["signed", "limited"], batch_size=2)
    variants = sample_variants(spec)
    jobs = plan_jobs(spec, variants, ["eso"])
    assert sum(len(j.variants) for j in jobs) == 12 and all(len(j.variants) <= 2 for j in jobs)
    for j in jobs:
        assert len({v.group for v in j.variants}) == 1
        sc = j.scenario
        rate, actuator = j.variants[0].group
        assert sc.plant.control_rate == sc.controller.control_rate == sc.observer.control_rate == rate
        assert sc.plant.actuator.mode == sc.controller.actuator.mode == actuator
    slow = next(j for j in jobs if j.variants[0].control_rate == 500.0)
    assert slow.steps == 150  # 0.3 s at 500 Hz


def test_several_workers_get_smaller_last_batches_and_every_run_once():
    spec = spec_of(runs=1000, batch_size=128)
    variants = sample_variants(spec)
    one = plan_jobs(spec, variants, ["gpebo"])
    assert [len(j.variants) for j in one] == [125] * 8  # one worker: the even split
    sizes = [len(j.variants) for j in plan_jobs(spec, variants, ["gpebo"], workers=2)]
    assert sizes[0] == 125 and sizes[-1] < 32 and sizes == sorted(sizes, reverse=True)
    assert all(s <= max(32, -(-(1000 - sum(sizes[:i])) // 4)) for i, s in enumerate(sizes))  # <= 1/(2 workers)
    planned = [v.index for j in plan_jobs(spec, variants, ["gpebo"], workers=2) for v in j.variants]
    assert sorted(planned) == list(range(1000))


# ---------------------------------------------------------------- executors

def _small_jobs():
    spec = spec_of(runs=3, duration=0.1)
    return plan_jobs(spec, sample_variants(spec), ["nftsm", "gpebo"])


def test_process_pool_gives_the_serial_results_and_reports_progress():
    jobs = _small_jobs()
    seen = []
    parallel = execute(jobs, executor="process", workers=2, progress=seen.append)
    assert sum(seen) == sum(j.run_steps for j in jobs)
    serial = execute(jobs, executor="serial")
    assert [len(a) for a in parallel] == [len(b) for b in serial] == [len(j.variants) for j in jobs]
    for a, b in zip(parallel, serial, strict=True):
        for ra, rb in zip(a, b, strict=True):
            assert compare_runs(ra, rb) == 0.0


def test_dask_cluster_on_loopback_gives_the_serial_results():
    distributed = pytest.importorskip("distributed")
    jobs = _small_jobs()[:1]
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        remote = execute(jobs, executor="dask", scheduler=cluster.scheduler_address)
    assert len(remote) == 1 and len(remote[0]) == len(jobs[0].variants)
    for ra, rb in zip(remote[0], run_batch(jobs[0]), strict=True):
        assert compare_runs(ra, rb) == 0.0


def test_bad_executor_settings_are_config_errors():
    with pytest.raises(ConfigError, match="'executor'"):
        execute([], executor="threads")
    with pytest.raises(ConfigError, match="'workers'"):
        execute([], workers=0)


# ---------------------------------------------------------------- command line

def _sweep_file(tmp_path: Path, **changes) -> Path:
    doc = {**EVERYTHING, "scenario": str(CONFIG_DIR / "paper.yaml"), "runs": 3, "duration": 0.2, **changes}
    path = tmp_path / "sweep.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


def test_sweep_command_writes_tables_csv_json_plots_and_reruns_a_run_alone(tmp_path, capsys):
    config = _sweep_file(tmp_path, schemes=["nftsm", "gpebo"])
    out = tmp_path / "out"
    assert main(["sweep", str(config), "--executor", "serial", "--no-progress", "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "CNFTSM+ARGPEBO (gpebo): 3 runs, 0 diverged" in text and "median" in text and "p95" in text
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert len(rows) == 6 and {"seed", "ISE_x", "IAE_z", "mass", "latency", "profile"} <= set(rows[0])
    payload = json.loads((out / "runs.json").read_text())
    assert payload["summary"]["nftsm"]["runs"] == 3 and len(payload["runs"]) == 6
    assert (out / "mc_box.png").stat().st_size > 1000 and (out / "mc_cdf.png").stat().st_size > 1000

    seed = int(rows[4]["seed"])  # gpebo, run 1
    assert main(["sweep", str(config), "--out", str(out), "--rerun", str(seed)]) == 0
    text = capsys.readouterr().out
    assert "(run index 1 of the sweep)" in text and text.count("identical") == 2
    assert f"{float(rows[4]['ISE_x']):14.8g}" in text
    assert main(["sweep", str(config), "--out", str(out), "--run-index", "1"]) == 0
    assert capsys.readouterr().out.count("identical") == 2


def test_sweep_command_with_smoothness_reports_and_writes_it(tmp_path, capsys):
    config = _sweep_file(tmp_path, schemes=["gpebo"], settle=0.05)
    out = tmp_path / "out"
    assert main(["sweep", str(config), "--executor", "serial", "--no-progress", "--out", str(out),
                 "--smoothness"]) == 0
    text = capsys.readouterr().out
    assert "|dU4|" in text and "dU4 %fl" in text and "effort" in text
    rows = list(csv.DictReader((out / "runs.csv").open()))
    assert {"smooth_U_mean_abs_step_U4", "smooth_omega_sign_flips_w1", "smooth_effort"} <= set(rows[0])
    payload = json.loads((out / "runs.json").read_text())
    assert payload["summary"]["gpebo"]["smoothness"]["smooth_U_mean_abs_step_U4"]["median"] > 0.0
    assert (out / "mc_smoothness.png").stat().st_size > 1000


def test_sweep_command_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"scenario": str(CONFIG_DIR / "paper.yaml"), "uncertainty": {"mass": -1}}))
    assert main(["sweep", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: parameter 'uncertainty.mass'")
    assert main(["sweep", str(_sweep_file(tmp_path)), "--run-index", "3"]) == 2
    assert "run_index" in capsys.readouterr().err
