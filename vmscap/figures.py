"""Figures, one function per kind: each returns its matplotlib `Figure`, written as a PNG
(atomically) when given a path.

The figures are made with matplotlib's object API, never pyplot: no global figure state and no
backend chosen behind a caller's back (a Jupyter user's stays theirs); a figure displays in a
notebook and saves anywhere, with or without a screen.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from .config.values import as_file_name
from .kinematics import rotation_of
from .safeio import atomic_path

#: Degrees per radian: 3D attitudes, joint angles and rates are drawn in degrees, which people
#: read at a glance; the plane keeps the thesis's radians (Figs 4.2, 4.3).
DEG = 180.0 / math.pi
#: Line styles that tell runs apart where colour already tells the components apart.
RUN_STYLES = ("-", "--", ":", "-.")

#: Unit of each known coordinate, for axis labels.
UNITS = {"x_b": "m", "y_b": "m", "theta0": "rad", "q1": "rad", "q2": "rad", "phi": "rad",
         "x_O": "m", "y_O": "m", "theta_O": "rad"}
LABELS = {"x_b": "$x_b$", "y_b": "$y_b$", "theta0": r"$\theta_0$", "q1": "$q_1$", "q2": "$q_2$",
          "x_O": "$x_O$", "y_O": "$y_O$", "theta_O": r"$\theta_O$"}


def _figure(rows: int = 1, cols: int = 1, figsize=(7, 4), **kw):
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(rows, cols, **kw)


def save_png(fig: Figure, path) -> Figure:
    """The figure, written to `path` as a PNG (whole or not at all) if a path is given."""
    if path is not None:
        with atomic_path(as_file_name(None, "path", path)) as tmp:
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
    if not trajs[0].kinematics.planar:
        return _plot_space_coordinates(trajs, path, labels, title)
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
    return save_png(fig, path)


def plot_torques(trajs, path=None, labels=None) -> Figure:
    """Controller torques (generalized forces) on each actuated coordinate against time."""
    trajs, labels = _runs(trajs, labels)
    names = trajs[0].actuated
    if not trajs[0].kinematics.planar:  # a 7-DoF arm's torques in one panel, not seven
        fig, ax = _figure(figsize=(7, 3.6))
        _grouped(ax, trajs, labels, names, lambda traj: traj.torque)
        _finish(fig, [ax], "joint torque [N m]", "Computed-torque control, eq. (4.30)")
        return save_png(fig, path)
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
    return save_png(fig, path)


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
    return save_png(fig, path)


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
    return save_png(fig, path)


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
    return save_png(fig, path)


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
    return save_png(fig, path)


# --- 3D results in physical units -----------------------------------------------------------------


def roll_pitch_yaw(rotations: np.ndarray) -> np.ndarray:
    """(N, 3) roll, pitch, yaw (rad) of rotation matrices (N, 3, 3), R = Rz(yaw) Ry(pitch) Rx(roll)
    (the Z-Y-X convention of aerospace attitude), each unwrapped over the rows so that a body that
    tumbles past +-180 deg draws a line, not a saw."""
    R = np.asarray(rotations, float)
    roll = np.arctan2(R[:, 2, 1], R[:, 2, 2])
    pitch = np.arcsin(np.clip(-R[:, 2, 0], -1.0, 1.0))
    yaw = np.arctan2(R[:, 1, 0], R[:, 0, 0])
    return np.unwrap(np.column_stack([roll, pitch, yaw]), axis=0)


def base_attitude_change(traj) -> np.ndarray:
    """(N, 3) roll, pitch, yaw (rad) of the spacecraft's rotation since the capture, R(0)^T R(t) in
    its own axes at capture: a displacement, as the thesis plots the coordinates."""
    R = rotation_of(traj.vms_position[:, 3:7])
    return roll_pitch_yaw(np.einsum("ji,njk->nik", R[0], R))


def satellite_attitude(traj) -> np.ndarray:
    """(N, 3) the satellite's roll, pitch, yaw (rad) in the world."""
    return roll_pitch_yaw(rotation_of(traj.satellite_position[:, 3:7]))


