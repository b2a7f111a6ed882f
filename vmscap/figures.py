"""Figures, one function per kind, each writing a PNG (atomically) and returning its path."""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display is needed or assumed
import matplotlib.pyplot as plt  # noqa: E402

from .safeio import atomic_path  # noqa: E402

#: Unit of each known coordinate, for axis labels.
UNITS = {"x_b": "m", "y_b": "m", "theta0": "rad", "q1": "rad", "q2": "rad", "phi": "rad",
         "x_O": "m", "y_O": "m", "theta_O": "rad"}
LABELS = {"x_b": "$x_b$", "y_b": "$y_b$", "theta0": r"$\theta_0$", "q1": "$q_1$", "q2": "$q_2$",
          "x_O": "$x_O$", "y_O": "$y_O$", "theta_O": r"$\theta_O$"}


def _save(fig, path) -> Path:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    plt.close(fig)
    return Path(path)


def _label(name: str) -> str:
    return f"{LABELS.get(name, name)} [{UNITS.get(name, '-')}]"


def _runs(trajs, labels):
    trajs = list(trajs) if isinstance(trajs, (list, tuple)) else [trajs]
    if labels is None:
        labels = [f"{t.capture} capture" for t in trajs]
    return trajs, list(labels)


def plot_coordinates(trajs, path, labels=None, title="Displacement from the capture configuration") -> Path:
    """Displacement of each generalized coordinate from its value at capture against time, one
    panel per coordinate, one line per run: Figs 4.2, 4.3 (one free run) and Figs 4.5, 4.6 (one
    controlled run per damping ratio)."""
    trajs, labels = _runs(trajs, labels)
    names = trajs[0].coordinate_names
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 1.9 * len(names)), sharex=True)
    for ax, i in zip(axes, range(len(names))):
        biggest = 0.0
        for traj, label in zip(trajs, labels):
            shift = traj.p[:, i] - traj.p[0, i]
            biggest = max(biggest, abs(shift).max())
            ax.plot(traj.t, shift, label=label)
        if biggest < 1e-12:  # constant to round-off: show it as such, not as noise
            ax.set_ylim(-1, 1)
            ax.text(0.98, 0.85, "constant", transform=ax.transAxes, ha="right", fontsize=8)
        ax.set_ylabel(r"$\Delta$" + _label(names[i]))
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time after impact [s]")
    fig.tight_layout()
    return _save(fig, path)


def plot_torques(trajs, path, labels=None) -> Path:
    """Controller torques (generalized forces) on each actuated coordinate against time."""
    trajs, labels = _runs(trajs, labels)
    names = trajs[0].actuated
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 2.0 * len(names)), sharex=True, squeeze=False)
    for ax, j in zip(axes[:, 0], range(len(names))):
        for traj, label in zip(trajs, labels):
            ax.plot(traj.t, traj.torque[:, j], label=label)
        unit = "N" if UNITS.get(names[j]) == "m" else "N m"
        ax.set_ylabel(f"$u$ on {LABELS.get(names[j], names[j])} [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0, 0].legend(loc="best", fontsize=8)
    axes[0, 0].set_title("Computed-torque control, eq. (4.30)")
    axes[-1, 0].set_xlabel("time after impact [s]")
    fig.tight_layout()
    return _save(fig, path)
