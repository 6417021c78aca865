"""What a sweep writes: per-scheme tables, per-run CSV and JSON, box and CDF plots.

Statistics of a scheme (:func:`summarise`) are taken over the runs that
stayed bounded; the runs that diverged are counted separately with their
reasons (a diverged run has no meaningful ISE). ``p95`` is numpy's linearly
interpolated 95th percentile; ``worst`` the largest bounded value.
"""

from __future__ import annotations

import csv
import json
import math
from collections import Counter
from pathlib import Path
from collections.abc import Iterable, Sequence

import numpy as np

from ..offline.experiment import LABELS
from ..offline.metrics import AXES
from .sampling import Variant

__all__ = ["summarise", "format_summary", "format_run", "write_csv", "write_json", "save_plots", "METRICS",
           "flat_row", "compare_runs", "smoothness_columns"]

METRICS = ("ISE", "IAE")
ALL_METRICS = ("ISE", "IAE", "RMSE", "peak")


def _by_scheme(results: Iterable[dict]) -> dict[str, list[dict]]:
    out: dict[str, list[dict]] = {}
    for r in results:
        out.setdefault(r["scheme"], []).append(r)
    return out


def smoothness_columns(result: dict) -> dict[str, float]:
    """A result's ``smoothness`` (if any) as flat columns: ``smooth_U_mean_abs_step_U4``, ..., ``smooth_effort``."""
    sm = result.get("smoothness")
    if not sm:
        return {}
    cols = {f"smooth_{group}_{stat}_{key}": v for group in ("U", "omega")
            for stat, per in sm[group].items() for key, v in per.items()}
    cols["smooth_effort"] = sm["effort"]
    return cols


def _stats(v: np.ndarray) -> dict:
    return ({"median": float(np.median(v)), "p95": float(np.percentile(v, 95)), "worst": float(v.max())} if len(v)
            else {"median": math.nan, "p95": math.nan, "worst": math.nan})


def summarise(results: Iterable[dict]) -> dict[str, dict]:
    """Per scheme: run count, divergences (count, reasons) and median/p95/worst of ISE and IAE per axis.

    With smoothness (``sweep --smoothness``): ``smoothness`` holds the same statistics of every
    :func:`smoothness_columns` column.
    """
    out = {}
    for scheme, runs in _by_scheme(results).items():
        bounded = [r for r in runs if not r["diverged"]]
        stats: dict = {}
        cols = [smoothness_columns(r) for r in bounded]
        if cols and cols[0]:
            stats["smoothness"] = {k: _stats(np.array([c[k] for c in cols], dtype=float)) for k in cols[0]}
        for metric in ALL_METRICS:
            stats[metric] = {}
            for axis in AXES:
                stats[metric][axis] = _stats(np.array([r[metric][axis] for r in bounded], dtype=float))
        reasons = Counter(r["reason"] for r in runs if r["diverged"])
        out[scheme] = {"runs": len(runs), "diverged": len(runs) - len(bounded), "reasons": dict(reasons), **stats}
    return out


def format_summary(summary: dict[str, dict], metrics: Sequence[str] = METRICS) -> str:
    """One table per scheme: median, p95 and worst of each metric and axis, and the divergences."""
    lines = []
    for scheme, s in summary.items():
        bounded = s["runs"] - s["diverged"]
        lines.append(f"{LABELS.get(scheme, scheme)} ({scheme}): {s['runs']} runs, {s['diverged']} diverged"
                     + (" (" + ", ".join(f"{why}: {n}" for why, n in sorted(s["reasons"].items())) + ")"
                        if s["diverged"] else "")
                     + (f"; statistics over the {bounded} bounded runs" if s["diverged"] else ""))
        lines.append(f"{'':8s}{'median':>12s}{'p95':>12s}{'worst':>12s}")
        for metric in metrics:
            for axis in AXES:
                st = s[metric][axis]
                cells = "".join(f"{st[k]:12.4g}" for k in ("median", "p95", "worst"))
                lines.append(f"{metric + ' ' + axis:8s}{cells}")
        for key, label in SMOOTHNESS_SUMMARY:
            if key in s.get("smoothness", {}):
                st = s["smoothness"][key]
                scale = 100.0 if "sign_flips" in key else 1.0
                lines.append(f"{label:8s}" + "".join(f"{st[k] * scale:12.4g}" for k in ("median", "p95", "worst")))
        lines.append("")
    return "\n".join(lines)