def joint_angles(traj) -> tuple[tuple[str, ...], np.ndarray]:
    """The arm's joints of a 3D trajectory (the velocity coordinates after the free-flyer base's
    six) and their angles (N, k), rad: a joint's configuration coordinate, or for a joint that
    Pinocchio holds as (cos, sin) -- a continuous joint, two coordinates named after it -- the
    angle of that pair, unwrapped."""
    names = traj.velocity_names[6:]
    coordinates = traj.coordinate_names
    columns = []
    for name in names:
        if name in coordinates:
            columns.append(traj.vms_position[:, coordinates.index(name)])
            continue
        pair = [i for i, c in enumerate(coordinates) if c.startswith(f"{name}_")]
        cos, sin = traj.vms_position[:, pair[0]], traj.vms_position[:, pair[1]]
        columns.append(np.unwrap(np.arctan2(sin, cos)))
    return names, np.column_stack(columns) if columns else np.zeros((len(traj.t), 0))


def _grouped(ax, trajs, labels, components, values, scale: float = 1.0) -> None:
    """One panel of several components (colour) for several runs (line style): the legend names
    the components once and each further run once, by its style."""
    for r, (traj, label) in enumerate(zip(trajs, labels)):
        y = values(traj)
        for c, name in enumerate(components):
            legend = name if len(trajs) == 1 else f"{name}, {label}" if r == 0 else label if c == 0 else None
            ax.plot(traj.t, scale * y[:, c], RUN_STYLES[r % len(RUN_STYLES)], color=f"C{c % 10}", lw=1.2,
                    label=legend)


def _finish(fig, axes, ylabels, title) -> None:
    """Labels, grids, legends beside the panels (a 7-joint legend inside hides the lines)."""
    ylabels = [ylabels] * len(axes) if isinstance(ylabels, str) else ylabels
    for ax, ylabel in zip(axes, ylabels):
        ax.set_ylabel(ylabel)
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    axes[0].set_title(title)
    axes[-1].set_xlabel("time after impact [s]")
    fig.tight_layout()


def _space_panels(fig_height: float, n: int):
    fig, axes = _figure(n, 1, figsize=(8, fig_height * n), sharex=True, squeeze=False)
    return fig, list(axes[:, 0])


def _plot_space_coordinates(trajs, path, labels, title) -> Figure:
    """A 3D run's coordinates as displacements from the capture, one panel per group in its unit:
    the spacecraft's position (m) and attitude (roll, pitch, yaw of its rotation since the capture,
    deg), and the arm's joints (deg)."""
    def joints(tr):
        angles = joint_angles(tr)[1]
        return angles - angles[0]

    fig, axes = _space_panels(2.4, 3)
    _grouped(axes[0], trajs, labels, ("x", "y", "z"), lambda tr: tr.vms_position[:, :3] - tr.vms_position[0, :3])
    _grouped(axes[1], trajs, labels, ("roll", "pitch", "yaw"), base_attitude_change, DEG)
    _grouped(axes[2], trajs, labels, joint_angles(trajs[0])[0], joints, DEG)
    _finish(fig, axes, [r"spacecraft $\Delta$position [m]", "spacecraft attitude\nchange [deg]",
                        r"joint $\Delta$angle [deg]"], title)
    return save_png(fig, path)


