"""Runs through the nodes: the experiment's metrics from the plant's trace, and the node benchmark.

Evaluation without bags (:func:`run_via_nodes`): the plant writes a trace
(``trace_path``: true state per step and the ``reference`` messages it
received, see :mod:`quad_sim.ros.plant_node`), from which the tracking metrics
are computed exactly as the offline runner does.
"""

from __future__ import annotations

import tempfile
import re
from pathlib import Path

from quad_gpebo_control.errors import ConfigError
from quad_gpebo_control.params import OBSERVER_KINDS, SCHEMES
from .supervisor import LaunchResult, RunInterrupted, launch, observer_kind

__all__ = ["run_via_nodes", "bench_nodes"]

_SCHEME_IDS = (*SCHEMES, *(k for k in OBSERVER_KINDS if k not in SCHEMES))  # nftsm, eso, gpebo, none


def _check_interrupted(result: LaunchResult, partial) -> None:
    """A run stopped by SIGINT / SIGTERM (its nodes are stopped already): RunInterrupted with what was gathered."""
    if result.failed == "interrupted":
        raise RunInterrupted(result, partial)

def _metrics_from_trace(path: Path) -> dict:
    """What ``experiment.metrics_of`` gives offline: tracking_metrics + ``diverged_at``."""
    import numpy as np

    from quad_sim.offline.metrics import divergence_time, tracking_metrics

    data = np.load(path)
    t, state, ref = data["t"], data["state"], data["reference"]
    n = len(t)
    if state.shape[0] < n + 1 or np.isnan(ref[:, :3]).any():
        missing = int(np.isnan(ref[:, 0]).sum())
        raise RuntimeError(f"incomplete trace {path}: {state.shape[0] - 1} of {n} steps, "
                           f"{missing} references missing")
    out = tracking_metrics(t, state[:n, :3] - ref[:, :3])
    out["diverged_at"] = divergence_time(t, state[:n], ref)
    return out


def run_via_nodes(config_path: str | Path, schemes=("gpebo", "eso", "none"), duration: float | None = None, *,
                  domain_id: int | None = None, quiet: bool = True, timeout: float | None = None,
                  **launch_kwargs) -> dict:
    """Run each scheme through the three nodes in lockstep; metrics as the offline runner gives them.

    ``schemes`` are the offline runner's ids (``gpebo``, ``eso``, ``nftsm`` = observer ``none``)
    or observer kinds. Returns ``{"schemes": {scheme: metrics}, "runs": {scheme: plant report}}``
    where ``metrics`` is what ``experiment.metrics_of`` gives offline: ``ISE``, ``IAE``, ``RMSE``,
    ``peak`` per axis x, y, z (:func:`~quad_sim.offline.metrics.tracking_metrics` of the true
    position minus the ``reference`` messages, per step) and ``diverged_at``. The data come from
    the plant's trace (``trace_path``), not from a bag. Raises RuntimeError naming the scheme and
    node if a run fails; :class:`~.supervisor.RunInterrupted` (its nodes stopped, ``partial`` = the
    schemes done) after SIGINT, or SIGTERM under :func:`~.supervisor.sigterm_interrupts`.
    """
    out: dict = {"schemes": {}, "runs": {}}
    for scheme in schemes:
        if scheme not in _SCHEME_IDS:
            raise ConfigError("schemes", f"got {scheme!r}; allowed: {', '.join(_SCHEME_IDS)}")
        with tempfile.TemporaryDirectory(prefix="quad_gpebo_trace_") as tmp:
            trace = Path(tmp) / "trace.npz"
            result = launch(config_path, observer_kind(scheme), domain_id=domain_id, timing="lockstep",
                            duration=duration, trace_path=trace, quiet=quiet, timeout=timeout, **launch_kwargs)
            _check_interrupted(result, out)
            if result.returncode != 0 or not trace.exists():
                tail = "\n".join(result.output[-20:])
                raise RuntimeError(f"scheme {scheme}: run failed ({result.failed}, code {result.returncode})\n{tail}")
            out["schemes"][scheme] = _metrics_from_trace(trace)
            out["runs"][scheme] = result.report
            out.setdefault("summaries", {})[scheme] = result.summary
            out.setdefault("missed", {})[scheme] = result.missed
    return out