SMOOTHNESS_SUMMARY = tuple((f"smooth_U_mean_abs_step_U{i}", f"|dU{i}|") for i in range(1, 5)) + tuple(
    (f"smooth_U_sign_flips_U{i}", f"dU{i} %fl") for i in range(1, 5)) + tuple(
    (f"smooth_omega_mean_abs_step_w{i}", f"|dw{i}|") for i in range(1, 5)) + (("smooth_effort", "effort"),)
"""The smoothness rows of :func:`format_summary`: mean |dU_i| and |dw_i| per step, dU_i sign flips in %, effort."""


def format_run(variant: Variant, result: dict) -> str:
    """The metrics of one run (as a sweep row) and the variant it ran."""
    head = f"{LABELS.get(result['scheme'], result['scheme'])} ({result['scheme']}), run seed {variant.seed}"
    if variant.index >= 0:
        head += f", run index {variant.index}"
    lines = [head]
    if result["diverged"]:
        lines.append(f"  diverged at t = {result['t_diverged']:.4g} s: {result['reason']}")
    lines.append(f"{'':8s}" + "".join(f"{a:>14s}" for a in AXES))
    for metric in ALL_METRICS:
        lines.append(f"{metric:8s}" + "".join(f"{result[metric][a]:14.8g}" for a in AXES))
    return "\n".join(lines)


def format_variant(variant: Variant) -> str:
    v = variant.flat()
    return "variant: " + ", ".join(f"{k}={_short(x)}" for k, x in v.items() if k not in ("seed", "index"))


def _short(x) -> str:
    return f"{x:.6g}" if isinstance(x, float) else str(x)


def flat_row(result: dict, variant: Variant) -> dict:
    """One CSV row: identity, outcome, metrics per axis, then the sampled parameters."""
    row = {"index": result["index"], "seed": result["seed"], "scheme": result["scheme"],
           "diverged": int(result["diverged"]), "reason": result["reason"], "t_diverged": result["t_diverged"]}
    for metric in ALL_METRICS:
        for axis in AXES:
            row[f"{metric}_{axis}"] = result[metric][axis]
    row.update(smoothness_columns(result))
    for k, x in variant.flat().items():
        if k not in ("seed", "index"):
            row[k] = x
    return row


def write_csv(path: str | Path, results: Sequence[dict], variants: dict[int, Variant]) -> Path:
    """Per-run CSV (one row per scheme and run); floats with ``repr`` precision."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rows = [flat_row(r, variants[r["seed"]]) for r in results]
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(rows[0]))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: repr(v) if isinstance(v, float) else v for k, v in row.items()})
    return path


def _clean(obj):
    """JSON-safe: NaN and inf become null."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, (np.floating, np.integer)):
        obj = obj.item()
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    return obj


def write_json(path: str | Path, payload: dict) -> Path:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(_clean(payload), indent=1) + "\n")
    return path


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and math.isnan(x))


def compare_runs(stored: dict, fresh: dict) -> float:
    """Largest relative difference between two results' metrics (0.0: identical; inf: outcome differs)."""
    if bool(stored["diverged"]) != bool(fresh["diverged"]):
        return math.inf
    worst = 0.0
    for metric in ALL_METRICS:
        for axis in AXES:
            a, b = stored[metric][axis], fresh[metric][axis]
            if _missing(a) or _missing(b):
                if not (_missing(a) and _missing(b)):
                    return math.inf
                continue
            worst = max(worst, abs(a - b) / max(abs(a), abs(b), 1e-300))
    return worst


