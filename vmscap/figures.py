"""Figures, one function per kind: each returns its matplotlib `Figure`, written as a PNG
(atomically) when given a path.

The figures are made with matplotlib's object API, never pyplot: no global figure state and no
backend chosen behind a caller's back (a Jupyter user's stays theirs); a figure displays in a
notebook and saves anywhere, with or without a screen.
"""

from __future__ import annotations

from matplotlib.figure import Figure
from matplotlib.patches import Circle

from .safeio import atomic_path

#: Unit of each known coordinate, for axis labels.
UNITS = {"x_b": "m", "y_b": "m", "theta0": "rad", "q1": "rad", "q2": "rad", "phi": "rad",
         "x_O": "m", "y_O": "m", "theta_O": "rad"}
LABELS = {"x_b": "$x_b$", "y_b": "$y_b$", "theta0": r"$\theta_0$", "q1": "$q_1$", "q2": "$q_2$",
          "x_O": "$x_O$", "y_O": "$y_O$", "theta_O": r"$\theta_O$"}


def _figure(rows: int = 1, cols: int = 1, figsize=(7, 4), **kw):
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, **kw)


def _save(fig: Figure, path) -> Figure:
    """The figure, written to `path` as a PNG (whole or not at all) if a path is given."""
    if path is not None:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, dpi=120, format="png")
    return fig


def _label(name: str) -> str:
    if name.startswith("w") and name[1:2].isdigit():  # an assumed mode's tip deflection, w{link}_{mode}
        return f"$w_{{{name[1:].replace('_', ',')}}}$ [m]"
    if name.startswith("flex"):  # a segments model's spring joint
        return f"{name} [rad]"
    return f"{LABELS.get(name, name)} [{UNITS.get(name, '-')}]"


def _runs(trajs, labels):
    trajs = list(trajs) if isinstance(trajs, (list, tuple)) else [trajs]
    if labels is None:
        labels = [f"{t.capture} capture" for t in trajs]
    return trajs, list(labels)


def plot_coordinates(trajs, path=None, labels=None, title="Displacement from the capture configuration") -> Figure:
    """Displacement of each generalized coordinate from its value at capture against time, one
    panel per coordinate, one line per run: Figs 4.2, 4.3 (one free run) and Figs 4.5, 4.6 (one
    controlled run per damping ratio)."""
    trajs, labels = _runs(trajs, labels)
    names = trajs[0].coordinate_names
    fig, axes = _figure(len(names), 1, figsize=(7, 1.9 * len(names)), sharex=True, squeeze=False)
    axes = axes[:, 0]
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


def plot_torques(trajs, path=None, labels=None) -> Figure:
    """Controller torques (generalized forces) on each actuated coordinate against time."""
    trajs, labels = _runs(trajs, labels)
    names = trajs[0].actuated
    fig, axes = _figure(len(names), 1, figsize=(7, 2.0 * len(names)), sharex=True, squeeze=False)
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


def plot_grasp(trajs, path=None, labels=None, limits: tuple[float | None, float | None] = (None, None)) -> Figure:
    """The grasp wrench against time: |force| and |moment about the satellite's centre of mass|,
    with their bounds (dashed) where given."""
    import numpy as np

    trajs, labels = _runs(trajs, labels)
    fig, axes = _figure(2, 1, figsize=(7, 4.5), sharex=True)
    for ax, part, unit, limit in ((axes[0], slice(0, 3), "N", limits[0]), (axes[1], slice(3, 6), "N m", limits[1])):
        for traj, label in zip(trajs, labels):
            ax.plot(traj.t, np.linalg.norm(traj.grasp_wrench[:, part], axis=1), label=label)
        if limit is not None:
            ax.axhline(limit, color="k", ls="--", lw=0.8, label="bound")
        ax.set_ylabel(("|force|" if part.start == 0 else "|moment|") + f" [{unit}]")
        ax.grid(True, alpha=0.3)
    axes[0].legend(loc="best", fontsize=8)
    axes[0].set_title("Wrench of the end-effector on the satellite (moment about its centre of mass)")
    axes[1].set_xlabel("time after impact [s]")
    fig.tight_layout()
    return _save(fig, path)


def plot_configuration(system, trajs, path, labels=None) -> Figure:
    """Fig. 4.1: the VMS and the satellite at capture (solid) and at the end (dashed), one panel per run."""
    import numpy as np

    trajs, labels = _runs(trajs, labels)
    fig, axes = _figure(1, len(trajs), figsize=(5.5 * len(trajs), 5), squeeze=False)
    for ax, traj, label in zip(axes[0], trajs, labels):
        for k, style in ((0, "-"), (-1, "--")):
            q = np.concatenate([traj.p[k], traj.psi[k]])
            base = traj.p[k, :2]
            elbow = system.frame_placement(system.frame_id("link2"), q)[0][:2]
            ee = system.frame_placement(system.ee_frame, q)[0][:2]
            when = "capture" if k == 0 else f"t = {traj.t[-1]:g} s"
            ax.plot(*np.array([base, elbow, ee]).T, style, color="tab:blue", marker="o", ms=3, label=f"arm, {when}")
            ax.add_patch(Circle(traj.psi[k, :2], 0.35, fill=False, ls=style, color="tab:orange"))
            ax.plot(*traj.psi[k, :2], "x", color="tab:orange", label=f"satellite centre, {when}")
        ee_path = np.array([system.frame_placement(system.ee_frame, np.concatenate([p, s]))[0][:2]
                            for p, s in zip(traj.p, traj.psi)])
        ax.plot(*ee_path.T, ":", color="tab:red", lw=1, label="end-effector path")
        ax.set_aspect("equal")
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_title(label)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return _save(fig, path)


def plot_curves(t, panels: dict, path, ylabel: str, title: str, styles=None) -> Figure:
    """One panel per key of `panels`, each a {label: y(t)} of lines against time: parametric
    responses (Fig. 5.2), noisy data (5.3), linearisation and approximation errors (6.2, 6.3, C.1, C.2)."""
    n = len(panels)
    cols = min(n, 2)
    rows = (n + cols - 1) // cols
    fig, axes = _figure(rows, cols, figsize=(6.5 * cols, 3.2 * rows), squeeze=False, sharex=True)
    for ax, (name, lines) in zip(axes.flat, panels.items()):
        for label, y in lines.items():
            style = (styles or {}).get(label, {})
            ax.plot(t, y, label=label, **style)
        ax.set_title(name, fontsize=10)
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    for ax in axes.flat[n:]:
        ax.set_visible(False)
    for ax in axes[-1]:
        ax.set_xlabel("time after impact [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return _save(fig, path)


def plot_versus_guess(guesses, series: dict, path, ylabel: str, title: str, reference: float | None = None) -> Figure:
    """Lines against the guessed mass: retrieved masses (Figs 6.4-6.10), velocity errors (6.11, 6.12)."""
    fig, ax = _figure(figsize=(7, 4.2))
    for label, values in series.items():
        ax.plot(guesses, values, marker="o", ms=3, label=label)
    if reference is not None:
        ax.axhline(reference, color="k", lw=0.8, ls="--", label=f"true value {reference:g}")
    ax.set_xlabel("guessed mass in the controller [kg]")
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    fig.tight_layout()
    return _save(fig, path)
