"""Monte Carlo throughput of the compiled kernel: one run alone, a batch, a batch over threads.

:func:`print_batch_bench` (called by ``quad-gpebo bench``) times the sweep's
own code path (perturbed plant, pose noise, on-the-fly metrics and divergence
checks) on ``seconds`` of simulated time: one run alone (a batch of one), B
runs in one kernel call one after the other, and B runs spread over numba's
threads (``prange``), in the same process one after the other, times the
set-up a worker pays once (memoised per process: every run of a sweep keeps
the nominal observer), and extrapolates the wall time of 1,000 and 10,000 runs of the scenario's
duration on two cores. Every run of a batch is the run alone, bit for bit, so
batching only saves Python overhead between kernel calls.
"""

from __future__ import annotations

import time

from quad_gpebo_control.params import Scenario
from quad_gpebo_control.kernels.program import observer_arrays
from .runner import Job, build_batch, run_variant, simulate_job
from .sampling import sample_variants
from .spec import InitialOffset, Measurement, SweepSpec, Uncertainty

__all__ = ["batch_bench", "print_batch_bench"]


def _bench_spec(scenario: Scenario, runs: int, seconds: float, scheme: str) -> SweepSpec:
    return SweepSpec(scenario=scenario, scenario_path=scenario.source, runs=runs, seed=0, duration=seconds,
                     schemes=(scheme,), batch_size=runs,
                     uncertainty=Uncertainty(mass=0.1, inertia=0.1, k_t=0.2, k_c=0.2, c_t=0.05, c_m=0.05),
                     measurement=Measurement(position_noise=(0.0, 5e-4), attitude_noise=(0.0, 1e-3)),
                     initial_offset=InitialOffset(position=0.1, attitude=0.02))


def batch_bench(scenario: Scenario, *, scheme: str = "gpebo", batch: int = 64, seconds: float = 5.0) -> dict:
    """Run-steps per second of one run, of ``batch`` runs serially and over threads, measured back to back."""
    spec = _bench_spec(scenario, batch, seconds, scheme)
    variants = sample_variants(spec)
    steps = int(round(seconds * scenario.plant.control_rate))
    observer_arrays.cache_clear()  # the set-up a worker process pays once (memoised per process)
    start = time.perf_counter()
    build_batch(Job(scheme, spec, tuple(variants[:1])))
    setup = time.perf_counter() - start
    run_variant(spec, variants[0], scheme)  # kernels loaded
    start = time.perf_counter()
    run_variant(spec, variants[0], scheme)
    single = steps / (time.perf_counter() - start)
    out = {"scheme": scheme, "seconds": seconds, "steps": steps, "single": single, "batch": batch,
           "setup_s": setup}
    job = Job(scheme, spec, tuple(variants[:batch]))
    for name, parallel in (("serial", False), ("threads", True)):
        simulate_job(Job(scheme, spec, tuple(variants[:2])), parallel=parallel)
        start, cpu = time.perf_counter(), time.process_time()
        simulate_job(job, parallel=parallel)
        out[name] = steps * batch / (time.perf_counter() - start)
        out[name + "_cpu_us"] = (time.process_time() - cpu) / (steps * batch) * 1e6
    return out


def print_batch_bench(scenario: Scenario, *, workers: int = 2) -> dict:
    """Print the throughput and the extrapolated wall time of 1,000 and 10,000 full-length runs."""
    r = batch_bench(scenario)
    rate = scenario.plant.control_rate
    duration = scenario.plant.duration
    print(f"\nMonte Carlo ({r['scheme']}, {r['seconds']:g} s simulated, perturbed plant + pose noise, compiled kernel, "
          "measured back to back in this process):")
    print(f"{'runs':>34s}{'run-steps/s':>14s}{'x real time':>13s}")
    print(f"{'1 alone':>34s}{r['single']:14,.0f}{r['single'] / rate:13.0f}")
    print(f"{r['batch']:>4d}{' in one call, one after the other':>30s}{r['serial']:14,.0f}{r['serial'] / rate:13.0f}"
          f"   ({r['serial_cpu_us']:.2f} CPU us per run-step)")
    print(f"{r['batch']:>4d}{' in one call, over threads':>30s}{r['threads']:14,.0f}{r['threads'] / rate:13.0f}"
          f"   ({r['threads_cpu_us']:.2f} CPU us per run-step, all threads)")
    print(f"set-up of a batch (observer's exact maps, decimal expm), paid once per worker process: "
          f"{r['setup_s']:.2f} s")
    for runs in (1_000, 10_000):
        total = runs * duration * rate
        wall = total / (workers * r["serial"])
        free = total * r["serial_cpu_us"] * 1e-6 / workers
        print(f"{runs:,} runs x {duration:g} s ({total:,.0f} run-steps) on {workers} workers, extrapolated: "
              f"{wall:.0f} s at the measured wall rate, {free:.0f} s on {workers} free cores (CPU time)")
        r[f"extrapolated_{runs}_s"] = wall
        r[f"extrapolated_{runs}_free_s"] = free
    return r