def plot_satellite(trajs, path=None, labels=None) -> Figure:
    """The satellite after the capture: its centre's position (m), its attitude (deg; roll, pitch,
    yaw in the world in 3D, theta_O in the plane), its velocity (m/s) and angular velocity (deg/s),
    world axes."""
    trajs, labels = _runs(trajs, labels)
    fig, axes = _space_panels(2.2, 4)
    k = 2 if trajs[0].kinematics.planar else 3  # translation rows of its pose and of its twist
    groups: list[tuple[tuple[str, ...], Any, float]]
    if k == 2:
        groups = [(("x_O", "y_O"), lambda tr: tr.satellite_position[:, :2], 1.0),
                  ((r"$\theta_O$",), lambda tr: tr.satellite_position[:, 2:3], DEG),
                  (("x", "y"), lambda tr: tr.satellite_twist[:, :2], 1.0),
                  ((r"$\dot\theta_O$",), lambda tr: tr.satellite_twist[:, 2:3], DEG)]
    else:
        groups = [(("x_O", "y_O", "z_O"), lambda tr: tr.satellite_position[:, :3], 1.0),
                  (("roll", "pitch", "yaw"), satellite_attitude, DEG),
                  (("x", "y", "z"), lambda tr: tr.satellite_twist[:, :3], 1.0),
                  ((r"$\omega_x$", r"$\omega_y$", r"$\omega_z$"), lambda tr: tr.satellite_twist[:, 3:6], DEG)]
    for ax, (names, values, scale) in zip(axes, groups):
        _grouped(ax, trajs, labels, names, values, scale)
    _finish(fig, axes, ["position [m]", "attitude [deg]", "velocity [m/s]", "angular velocity\n[deg/s]"],
            "The satellite after the capture (world axes)")
    return save_png(fig, path)


def plot_energy_momentum(trajs, path=None, labels=None) -> Figure:
    """Kinetic energy (J), and the linear (N s) and angular momentum (N m s, about the world origin)
    as their change since the impact. Free-floating with only the arm's joints actuated, no torque
    changes the momenta, and these lines show how well the integration keeps them; an actuated base
    (theta0 in the thesis's control) is an external moment, and h shows what it took out. The
    energy shows what the controller or the structure takes out."""
    trajs, labels = _runs(trajs, labels)
    fig, axes = _space_panels(2.3, 3)
    for r, (traj, label) in enumerate(zip(trajs, labels)):
        axes[0].plot(traj.t, traj.kinetic_energy, RUN_STYLES[r % len(RUN_STYLES)], color="C0", label=label)
    _grouped(axes[1], trajs, labels, ("x", "y", "z"), lambda tr: tr.linear_momentum - tr.linear_momentum[0])
    _grouped(axes[2], trajs, labels, ("x", "y", "z"), lambda tr: tr.angular_momentum - tr.angular_momentum[0])
    first = trajs[0]
    _finish(fig, axes, ["kinetic energy [J]", "linear momentum\nchange [N s]", "angular momentum\nchange [N m s]"],
            "Energy and momenta (momenta about the world origin, change since the impact)")
    axes[1].set_title(f"after the impact: p = {_vector(first.linear_momentum[0])} N s", fontsize=8)
    axes[2].set_title(f"after the impact: h = {_vector(first.angular_momentum[0])} N m s", fontsize=8)
    fig.tight_layout()
    return save_png(fig, path)


def _vector(x) -> str:
    return "(" + ", ".join(f"{v:.5g}" for v in x) + ")"


def end_effector_positions(traj) -> np.ndarray:
    """(N, 3) the end-effector frame's world position at each sample, from the trajectory's states
    and the combined model that made it (or that read it back)."""
    system = traj.source.system
    X = np.hstack([traj.vms_position, traj.satellite_position])
    return np.array([system.frame_placement(system.ee_frame, x)[0] for x in X])


