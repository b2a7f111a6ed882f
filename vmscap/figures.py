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


def plot_coordinates(traj, path) -> Path:
    """Displacement of each generalized coordinate from its value at capture against time
    (Figs 4.2, 4.3), one panel per coordinate."""
    names = traj.coordinate_names
    fig, axes = plt.subplots(len(names), 1, figsize=(7, 1.9 * len(names)), sharex=True)
    for ax, name, column in zip(axes, names, traj.p.T):
        shift = column - column[0]
        ax.plot(traj.t, shift, label=f"{traj.capture} capture")
        if abs(shift).max() < 1e-12:  # constant to round-off: show it as such, not as noise
            ax.set_ylim(-1, 1)
            ax.text(0.98, 0.85, "constant", transform=ax.transAxes, ha="right", fontsize=8)
        ax.set_ylabel(r"$\Delta$" + _label(name))
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best")
    axes[0].set_title("Displacement from the capture configuration")
    axes[-1].set_xlabel("time after impact [s]")
    fig.tight_layout()
    return _save(fig, path)
