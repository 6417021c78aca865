"""A fair baseline: every observer's bandwidth picked by one rule.

The rule
--------
With white pose noise of a given std injected (the same realisation for
every setting), each observer setting is run twice, noise-free and noisy,
over the same scenario. Its *command noise* is the RMS over the four rotors
and over ``t >= settle`` of the difference of the commanded rotor speeds,
``sqrt(mean((w_noisy - w_clean)^2))`` [rad/s]: how much pose noise reaches the
rotors. For each observer, the setting chosen is the one with the least ISE
(x + y + z, in the noisy run) among the settings whose command noise is
within the same bound ``N*``; a setting whose run diverged is never chosen.

``N*`` defaults to the command noise of ARGPEBO at the paper's filter
bandwidths (scale 1): "no observer may put more noise on the rotors than the
proposal as published does". ``--bound`` sets it to a number instead.

Settings swept
--------------
* ESO: the bandwidth ``w_o`` (all channels).
* ARGPEBO: a factor ``f`` on all its filter bandwidths together,
  ``lambda, b_1, b_2 -> f lambda, f b_1, f b_2`` and ``a_1, a_2 -> f a_1, f a_2``
  (``H_j = a_j/(s + b_j)`` time-scaled, its DC gain kept).
* NFTSM (finite-difference velocity) has nothing to tune; it is reported as is.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from collections.abc import Callable, Sequence

import numpy as np

from quad_gpebo_control.errors import ConfigError
from ..offline.experiment import LABELS, format_table
from ..offline.metrics import AXES
from quad_gpebo_control.params import Scenario
from .runner import Job, execute, simulate_job
from .sampling import sample_variant
from .spec import Measurement, SweepSpec

__all__ = ["DEFAULT_ESO_BANDWIDTHS", "DEFAULT_LAMBDA_SCALES", "Setting", "TunePlan", "plan_tune", "run_tune_jobs",
           "select", "format_tune", "save_tune_plot", "with_eso_bandwidth", "with_gpebo_scale", "command_noise"]

DEFAULT_ESO_BANDWIDTHS = (50.0, 70.0, 100.0, 140.0, 200.0, 300.0, 500.0)
DEFAULT_LAMBDA_SCALES = (0.25, 0.35, 0.5, 0.7, 1.0, 1.4, 2.0)


def with_eso_bandwidth(scenario: Scenario, bandwidth: float) -> Scenario:
    """The scenario with ESO bandwidth ``w_o`` [rad/s] on every channel."""
    eso = dataclasses.replace(scenario.observer.eso, bandwidth=(float(bandwidth),) * 6)
    return dataclasses.replace(scenario, observer=dataclasses.replace(scenario.observer, eso=eso))


def with_gpebo_scale(scenario: Scenario, factor: float) -> Scenario:
    """The scenario with the GPEBO filter bandwidths (lambda, a_j, b_j) multiplied by ``factor``."""
    g = scenario.observer.gpebo
    f = float(factor)

    def scaled(values):
        return tuple(v * f for v in values)

    g = dataclasses.replace(g, lam=g.lam * f, a1=scaled(g.a1), b1=scaled(g.b1), a2=scaled(g.a2), b2=scaled(g.b2))
    return dataclasses.replace(scenario, observer=dataclasses.replace(scenario.observer, gpebo=g))


@dataclass(frozen=True)
class Setting:
    scheme: str
    parameter: str  # "w_o", "lambda scale" or ""
    value: float | None


@dataclass(frozen=True)
class TunePlan:
    settings: tuple[Setting, ...]
    jobs: tuple[Job, ...]  # two per setting: noise-free, noisy
    duration: float
    settle: float

    @property
    def run_steps(self) -> int:
        return sum(j.run_steps for j in self.jobs)


def plan_tune(scenario: Scenario, *, eso_bandwidths: Sequence[float] = DEFAULT_ESO_BANDWIDTHS,
              lambda_scales: Sequence[float] = DEFAULT_LAMBDA_SCALES, position_noise: float = 1e-3,
              attitude_noise: float = 1e-3, duration: float | None = None, noise_seed: int = 1,
              settle: float = 5.0) -> TunePlan:
    """Every setting to run: NFTSM, each ESO bandwidth, each GPEBO scale; a noise-free and a noisy run each."""
    for name, values in (("eso_bandwidths", eso_bandwidths), ("lambda_scales", lambda_scales)):
        if not values or not all(math.isfinite(v) and v > 0 for v in values):
            raise ConfigError(name, f"got {list(values)!r}; allowed: one or more numbers > 0")
    settings = [Setting("nftsm", "", None)]
    settings += [Setting("eso", "w_o", float(w)) for w in eso_bandwidths]
    settings += [Setting("gpebo", "lambda scale", float(f)) for f in lambda_scales]
    noisy = Measurement(position_noise=(position_noise,) * 2, attitude_noise=(attitude_noise,) * 2)
    jobs = []
    for s in settings:
        sc = scenario
        if s.scheme == "eso":
            sc = with_eso_bandwidth(sc, s.value)
        elif s.scheme == "gpebo":
            sc = with_gpebo_scale(sc, s.value)
        for measurement in (Measurement(), noisy):
            spec = SweepSpec(scenario=sc, scenario_path=sc.source, runs=1, seed=noise_seed, duration=duration,
                             schemes=(s.scheme,), measurement=measurement, settle=settle)
            variant = sample_variant(spec, noise_seed, 0)
            jobs.append(Job(s.scheme, spec, (variant,), single=True))
    return TunePlan(tuple(settings), tuple(jobs), jobs[0].spec.run_duration, settle)


def tune_task(job: Job, progress: Callable[[int], None] | None = None) -> tuple[dict, np.ndarray]:
    """One run of a tune setting: its result and its commanded rotor speeds (N, 4)."""
    results, omega = simulate_job(job, progress, record_omega=True)
    r = results[0]
    steps = int(round(r["t_diverged"] * job.variants[0].control_rate)) if r["diverged"] else len(omega)
    return r, omega[:steps, 0]  # the commands given until the run stopped


def command_noise(clean: np.ndarray, noisy: np.ndarray, rate: float, settle: float) -> float:
    """RMS over rotors and ``t >= settle`` of ``w_noisy - w_clean`` [rad/s]."""
    k0 = int(math.ceil(settle * rate - 1e-9))
    d = noisy[k0:] - clean[k0:]
    with np.errstate(all="ignore"):
        value = float(np.sqrt(np.mean(d * d)))
    return value if math.isfinite(value) else math.inf


def run_tune_jobs(plan: TunePlan, **execute_kwargs) -> list[dict]:
    """Run the plan; one row per setting with its noisy/noise-free metrics and command noise."""
    outputs = execute(plan.jobs, task=tune_task, **execute_kwargs)
    rows = []
    for i, s in enumerate(plan.settings):
        (clean, w_clean), (noisy, w_noisy) = outputs[2 * i], outputs[2 * i + 1]
        rate = plan.jobs[2 * i].variants[0].control_rate
        diverged = clean["diverged"] or noisy["diverged"]
        gpebo = plan.jobs[2 * i].spec.scenario.observer.gpebo
        rows.append({"scheme": s.scheme, "parameter": s.parameter, "value": s.value,
                     "lambda": gpebo.lam if s.scheme == "gpebo" else None,
                     "command_noise": math.inf if diverged else command_noise(w_clean, w_noisy, rate, plan.settle),
                     "diverged": diverged, "reason": noisy["reason"] or clean["reason"],
                     "t_diverged": noisy["t_diverged"] if noisy["diverged"] else clean["t_diverged"],
                     "noisy": {m: noisy[m] for m in ("ISE", "IAE", "RMSE", "peak")},
                     "clean": {m: clean[m] for m in ("ISE", "IAE", "RMSE", "peak")}})
    return rows


def _total(row: dict, which: str = "noisy", metric: str = "ISE") -> float:
    return sum(row[which][metric][a] for a in AXES)


def select(rows: Sequence[dict], bound: float | None = None) -> dict:
    """Apply the rule: per observer, the least-ISE setting with command noise <= the bound."""
    if bound is None:
        ref = [r for r in rows if r["scheme"] == "gpebo" and r["value"] == 1.0]
        if not ref:
            raise ConfigError("lambda_scales", "the default bound needs the paper's ARGPEBO (scale 1) in the "
                              "grid; add 1 or give --bound")
        bound = ref[0]["command_noise"]
        basis = "command noise of ARGPEBO at the paper's bandwidths (lambda scale 1)"
        if not math.isfinite(bound):
            raise ConfigError("bound", "the paper's ARGPEBO diverged under this noise; give --bound")
    else:
        basis = "given"
    chosen: dict[str, dict | None] = {}
    for scheme in ("nftsm", "eso", "gpebo"):
        own = [r for r in rows if r["scheme"] == scheme]
        if scheme == "nftsm":
            chosen[scheme] = own[0] if own else None
            continue
        feasible = [r for r in own if not r["diverged"] and r["command_noise"] <= bound * (1 + 1e-12)]
        chosen[scheme] = min(feasible, key=_total) if feasible else None
    return {"bound": bound, "basis": basis, "chosen": chosen}


def _setting(row: dict | None) -> str:
    if row is None:
        return "none within the bound"
    if row["scheme"] == "nftsm":
        return "finite differences"
    if row["scheme"] == "gpebo":
        return f"{row['parameter']} = {row['value']:g}" + (
            f" (lambda = {row['lambda']:g} 1/s)" if row.get("lambda") is not None else "")
    return f"{row['parameter']} = {row['value']:g} rad/s"


def format_tune(rows: Sequence[dict], choice: dict) -> str:
    """The sweep table, the choice, and the paper's table under the rule (noisy and noise-free)."""
    bound = choice["bound"]
    lines = [(f"{'scheme':>8s}{'setting':>18s}{'cmd noise':>12s}{'ISE (noisy)':>13s}{'ISE (clean)':>13s}"
              f"{'IAE (noisy)':>13s}  within bound"),
             f"{'':8s}{'':18s}{'[rad/s]':>12s}{'x+y+z':>13s}{'x+y+z':>13s}{'x+y+z':>13s}"]
    for r in rows:
        setting = "-" if r["scheme"] == "nftsm" else f"{r['parameter']} {r['value']:g}"
        noisy = "diverged" if r["diverged"] else f"{_total(r):13.4g}"
        ok = "diverged" if r["diverged"] else ("yes" if r["command_noise"] <= bound * (1 + 1e-12) else "no")
        lines.append(f"{r['scheme']:>8s}{setting:>18s}{r['command_noise']:12.4g}{noisy:>13s}"
                     f"{_total(r, 'clean'):13.4g}{_total(r, 'noisy', 'IAE'):13.4g}  {ok}")
    lines += ["", (f"rule: least ISE (x+y+z, noisy run) subject to command noise <= {bound:.4g} rad/s "
                   f"({choice['basis']})")]
    for scheme in ("eso", "gpebo"):
        lines.append(f"  {LABELS[scheme]}: {_setting(choice['chosen'][scheme])}")
    nf = choice["chosen"]["nftsm"]
    if nf is not None and nf["diverged"]:
        lines.append(f"  NFTSM (nothing to tune): diverged under this noise ({nf['reason']}, "
                     f"t = {nf['t_diverged']:.4g} s)")
    elif nf is not None:
        lines.append(f"  NFTSM (nothing to tune): command noise {nf['command_noise']:.4g} rad/s, "
                     + ("within" if nf["command_noise"] <= bound else "beyond") + " the bound")
    picked = {s: r for s, r in choice["chosen"].items() if r is not None}
    for which, title in (("noisy", "with the pose noise (the rule's condition)"),
                         ("clean", "noise-free, same settings")):
        results = {s: {**r[which], "diverged_at": _diverged_at(r, which)} for s, r in picked.items()}
        lines += ["", f"The paper's table under the rule, {title}:", format_table(results)]
        if len(picked) == 3:
            note = (" (a diverged run counts as the worst)"
                    if any(r["diverged_at"] is not None for r in results.values()) else "")
            for metric in ("ISE", "IAE"):
                held = ranking_holds(results, metric)
                verdict = "survives" if all(held.values()) else (
                    "partly survives" if any(held.values()) else "does not survive")
                worst = ranking_holds(results, metric, ("nftsm", "eso")) and ranking_holds(
                    results, metric, ("nftsm", "gpebo"))
                best = ranking_holds(results, metric, ("eso", "gpebo"))
                lines.append(f"paper's ranking NFTSM > CNFTSM+ESO > CNFTSM+ARGPEBO ({metric}) {verdict}{note}: "
                             + ", ".join(f"{a} {'holds' if ok else 'fails'}" for a, ok in held.items())
                             + "; NFTSM worst: " + _axes(worst) + "; ARGPEBO better than ESO: " + _axes(best))
    return "\n".join(lines)