RT_START = {"command_filter.start": "command"}
"""The real-time runs' controller override: the paper's config starts the command filter from the measured
attitude, a transient that, with commands held on a loaded machine, diverged (issue 9, issue 22)."""

_CPU_LINE = re.compile(r"\[(\w+)\].*\[quad\.(\w+)\]: \d+ \w+; process CPU [\d.]+ s, (\d+) us each"
                       r"(?: \(([^)]*) us each by thread\))?")


def node_cpu_us(output: list[str]) -> dict[str, str]:
    """Each node's process CPU per message, from its end-of-run log line (:func:`~quad_gpebo_control.ros.
    lifecycle.log_cpu`), with its split over threads (``main`` runs the callbacks, ``dds`` is Fast DDS), as
    ``{node: "300 (dds 120, main 170, other 10)"}``; in the fused process both lines are the one process's."""
    out = {}
    for line in output:
        m = _CPU_LINE.search(line)
        if m:
            out[m.group(2)] = m.group(3) + (f" ({m.group(4)})" if m.group(4) else "")
    return out


def bench_nodes(config_path: str | Path, duration: float = 50.0, *, realtime_duration: float = 10.0,
                realtime_rates=(500.0, 1000.0), scheme: str = "gpebo", domain_id: int | None = None,
                quiet: bool = True, executor: str | None = None, fused: bool = False, realtime_runs: int = 1) -> dict:
    """Lockstep throughput and latency, and ``realtime_runs`` real-time runs at each rate (controller:
    :data:`RT_START`; a real-time run that fails is ``{"error": ...}``, the others still run).

    Returns ``{"lockstep": {"cycles_per_s", "latency_ms": {p50, p99, max}, "steps", "wall_s"},
    "realtime": {"500": {"missed_deadlines", "late", "missing", "stale_ticks", "watchdog_ticks",
    "latency_ms", "lateness_ms", "runs": [the same, one per run]}, ...}}`` (the top level of a rate: its first run).
    """
    node_params = {"all": {"executor": executor}} if executor else None

    def run(timing: str, dur: float, rate: float | None) -> dict:
        # real time: the command filter from the first command (RT_START), as a real vehicle starts it
        extra = {"all": {"control_rate": float(rate)}, "controller": RT_START} if rate else None
        res = launch(config_path, scheme, domain_id=domain_id, timing=timing, duration=dur, quiet=quiet,
                     extra_params=extra, node_params=node_params, timeout=dur * 10 + 120, fused=fused)
        _check_interrupted(res, out)
        if res.returncode != 0 or res.report is None:
            tail = "\n".join(res.output[-20:])
            raise RuntimeError(f"bench {timing} run failed ({res.failed}, code {res.returncode})\n{tail}")
        return dict(res.report, node_cpu_us=node_cpu_us(res.output))

    out: dict = {"scheme": scheme, "fused": fused}
    rep = run("lockstep", duration, None)
    out["lockstep"] = {k: rep[k] for k in ("steps", "wall_s", "cycles_per_s", "latency_ms", "node_cpu_us")}
    out["lockstep"]["counts"] = {k: rep["counts"][k] for k in ("republished", "rejected")}
    out["realtime"] = {}
    for rate in realtime_rates:
        runs = []
        for _ in range(max(1, int(realtime_runs))):
            try:
                r = run("realtime", realtime_duration, rate)
            except RuntimeError as err:  # (a vehicle that diverged on a starved machine): the other figures stand
                runs.append({"error": str(err).splitlines()[0]})
                continue
            c = r["counts"]
            runs.append(dict(steps=r["steps"], **{k: c[k] for k in (
                "missed_deadlines", "late", "missing", "stale_ticks", "out_of_order", "watchdog_ticks")},
                latency_ms=r["latency_ms"], lateness_ms=r.get("lateness_ms"), node_cpu_us=r["node_cpu_us"]))
        out["realtime"][f"{rate:g}"] = dict(runs[0], runs=runs)
    return out

