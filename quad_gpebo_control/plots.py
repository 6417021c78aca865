"""Figures a reader of the paper expects, as PNG files (matplotlib, no display needed).

:func:`save_figures` writes, for a set of runs keyed by scheme id:

* ``trajectory_3d.png``  -- the 3D path of each scheme against the reference;
* ``position_error.png`` -- e_x, e_y, e_z against time;
* ``attitude_error.png`` -- e_phi, e_theta, e_psi against time;
* ``velocity_estimate.png``, ``disturbance_estimate.png`` -- estimated against
  true x_2 and eta_2 for the schemes with an observer;
* ``rotor_speeds.png``   -- the four commanded rotor speeds per scheme.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from .simulation import RunLog  # noqa: E402

__all__ = ["save_figures"]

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


def save_figures(logs: dict[str, RunLog], out_dir: str | Path, run: int = 0) -> list[Path]:
    """Write the figures for ``logs`` (scheme id -> RunLog) into ``out_dir``; returns the paths."""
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

    fig, axes = plt.subplots(len(logs), 1, figsize=(8, 2.4 * len(logs)), sharex=True, squeeze=False)
    for ax, (scheme, log) in zip(axes[:, 0], logs.items()):
        for i in range(4):
            ax.plot(log.t, log.omega[:, run, i], lw=0.7, label=f"$\\varpi_{i + 1}$")
        ax.set_ylabel("rad/s")
        ax.set_title(_label(scheme), fontsize=9)
        ax.grid(alpha=0.3)
    axes[0, 0].legend(loc="upper right", ncol=4)
    axes[-1, 0].set_xlabel("t [s]")
    paths.append(_save(fig, out / "rotor_speeds.png"))
    return paths