def plot_end_effector_path(trajs, path=None, labels=None) -> Figure:
    """The end-effector's path in the world (a 3D curve, or the x-y plane), start and end marked,
    and its displacement from the capture point against time (m)."""
    trajs, labels = _runs(trajs, labels)
    planar = trajs[0].kinematics.planar
    fig = Figure(figsize=(11, 4.6))
    ax = fig.add_subplot(1, 2, 1) if planar else fig.add_subplot(1, 2, 1, projection="3d")
    ax_t = fig.add_subplot(1, 2, 2)
    axes_names = ("x", "y") if planar else ("x", "y", "z")
    paths = [end_effector_positions(traj)[:, : len(axes_names)] for traj in trajs]
    for r, (traj, label, ee) in enumerate(zip(trajs, labels, paths)):
        style = RUN_STYLES[r % len(RUN_STYLES)]
        ax.plot(*ee.T, style, color=f"C{r % 10}", label=label)
        ax.plot(*ee[:1].T, "o", color=f"C{r % 10}", ms=5)
        ax.plot(*ee[-1:].T, "s", color=f"C{r % 10}", ms=5)
        for c, name in enumerate(axes_names):
            legend = name if len(trajs) == 1 else f"{name}, {label}" if r == 0 else label if c == 0 else None
            ax_t.plot(traj.t, ee[:, c] - ee[0, c], style, color=f"C{c}", label=legend)
    for name, setter in zip(axes_names, ("set_xlabel", "set_ylabel", "set_zlabel")):
        getattr(ax, setter)(f"{name} [m]")
    if planar:
        ax.set_aspect("equal", adjustable="datalim")
    else:  # one scale on the three axes, so that the path's shape is not distorted
        from matplotlib.ticker import MaxNLocator

        points = np.vstack(paths)
        centre = (points.max(axis=0) + points.min(axis=0)) / 2
        half = max(float(np.ptp(points, axis=0).max()) / 2, 1e-6) * 1.05
        for k, name in enumerate("xyz"):
            getattr(ax, f"set_{name}lim")(centre[k] - half, centre[k] + half)
            getattr(ax, f"{name}axis").set_major_locator(MaxNLocator(4))
        ax.set_box_aspect((1, 1, 1))  # type: ignore[arg-type]  # a 3D axes takes three
    ax.set_title("end-effector path (o: capture, s: end)", fontsize=10)
    ax.grid(True, alpha=0.3)
    ax_t.set_xlabel("time after impact [s]")
    ax_t.set_ylabel("end-effector displacement [m]")
    ax_t.set_title("from the capture point, world axes", fontsize=10)
    ax_t.grid(True, alpha=0.3)
    ax_t.legend(fontsize=7, loc="best")
    fig.tight_layout()
    return save_png(fig, path)


#: The figures `vmscap simulate --out` writes beside the coordinates (and the torques).
SIMULATION_FIGURES = ("satellite.png", "energy_momentum.png", "end_effector.png")


def write_simulation_figures(trajs, path_of, labels=None) -> list[Figure]:
    """The figures of `SIMULATION_FIGURES`, each written to `path_of(name)`."""
    kinds = (plot_satellite, plot_energy_momentum, plot_end_effector_path)
    return [kind(trajs, path_of(name), labels) for kind, name in zip(kinds, SIMULATION_FIGURES)]


# --- sweeps -----------------------------------------------------------------------------------------


def plot_sweep_errors(rows, path=None) -> Figure:
    """A sweep's mass estimates: |relative error| (%) against the controller's guessed mass and
    against the true mass, one colour per capture model; a case that failed is a red x at the
    bottom of the panel (its parameters, no estimate). A parameter the sweep did not vary has no
    panel; with neither, the error against the case number."""
    axes_of = [name for name in ("guess_mass", "mass") if any(name in r for r in rows)] or ["case"]
    fig, axes = _figure(1, len(axes_of), figsize=(6 * len(axes_of), 4.2), squeeze=False)
    captures = sorted({str(r.get("capture", "")) for r in rows})
    for ax, name in zip(axes[0], axes_of):
        ran = [r for r in rows if r.get("status") == "ok" and r.get("mass_error") is not None]
        for k, capture in enumerate(captures):
            mine = [r for r in ran if str(r.get("capture", "")) == capture]
            if mine:
                x = [float(r[name]) for r in mine]
                y = [max(100 * abs(float(r["mass_error"])), 1e-12) for r in mine]  # a log axis has no zero
                ax.plot(x, y, "o", ms=4, alpha=0.7, color=f"C{k}", label=f"{capture} capture" if capture else "estimates")
        failed = [r for r in rows if r.get("status") != "ok" and r.get(name) is not None]
        ax.set_yscale("log")
        if failed:
            floor = ax.get_ylim()[0] if ran else 1.0
            ax.plot([float(r[name]) for r in failed], [floor] * len(failed), "x", color="red", ms=6,
                    label=f"failed ({len(failed)})", clip_on=False)
        ax.set_xlabel({"guess_mass": "guessed mass in the controller [kg]", "mass": "true satellite mass [kg]",
                       "case": "case"}[name])
        ax.set_ylabel("|mass estimate error| [%]")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="best")
    fig.suptitle(f"Sweep: mass estimates of {len(rows)} cases")
    fig.tight_layout()
    return save_png(fig, path)


