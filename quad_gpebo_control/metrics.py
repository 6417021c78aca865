"""Tracking metrics: ISE and IAE per axis (as the paper), RMSE and peak error.

For samples ``e_k`` at ``t_k`` (period h) over a window ``[t0, t1)``::

    ISE = sum_k e_k^2 h  ~ int e^2 dt,     IAE = sum_k |e_k| h ~ int |e| dt

(the rectangle rule matches the sampled, zero-order-hold loop). RMSE and peak
``max |e|`` are taken after a settling time, to describe steady tracking
rather than the initial transient.
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXES", "tracking_metrics", "integral_errors", "convergence_time"]

AXES = ("x", "y", "z")


def _window(t: np.ndarray, start: float, end: float) -> np.ndarray:
    return (t >= start - 1e-12) & (t < end - 1e-12)


def integral_errors(t: np.ndarray, error: np.ndarray, start: float = 0.0, end: float = np.inf) -> dict:
    """``{"ISE": (...,), "IAE": (...,)}`` over the time axis 0 of ``error`` (N, ...)."""
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    h = np.diff(t).mean() if len(t) > 1 else 0.0
    sel = error[_window(t, start, end)]
    return {"ISE": (sel ** 2).sum(axis=0) * h, "IAE": np.abs(sel).sum(axis=0) * h}


def tracking_metrics(t: np.ndarray, error: np.ndarray, start: float = 0.0, end: float = np.inf,
                     settle: float = 5.0, axes=AXES) -> dict[str, dict[str, float]]:
    """Per-axis ISE, IAE over ``[start, end)`` and RMSE, peak over ``[start + settle, end)``.

    ``error`` is (N, len(axes)) for one run. Returns ``{"ISE": {"x": ...}, "IAE": ..., "RMSE": ..., "peak": ...}``.
    """
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    out = {k: dict(zip(axes, map(float, v))) for k, v in integral_errors(t, error, start, end).items()}
    late = error[_window(t, start + settle, end)]
    if len(late):
        out["RMSE"] = dict(zip(axes, map(float, np.sqrt((late ** 2).mean(axis=0)))))
        out["peak"] = dict(zip(axes, map(float, np.abs(late).max(axis=0))))
    else:
        out["RMSE"] = out["peak"] = {a: float("nan") for a in axes}
    return out


def convergence_time(t: np.ndarray, error: np.ndarray, change_times, tolerance: float, horizon: float) -> list:
    """For each change time: seconds until ``|error|`` stays below ``tolerance`` (within ``horizon``).

    ``error`` is (N,) for one signal. ``nan`` where it never settles within the horizon.
    """
    t = np.asarray(t, dtype=float)
    err = np.abs(np.asarray(error, dtype=float))
    out = []
    for tc in change_times:
        sel = _window(t, tc, tc + horizon)
        ts, es = t[sel], err[sel]
        if not len(ts):
            out.append(float("nan"))
            continue
        above = np.nonzero(es >= tolerance)[0]
        if not len(above):
            out.append(0.0)
        elif above[-1] == len(es) - 1:
            out.append(float("nan"))
        else:
            out.append(float(ts[above[-1] + 1] - tc))
    return out


def divergence_time(t: np.ndarray, state: np.ndarray, reference: np.ndarray, max_tilt: float = np.radians(80.0),
                    max_error: float = 10.0) -> float | None:
    """First time one run has left controlled flight, or None.

    Diverged means a non-finite state, roll or pitch beyond ``max_tilt``
    (rad), or a position error beyond ``max_error`` (m). ``state`` (N, 12) and
    ``reference`` (N, 6) of one run.
    """
    with np.errstate(invalid="ignore"):
        bad = (~np.isfinite(state).all(axis=1)) | (np.abs(state[:, 3:5]) > max_tilt).any(axis=1) | (
            np.linalg.norm(state[:, :3] - reference[:, :3], axis=1) > max_error)
    hits = np.nonzero(bad)[0]
    return float(t[hits[0]]) if len(hits) else None
