"""Figures a reader of the paper expects, as PNG files (matplotlib, no display needed).

:func:`save_figures` writes, for a set of runs keyed by scheme id:

* ``trajectory_3d.png``  -- the 3D path of each scheme against the reference;
* ``position_error.png`` -- e_x, e_y, e_z against time;
* ``attitude_error.png`` -- e_phi, e_theta, e_psi against time;
* ``velocity_estimate.png``, ``disturbance_estimate.png`` -- estimated against
  true x_2 and eta_2 for the schemes with an observer;
* ``rotor_speeds.png``   -- the four commanded rotor speeds per scheme, titled with their
  smoothness after 5 s (mean |d w| per step, sign flips);
* ``commands.png``       -- U1..U4 of those rotor speeds (the model's mixer) per scheme, each
  labelled with its mean |dU_i| per step and sign flips after 5 s.

:func:`command_window` draws rotor speed 1 and U4 over a short window (0.2 s), one
panel column per loop, one curve per control law (the smoothness study, docs/smoothness.md).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.ticker import MaxNLocator  # noqa: E402

from .metrics import INPUTS, smoothness_metrics, step_statistics  # noqa: E402
from quad_gpebo_control.model import RigidBody, mixer  # noqa: E402
from quad_gpebo_control.params import ModelParams  # noqa: E402
from .simulation import RunLog  # noqa: E402

__all__ = ["save_figures", "command_window"]

LABELS = {"nftsm": "NFTSM", "eso": "CNFTSM+ESO", "gpebo": "CNFTSM+ARGPEBO", "none": "NFTSM"}
CHANNELS = ("x", "y", "z", r"\phi", r"\theta", r"\psi")
UNITS_V = ("m/s",) * 3 + ("rad/s",) * 3
UNITS_D = ("m/s$^2$",) * 3 + ("rad/s$^2$",) * 3


def _label(scheme: str) -> str:
    return LABELS.get(scheme, scheme)


def _save(fig, path: Path) -> Path:
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def _inputs(log: RunLog, run: int, body: RigidBody):
    """U1..U4 (N, 4) of a run's commanded rotor speeds."""
    return np.stack(mixer(tuple(log.omega[:, run].T), body), axis=1)