def plot_sweep_outcomes(summary: dict, path=None) -> Figure:
    """A sweep's cases by outcome: ran (a poor fit apart) and each cause of failure, counted."""
    good = summary["ok"] - summary["poor_fits"]
    names = ["ok", "ok, poor fit", *summary["failures"]]
    counts = [good, summary["poor_fits"], *summary["failures"].values()]
    colours = ["tab:green", "tab:olive"] + ["tab:red"] * len(summary["failures"])
    fig, ax = _figure(figsize=(7, 1.2 + 0.45 * len(names)))
    bars = ax.barh(range(len(names)), counts, color=colours)
    ax.bar_label(bars, labels=[str(c) for c in counts], padding=3, fontsize=8)
    ax.set_yticks(range(len(names)), names)
    ax.invert_yaxis()
    ax.set_xlabel("cases")
    ax.set_xlim(0, max(max(counts), 1) * 1.15)
    ax.set_title(f"Sweep outcomes: {summary['cases']} cases, {summary['failed']} failed")
    ax.grid(True, axis="x", alpha=0.3)
    fig.tight_layout()
    return save_png(fig, path)


def plot_tip_deflections(trajs, path=None, labels=None, joints=("q1", "q2"), end: str = "ee") -> Figure:
    """Flexible links: each link's tip deflection (mm) against time, the lateral offset of its end
    in the frame of its own joint (`elastic.tip_deflections`; Fig. 4.10 over a long window)."""
    from .elastic import tip_deflections

    trajs, labels = _runs(trajs, labels)
    fig, axes = _space_panels(2.4, len(joints))
    for r, (traj, label) in enumerate(zip(trajs, labels)):
        system = traj.source.system
        X = np.hstack([traj.vms_position, traj.satellite_position])
        tips = np.array([tip_deflections(system, x, tuple(joints), end) for x in X])
        for ax, k in zip(axes, range(len(joints))):
            ax.plot(traj.t, 1e3 * tips[:, k], RUN_STYLES[r % len(RUN_STYLES)], color="C0", lw=0.8, label=label)
    _finish(fig, axes, [f"link {k + 1} tip\ndeflection [mm]" for k in range(len(joints))],
            "Flexible links: tip deflections")
    return save_png(fig, path)


def plot_landscape(plan, path=None) -> Figure:
    """A capture plan's landscape (`vmscap.plan`), two panels: the objective's best over the
    self-motion against the grasp instant (the planned one marked), and along the self-motion at
    the planned instant."""
    land = plan.landscape
    fig, (a, b) = _figure(1, 2, figsize=(10, 3.8))
    feasible = np.isfinite(land.best_over_self_motion)
    a.plot(land.times[feasible], land.best_over_self_motion[feasible], "o-", ms=3, label="best over the self-motion")
    a.axvline(plan.grasp_time, color="C3", lw=1, label=f"planned t = {plan.grasp_time:.2f} s")
    a.set_xlabel("grasp instant [s]")
    unit = {"impulse": " [N s]", "base-rate": " [rad/s]", "joint-rate": " [rad/s]", "energy": " [J]"}
    a.set_ylabel(plan.objective + unit.get(plan.objective, ""))
    a.set_title("over the grasp instant")
    a.legend(fontsize=8)
    ok = np.isfinite(land.objective_over_self_motion)
    b.plot(land.self_motion[ok], land.objective_over_self_motion[ok], "o-", ms=3)
    b.set_xlabel(f"self-motion: {land.parameter}")
    b.set_title(f"at t = {plan.grasp_time:.2f} s")
    fig.tight_layout()
    return save_png(fig, path)
