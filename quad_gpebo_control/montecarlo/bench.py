"""The batch speed-up, measured: one run with floats against B runs as (B,) arrays.

:func:`print_batch_bench` (called by ``quad-gpebo bench``) times the sweep's
own code path (perturbed plant, pose noise, on-the-fly metrics and divergence
checks) on 1 s of simulated time, once for one run with float arithmetic and
once for B runs stepped together, in the same process one after the other,
and extrapolates the wall time of 1,000 runs of the scenario's duration on
two workers.
"""

from __future__ import annotations

import time

from ..params import Scenario
from .runner import Job, run_batch, run_variant
from .sampling import sample_variants
from .spec import InitialOffset, Measurement, SweepSpec, Uncertainty

__all__ = ["batch_bench", "print_batch_bench"]


def _bench_spec(scenario: Scenario, runs: int, seconds: float, scheme: str) -> SweepSpec:
    return SweepSpec(scenario=scenario, scenario_path=scenario.source, runs=runs, seed=0, duration=seconds,
                     schemes=(scheme,), batch_size=runs,
                     uncertainty=Uncertainty(mass=0.1, inertia=0.1, k_t=0.2, k_c=0.2, c_t=0.05, c_m=0.05),
                     measurement=Measurement(position_noise=(0.0, 5e-4), attitude_noise=(0.0, 1e-3)),
                     initial_offset=InitialOffset(position=0.1, attitude=0.02))


def batch_bench(scenario: Scenario, *, scheme: str = "gpebo", batches: tuple[int, ...] = (256, 512),
                seconds: float = 1.0) -> dict:
    """Run-steps per second of one run (floats) and of each batch size, measured back to back."""
    spec = _bench_spec(scenario, max(batches), seconds, scheme)
    variants = sample_variants(spec)
    steps = int(round(seconds * scenario.plant.control_rate))
    start = time.perf_counter()
    run_variant(spec, variants[0], scheme)
    single = steps / (time.perf_counter() - start)
    out = {"scheme": scheme, "seconds": seconds, "steps": steps, "single": single, "batched": {}}
    for b in batches:
        start = time.perf_counter()
        run_batch(Job(scheme, spec, tuple(variants[:b])))
        out["batched"][b] = steps * b / (time.perf_counter() - start)
    return out


def print_batch_bench(scenario: Scenario, *, runs: int = 1000, workers: int = 2) -> dict:
    """Print the batch speed-up and the extrapolated wall time of ``runs`` full-length runs."""
    r = batch_bench(scenario)
    rate = scenario.plant.control_rate
    duration = scenario.plant.duration
    print(f"\nMonte Carlo batching ({r['scheme']}, {r['seconds']:g} s simulated, perturbed plant + pose noise, "
          "measured back to back in this process):")
    print(f"{'runs stepped together':>24s}{'run-steps/s':>14s}{'speed-up':>10s}")
    print(f"{'1 (floats)':>24s}{r['single']:14,.0f}{1.0:10.1f}")
    for b, v in r["batched"].items():
        print(f"{f'{b} ((B,) arrays)':>24s}{v:14,.0f}{v / r['single']:10.1f}")
    total = runs * duration * rate
    best_b, best = max(r["batched"].items(), key=lambda kv: kv[1])
    batched = total / (workers * best)
    alone = total / (workers * r["single"])
    print(f"{runs:,} runs x {duration:g} s ({total:,.0f} run-steps) on {workers} workers, extrapolated: "
          f"{batched / 60:.1f} min batched (B = {best_b}), {alone / 60:.1f} min one at a time "
          "(assumes a free core per worker)")
    r.update(extrapolated_batched_s=batched, extrapolated_single_s=alone)
    return r