def save_plots(results: Sequence[dict], out_dir: str | Path, prefix: str = "mc_") -> list[Path]:
    """``{prefix}box.png`` and ``{prefix}cdf.png``: ISE and IAE per axis, one box / curve per scheme.

    With smoothness in every result (``sweep --smoothness``), also ``{prefix}smoothness.png``
    (:data:`SMOOTHNESS_BOXES`).

    Boxes show the bounded runs (whiskers 5-95 %); the CDFs count diverged runs
    as +inf, so a scheme's curve ends at its bounded fraction.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

    def log_ticks(axis, limits) -> None:
        lo, hi = (max(v, 1e-300) for v in limits)
        few = math.log10(hi / lo) < 2.5  # label 1, 2, 5 within narrow ranges, decades otherwise
        axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0) if few else (1.0,)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    groups = _by_scheme(results)
    schemes = list(groups)
    paths = []

    fig, axes = plt.subplots(len(METRICS), len(AXES), figsize=(11, 6.5), squeeze=False)
    for row, metric in enumerate(METRICS):
        for col, axis in enumerate(AXES):
            ax = axes[row, col]
            data, labels = [], []
            for s in schemes:
                v = [r[metric][axis] for r in groups[s] if not r["diverged"]]
                data.append(v if v else [math.nan])
                div = sum(r["diverged"] for r in groups[s])
                labels.append(LABELS.get(s, s) + (f"\n({div} div.)" if div else ""))
            ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops=dict(markersize=2))
            ax.set_xticks(range(1, len(labels) + 1), labels, fontsize=7)
            ax.set_yscale("log")
            log_ticks(ax.yaxis, ax.get_ylim())
            ax.set_title(f"{metric} {axis}", fontsize=9)
            ax.grid(alpha=0.3, which="both", axis="y")
    fig.suptitle(f"{len(groups[schemes[0]])} randomised runs per scheme (bounded runs; whiskers 5-95 %)",
                 fontsize=10)
    fig.tight_layout()
    paths.append(out / f"{prefix}box.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(len(METRICS), len(AXES), figsize=(11, 6.5), squeeze=False)
    for row, metric in enumerate(METRICS):
        for col, axis in enumerate(AXES):
            ax = axes[row, col]
            for s in schemes:
                v = np.sort([math.inf if r["diverged"] else r[metric][axis] for r in groups[s]])
                frac = np.arange(1, len(v) + 1) / len(v)
                finite = np.isfinite(v)
                ax.step(v[finite], frac[finite], where="post", label=LABELS.get(s, s))
            ax.set_xscale("log")
            log_ticks(ax.xaxis, ax.get_xlim())
            ax.set_ylim(0, 1.02)
            ax.set_title(f"{metric} {axis}", fontsize=9)
            ax.set_ylabel("fraction of runs", fontsize=8)
            ax.grid(alpha=0.3, which="both")
    axes[0, 0].legend(fontsize=7, loc="lower right")
    fig.suptitle("Empirical CDF (diverged runs count as +inf)", fontsize=10)
    fig.tight_layout()
    paths.append(out / f"{prefix}cdf.png")
    fig.savefig(paths[-1], dpi=110)
    plt.close(fig)

    if all(r.get("smoothness") for r in results):  # sweep --smoothness: {prefix}smoothness.png
        fig, axes = plt.subplots(1, len(SMOOTHNESS_BOXES), figsize=(11, 3.6), squeeze=False)
        for ax, (key, title) in zip(axes[0], SMOOTHNESS_BOXES):
            data = []
            for s in schemes:
                cols = [smoothness_columns(r) for r in groups[s] if not r["diverged"]]
                v = [float(np.mean([c[k] for k in key])) for c in cols] if isinstance(key, tuple) else \
                    [c[key] * (100.0 if "sign_flips" in key else 1.0) for c in cols]
                data.append(v if v else [math.nan])
            ax.boxplot(data, whis=(5, 95), showfliers=True, flierprops=dict(markersize=2))
            ax.set_xticks(range(1, len(schemes) + 1), [LABELS.get(s, s) for s in schemes], fontsize=7)
            ax.set_title(title, fontsize=9)
            ax.grid(alpha=0.3, axis="y")
        fig.suptitle("Commands after settle, bounded runs (whiskers 5-95 %)", fontsize=10)
        fig.tight_layout()
        paths.append(out / f"{prefix}smoothness.png")
        fig.savefig(paths[-1], dpi=110)
        plt.close(fig)
    return paths


SMOOTHNESS_BOXES = (("smooth_U_mean_abs_step_U2", "mean |dU2| per step [N m]"),
                    ("smooth_U_mean_abs_step_U4", "mean |dU4| per step [N m]"),
                    ("smooth_U_sign_flips_U4", "dU4 sign flips [%]"),
                    (tuple(f"smooth_omega_mean_abs_step_w{i}" for i in range(1, 5)), "mean |dw| per step [rad/s]"))
"""The boxes of ``{prefix}smoothness.png``: a column, or the mean of several, and its title."""