def _axes(held: dict[str, bool]) -> str:
    yes = [a for a, ok in held.items() if ok]
    return "on every axis" if len(yes) == len(held) else ("on no axis" if not yes else "on " + ", ".join(yes))


def _diverged_at(row: dict, which: str) -> float | None:
    m = row[which]["ISE"]["x"]
    return row.get("t_diverged") if (m is None or math.isnan(m)) else None


def ranking_holds(results: dict[str, dict], metric: str = "ISE",
                  order: Sequence[str] = ("nftsm", "eso", "gpebo")) -> dict[str, bool]:
    """Per axis: is ``metric`` strictly decreasing along ``order`` (worst first)? Diverged counts as +inf."""
    def value(s: str, a: str) -> float:
        v = results[s][metric][a]
        return math.inf if results[s].get("diverged_at") is not None or v is None or math.isnan(v) else v

    return {a: all(value(p, a) > value(q, a) for p, q in zip(order, order[1:])) for a in AXES}


def save_tune_plot(rows: Sequence[dict], choice: dict, out_dir: str | Path, name: str = "mc_tune.png") -> Path:
    """ISE against command noise per setting, the bound, and the chosen settings."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(7.5, 5))
    for scheme, marker in (("nftsm", "s"), ("eso", "o"), ("gpebo", "^")):
        own = [r for r in rows if r["scheme"] == scheme and not r["diverged"]]
        if not own:
            continue
        x = [r["command_noise"] for r in own]
        y = [_total(r) for r in own]
        ax.plot(x, y, marker=marker, ls="-" if len(own) > 1 else "", label=LABELS[scheme])
        for r, xi, yi in zip(own, x, y):
            if r["value"] is not None:
                ax.annotate(f"{r['value']:g}", (xi, yi), textcoords="offset points", xytext=(4, 4), fontsize=7)
        c = choice["chosen"].get(scheme)
        if c is not None and not c["diverged"]:
            ax.plot([c["command_noise"]], [_total(c)], marker="o", ms=14, mfc="none", mec="k")
    for scheme in ("nftsm", "eso", "gpebo"):
        lost = [r for r in rows if r["scheme"] == scheme and r["diverged"]]
        if lost:
            what = "" if scheme == "nftsm" else " at " + ", ".join(f"{r['value']:g}" for r in lost)
            ax.plot([], [], ls="", label=f"{LABELS[scheme]} diverged{what}")
    ax.axvline(choice["bound"], color="k", ls="--", lw=1, label=f"bound {choice['bound']:.3g} rad/s")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("rotor-speed command noise RMS [rad/s]")
    ax.set_ylabel("ISE x+y+z, noisy run")
    ax.set_title("One rule for every observer: least ISE within the noise bound (circled)", fontsize=9)
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = out / name
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