def save_figures(logs: dict[str, RunLog], out_dir: str | Path, run: int = 0,
                 model: ModelParams | None = None) -> list[Path]:
    """Write the figures for ``logs`` (scheme id -> RunLog) into ``out_dir``; returns the paths.

    ``model``: whose mixer turns rotor speeds into U1..U4 (default: the paper's model).
    """
    body = RigidBody.from_params(model if model is not None else ModelParams())
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    paths = []
    first = next(iter(logs.values()))

    fig = plt.figure(figsize=(7, 6))
    ax = fig.add_subplot(projection="3d")
    ref = first.reference[:, run]
    ax.plot(ref[:, 0], ref[:, 1], ref[:, 2], "k--", lw=1.2, label="reference")
    for scheme, log in logs.items():
        s = log.state[:, run]
        ax.plot(s[:, 0], s[:, 1], s[:, 2], lw=1.0, label=_label(scheme))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.legend()
    paths.append(_save(fig, out / "trajectory_3d.png"))

    for name, cols, unit in (("position_error", range(3), "m"), ("attitude_error", range(3, 6), "rad")):
        fig, axes = plt.subplots(3, 1, figsize=(8, 7), sharex=True)
        for ax, c in zip(axes, cols):
            for scheme, log in logs.items():
                ax.plot(log.t, log.state[:, run, c] - log.reference[:, run, c], lw=0.9, label=_label(scheme))
            ax.set_ylabel(f"$e_{{{CHANNELS[c]}}}$ [{unit}]")
            ax.grid(alpha=0.3)
        axes[0].legend(loc="upper right")
        axes[-1].set_xlabel("t [s]")
        paths.append(_save(fig, out / f"{name}.png"))

    observed = {s: log for s, log in logs.items() if s not in ("nftsm", "none")}
    for name, est, true, units, symbol in (
            ("velocity_estimate", "velocity_hat", None, UNITS_V, "x_2"),
            ("disturbance_estimate", "disturbance_hat", "disturbance", UNITS_D, r"\eta_2")):
        if not observed:
            break
        fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
        for c, ax in enumerate(axes.T.flat):
            base = next(iter(observed.values()))
            truth = base.state[:, run, 6 + c] if true is None else getattr(base, true)[:, run, c]
            ax.plot(base.t, truth, "k", lw=1.4, label="true")
            for scheme, log in observed.items():
                ax.plot(log.t, getattr(log, est)[:, run, c], lw=0.8, ls="--", label=_label(scheme))
            ax.set_ylabel(f"${symbol},{CHANNELS[c]}$ [{units[c]}]")
            ax.grid(alpha=0.3)
        axes[0, 0].legend(loc="upper right")
        for ax in axes[-1]:
            ax.set_xlabel("t [s]")
        paths.append(_save(fig, out / f"{name}.png"))

    smooth = {scheme: smoothness_metrics(log.t, log.omega[:, run], body) for scheme, log in logs.items()}
    fig, axes = plt.subplots(len(logs), 1, figsize=(8, 2.4 * len(logs)), sharex=True, squeeze=False)
    for ax, (scheme, log) in zip(axes[:, 0], logs.items()):
        for i in range(4):
            ax.plot(log.t, log.omega[:, run, i], lw=0.7, label=f"$\\varpi_{i + 1}$")
        ax.set_ylabel("rad/s")
        om = smooth[scheme]["omega"]
        ax.set_title(f"{_label(scheme)}; after 5 s: mean $|\\Delta\\varpi|$ "
                     f"{sum(om['mean_abs_step'].values()) / 4:.3g} rad/s per step, "
                     f"{100 * sum(om['sign_flips'].values()) / 4:.0f} % sign flips", fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", ncol=4)
    axes[-1, 0].set_xlabel("t [s]")
    paths.append(_save(fig, out / "rotor_speeds.png"))

    fig, axes = plt.subplots(4, 1, figsize=(8, 8), sharex=True)
    for scheme, log in logs.items():
        u = _inputs(log, run, body)
        um = smooth[scheme]["U"]
        for i, (ax, name) in enumerate(zip(axes, INPUTS)):
            ax.plot(log.t, u[:, i], lw=0.7, label=f"{_label(scheme)}: mean $|\\Delta {name}|$ "
                    f"{um['mean_abs_step'][name]:.3g}/step, {100 * um['sign_flips'][name]:.0f} % flips")
    for ax, name, unit in zip(axes, INPUTS, ("N", "N m", "N m", "N m")):
        ax.set_ylabel(f"${name[0]}_{name[1]}$ [{unit}]")
        ax.legend(loc="upper right", fontsize=7)
        ax.grid(alpha=0.3)
    axes[-1].set_xlabel("t [s]")
    paths.append(_save(fig, out / "commands.png"))
    return paths


def command_window(panels: dict[str, dict[str, RunLog]], path: str | Path, start: float, width: float = 0.2,
                   run: int = 0, model: ModelParams | None = None) -> Path:
    """Rotor speed 1 and U4 over ``[start, start + width)``: one column per panel (e.g. a loop), a curve per law.

    ``panels``: column title -> {curve label -> RunLog}. Each label carries that curve's
    mean |dU4| per step and dU4 sign flips in the window.
    """
    body = RigidBody.from_params(model if model is not None else ModelParams())
    fig, axes = plt.subplots(2, len(panels), figsize=(5.5 * len(panels), 6), sharex=True, squeeze=False)
    for col, (title, curves) in enumerate(panels.items()):
        for label, log in curves.items():
            sel = (log.t >= start - 1e-12) & (log.t < start + width - 1e-12)
            u4 = _inputs(log, run, body)[:, 3]
            st = step_statistics(log.t, u4[:, None], start, start + width)
            axes[0, col].step(log.t[sel], log.omega[sel, run, 0], where="post", lw=0.8, label=label)
            axes[1, col].step(log.t[sel], u4[sel], where="post", lw=0.8,
                              label=f"{label}: mean $|\\Delta U_4|$ {st['mean_abs_step'][0]:.3g} N m/step, "
                                    f"{100 * st['sign_flips'][0]:.0f} % flips")
        axes[0, col].set_title(title, fontsize=10)
        axes[0, col].set_ylabel(r"$\varpi_1$ [rad/s]")
        axes[1, col].set_ylabel(r"$U_4$ [N m]")
        axes[1, col].set_xlabel("t [s]")
        for ax in axes[:, col]:
            ax.grid(alpha=0.3)
            ax.legend(loc="upper right", fontsize=7)
            ax.xaxis.set_major_locator(MaxNLocator(4))
    return _save(fig, Path(path))
