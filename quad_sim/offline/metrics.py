"""Tracking metrics: ISE and IAE per axis (as the paper), RMSE and peak error; smoothness of the commands.

For samples ``e_k`` at ``t_k`` (period h) over a window ``[t0, t1)``::

    ISE = sum_k e_k^2 h  ~ int e^2 dt,     IAE = sum_k |e_k| h ~ int |e| dt

(the rectangle rule matches the sampled, zero-order-hold loop). RMSE and peak
``max |e|`` are taken after a settling time, to describe steady tracking
rather than the initial transient.

Smoothness (:func:`smoothness_metrics`, what a motor feels) of the commanded
rotor speeds ``w_k`` and of the wrench they produce, ``U_k = mixer(w_k)``
(U1..U4, through the model's own mixer, so a bag's rotor speeds give the
same figures as the live run), over the steady window ``[start + settle, end)``
(n samples, ``Delta_k = x_k - x_{k-1}`` the n - 1 step changes)::

    mean |x|            = sum_k |x_k| / n
    mean |Delta| / step = sum_k |Delta_k| / (n - 1)
    TV / s              = sum_k |Delta_k| / (t_last - t_first)     (total variation per second)
    sign flips          = #{k : sign(Delta_k) sign(Delta_{k+1}) < 0} / (n - 2)
    effort              = sum_k ||U_k||^2 h  ~ int ||U||^2 dt       (U in N and N m, summed as numbers)

A flip fraction near 1 is a period-2 alternation; a smooth command has a
few flips per oscillation of the trajectory (~0 at 1 kHz).
"""

from __future__ import annotations

import numpy as np

__all__ = ["AXES", "ROTORS", "INPUTS", "STEP_STATISTICS", "tracking_metrics", "integral_errors",
           "convergence_time", "step_statistics", "smoothness_metrics"]

AXES = ("x", "y", "z")
ROTORS = ("w1", "w2", "w3", "w4")
INPUTS = ("U1", "U2", "U3", "U4")
STEP_STATISTICS = ("mean_abs", "mean_abs_step", "tv_rate", "sign_flips")
"""The per-channel smoothness figures of :func:`step_statistics` (see the module docstring)."""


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


def step_statistics(t: np.ndarray, series: np.ndarray, start: float = 0.0, end: float = np.inf) -> dict:
    """Per column of ``series`` (N, C) over ``[start, end)``: :data:`STEP_STATISTICS` as (C,) arrays.

    ``mean_abs`` (mean of ``|x|``), ``mean_abs_step`` (mean ``|x_k - x_{k-1}|`` per
    step), ``tv_rate`` (total variation per second) and ``sign_flips`` (the
    fraction of consecutive step changes of opposite sign; a zero change
    flips nothing). NaN where the window has fewer than 3 samples or a
    non-finite value.
    """
    t = np.asarray(t, dtype=float)
    series = np.asarray(series, dtype=float)
    sel_t = t[_window(t, start, end)]
    sel = series[_window(t, start, end)]
    width = series.shape[1]
    if len(sel) < 3 or not (sel_t[-1] > sel_t[0]):
        return {k: np.full(width, np.nan) for k in STEP_STATISTICS}
    d = np.diff(sel, axis=0)
    ad = np.abs(d)
    sd = np.sign(d)
    out = {"mean_abs": np.abs(sel).mean(axis=0), "mean_abs_step": ad.mean(axis=0),
           "tv_rate": ad.sum(axis=0) / (sel_t[-1] - sel_t[0]),
           "sign_flips": (sd[1:] * sd[:-1] < 0).mean(axis=0)}
    bad = ~np.isfinite(sel).all(axis=0)
    for v in out.values():
        v[bad] = np.nan
    return out


def smoothness_metrics(t: np.ndarray, omega: np.ndarray, body, start: float = 0.0, end: float = np.inf,
                       settle: float = 5.0) -> dict:
    """The smoothness of one run's commands over ``[start + settle, end)`` (module docstring).

    ``omega`` (N, 4) commanded rotor speeds [rad/s]; ``body`` the
    :class:`~quad_gpebo_control.model.RigidBody` whose mixer gives U1..U4.
    Returns ``{"omega": {stat: {"w1": ...}}, "U": {stat: {"U1": ...}}, "effort": float}``
    with ``stat`` in :data:`STEP_STATISTICS` (omega in rad/s, U in N and N m; per step, per second).
    """
    from quad_gpebo_control.model import mixer

    t = np.asarray(t, dtype=float)
    omega = np.asarray(omega, dtype=float)
    u = np.stack(mixer(tuple(omega.T), body), axis=1)
    lo = start + settle
    out = {}
    for name, series, keys in (("omega", omega, ROTORS), ("U", u, INPUTS)):
        stats = step_statistics(t, series, lo, end)
        out[name] = {k: dict(zip(keys, map(float, v))) for k, v in stats.items()}
    h = np.diff(t).mean() if len(t) > 1 else 0.0
    sel = u[_window(t, lo, end)]
    out["effort"] = float((sel ** 2).sum() * h) if len(sel) else float("nan")
    return out
