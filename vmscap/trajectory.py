"""The result of a simulation: a time series of the VMS, the satellite and what they conserve.

A `Trajectory` holds the post-capture model's (q, v) at its sample times; the VMS's and the
satellite's states, the world-axis twists, the kinetic energy and the momenta are derived from
them on first access (a simulation that only wants the joints pays for nothing else). A trajectory
read back from a CSV file has them as columns.

CSV columns, by name (a reader finds them by name, never by position): `t`; the VMS's
configuration (`x_b, y_b, theta0, q1, q2` in the plane; `spacecraft_x ... spacecraft_qw` and the
arm's joints in space); its velocity in vmscap's one convention (the base's world-axis twist and
the joints' rates: `x_b_dot ...` in the plane, `spacecraft_vx ... spacecraft_wz` and `joint_dot`
in space); the satellite's pose and world-axis twist (`x_O, y_O, theta_O, x_O_dot, ...` or
`x_O, y_O, z_O, qx_O, ..., vx_O, ..., wz_O`); `kinetic_energy`, `linear_momentum_{x,y,z}`,
`angular_momentum_{x,y,z}`; `torque_{joint}` when a controller ran; `grasp_force_{x,y,z}`,
`grasp_moment_{x,y,z}`: the wrench the end-effector applies to the satellite (moment about its centre
of mass, world axes) where the model has a satellite body (weld, hinge).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from .config.values import as_file_name, as_options, fail
from .errors import UserError
from .impact import ImpactResult
from .kinematics import PLANE, Kinematics
from .results import frozen_arrays, plain, readonly
from .safeio import atomic_write

#: The grasp wrench's CSV columns: force, then moment about the satellite's centre of mass (world axes).
GRASP_COLUMNS = [*(f"grasp_force_{a}" for a in "xyz"), *(f"grasp_moment_{a}" for a in "xyz")]
#: What `Trajectory.plot` passes on to `figures.plot_coordinates`.
PLOT_OPTIONS = ("labels", "title")


def velocity_columns(velocity_names: tuple[str, ...], configuration_names: tuple[str, ...]) -> list[str]:
    """CSV names of velocity coordinates: `name_dot` for a one-degree-of-freedom joint's rate; a
    free-flyer's components (`name_vx`, ...) are names of their own."""
    return [n if n not in configuration_names else f"{n}_dot" for n in velocity_names]


def column_names(vms, kinematics: Kinematics, torques: bool = True, grasp: bool = True) -> list[str]:
    """Every column a trajectory CSV of this VMS may hold, in `Trajectory.columns`' order (`grasp`:
    the grasp wrench of a weld or hinge; `torques`: a controller's torque on each joint)."""
    names = ["t", *vms.coordinate_names, *velocity_columns(vms.velocity_names, vms.coordinate_names),
             *kinematics.satellite_pose_names, *kinematics.satellite_twist_names, "kinetic_energy",
             *(f"linear_momentum_{a}" for a in "xyz"), *(f"angular_momentum_{a}" for a in "xyz")]
    if grasp:
        names += GRASP_COLUMNS
    return names + [f"torque_{n}" for n in vms.joint_names] if torques else names


def check_column_names(vms, kinematics: Kinematics, where) -> None:
    """A joint's name becomes CSV column names (its angle, `_dot`, `torque_`), read back by name: it
    must hold no comma, quote or blank at its ends (nor split a `--channels` list), and no two
    columns may share a name (a joint `t` or `x_O`, or `spacecraft_x` beside a free-flyer
    `spacecraft`, would make a reader take the wrong column). One line naming the joint."""
    for name in vms.joint_names:
        if not name or name != name.strip() or any(c in name for c in ',"\'') or not name.isprintable():
            raise UserError(f"{where}: joint {name!r}: a trajectory CSV column cannot hold that name (a comma, "
                            "quote, blank end or control character); rename the joint")
    seen: set[str] = set()
    for column in column_names(vms, kinematics):
        if column in seen:
            named = [n for n in vms.joint_names if column in (n, f"{n}_dot", f"torque_{n}")]  # before a prefix
            joint = next(iter(named + [n for n in vms.joint_names if column.startswith(f"{n}_")]), column)
            raise UserError(f"{where}: joint {joint!r}: two trajectory CSV columns would be named {column!r} (a name "
                            "vmscap gives another column); rename the joint")
        seen.add(column)


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Post-capture motion sampled at times `t` (s, from the impact).

    q, v: (N, nq), (N, nv), the post-capture model's coordinates (`model_names`). Derived on
    first access: `vms_position` (N, nq_vms) and `vms_velocity` (generalized; in the plane p and
    p-dot), `vms_twist` (the base's world-axis twist and the joint rates), `satellite_position`
    (psi: (x_O, y_O, theta_O), or a free-flyer's pose) and `satellite_twist` (world axes; in the
    plane psi-dot), `kinetic_energy` (N,), `linear_momentum` and `angular_momentum` (N, 3) about the
    world origin. `torque` (N, k) holds the actuator torques on the coordinates `actuated` when a
    controller ran, `desired` (N, k) what it held them to. `limits` (a `JointLimits` of the arm's
    and the actuated joints) gives `position_spans`, `velocity_peaks`, `effort_peaks` and, for a loop whose
    `limit_mode` is "saturate", the `saturation` intervals.
    """

    capture: str
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    source: Any  # derives the states and diagnostics: a `simulate.Sampled` or a CSV's `Columns`
    coordinate_names: tuple[str, ...]  # the VMS's configuration coordinates
    velocity_names: tuple[str, ...]  # the VMS's velocity coordinates
    kinematics: Kinematics = PLANE
    impact: ImpactResult | None = None
    actuated: tuple[str, ...] = ()
    torques: Any = None  # () -> (N, k) actuator torques, computed when first asked for; None: no controller
    desired: np.ndarray | None = None
    scenario: Path | None = None  # the scenario file that made it (replay rebuilds its geometry from it)
    limits: Any = None  # the joints' `model.limits.JointLimits` (None: not known, e.g. read from CSV)
    limit_mode: str = "ignore"  # the loop's `[control] limits`

    def __post_init__(self):
        frozen_arrays(self)

    # --- derived, on first access ---

    @cached_property
    def _vms(self) -> tuple[np.ndarray, ...]:
        return tuple(readonly(x) for x in self.source.vms())

    @cached_property
    def _satellite(self) -> tuple[np.ndarray, ...]:
        return tuple(readonly(x) for x in self.source.satellite())

    @cached_property
    def _world(self) -> tuple[np.ndarray, ...]:
        return tuple(readonly(x) for x in self.source.world(*self._vms, *self._satellite))

    @cached_property
    def _diagnostics(self) -> tuple[np.ndarray, ...]:
        return tuple(readonly(x) for x in self.source.diagnostics(*self._vms, *self._satellite))

    @cached_property
    def torque(self) -> np.ndarray | None:
        """(N, k): the controller's torques on the `actuated` coordinates (None without one)."""
        return None if self.torques is None else readonly(self.torques())

    @cached_property
    def grasp_wrench(self) -> np.ndarray | None:
        """(N, 6): the wrench the end-effector applies to the satellite, force (N) then moment
        about the satellite's centre of mass (N m), world axes; None where the model has no
        satellite body (the thesis's pinv map) or a CSV holds no such columns."""
        grasp = getattr(self.source, "grasp", None)
        wrench = None if grasp is None else grasp(self.torque)
        return None if wrench is None else readonly(wrench)

    @property
    def grasp_force(self) -> np.ndarray | None:
        """(N, 3): the force the end-effector applies to the satellite (N, world axes); None for pinv."""
        return None if self.grasp_wrench is None else self.grasp_wrench[:, :3]

    @property
    def grasp_moment(self) -> np.ndarray | None:
        """(N, 3): the moment it applies about the satellite's centre of mass (N m, world axes)."""
        return None if self.grasp_wrench is None else self.grasp_wrench[:, 3:]

    def peak_grasp(self) -> tuple[float, float] | None:
        """The largest |force| (N) and |moment| (N m) at the grasp over the samples."""
        wrench = self.grasp_wrench
        if wrench is None:
            return None
        return float(np.linalg.norm(wrench[:, :3], axis=1).max()), float(np.linalg.norm(wrench[:, 3:], axis=1).max())

    @property
    def vms_position(self) -> np.ndarray:
        """(N, nq_vms): the VMS's configuration at each sample (in the plane p)."""
        return self._vms[0]

    @property
    def vms_velocity(self) -> np.ndarray:
        """(N, nv_vms): the VMS's generalized velocity (in the plane p-dot; a free-flyer's LOCAL one)."""
        return self._vms[1]

    @property
    def satellite_position(self) -> np.ndarray:
        """The satellite's configuration at each sample (in the plane psi; a free-flyer's pose)."""
        return self._satellite[0]

    @property
    def satellite_velocity(self) -> np.ndarray:
        """The satellite's generalized velocity (a free-flyer's LOCAL one); see `satellite_twist`."""
        return self._satellite[1]

    @property
    def vms_twist(self) -> np.ndarray:
        """The base's world-axis twist and the joints' rates at each sample."""
        return self._world[0]

    @property
    def satellite_twist(self) -> np.ndarray:
        """The satellite's world-axis twist at each sample (in the plane psi-dot)."""
        return self._world[1]

    @property
    def kinetic_energy(self) -> np.ndarray:
        """(N,): the kinetic energy of VMS and satellite (J)."""
        return self._diagnostics[0]

    @property
    def linear_momentum(self) -> np.ndarray:
        """(N, 3): the total linear momentum (N s)."""
        return self._diagnostics[1]

    @property
    def angular_momentum(self) -> np.ndarray:
        """(N, 3): the total angular momentum about the world origin (N m s)."""
        return self._diagnostics[2]

    # the plane's names, as the thesis writes them
    p = vms_position
    pdot = vms_velocity
    psi = satellite_position

    @property
    def psidot(self) -> np.ndarray:
        """The thesis's psi-dot: the satellite's world-axis twist (`satellite_twist`)."""
        return self.satellite_twist

    # --- against the joints' limits (`vmscap.saturation`) ---

    def position_spans(self) -> dict:
        """Per joint of `limits`: the range its position swept (rad or m) against its position limits
        (the start is checked before the impact, `Scenario.check_joint_limits`; the motion is not)."""
        from .saturation import spans

        if self.limits is None:
            return {}
        columns = [self.coordinate_names.index(n) for n in self.limits.names]
        return spans(self.vms_position[:, columns], self.limits.names, self.limits.lower, self.limits.upper)

    def velocity_peaks(self) -> dict:
        """Per joint of `limits`: the peak |rate| (rad/s or m/s), when, against its velocity limit."""
        from .saturation import peaks

        if self.limits is None:
            return {}
        columns = [self.velocity_names.index(n) for n in self.limits.names]
        return peaks(self.t, self.vms_twist[:, columns], self.limits.names, self.limits.velocity)

    def effort_peaks(self) -> dict:
        """Per actuated joint: the peak |torque| (N m or N), when, against its effort limit."""
        from .saturation import limits_of, peaks

        if self.limits is None or self.torque is None:
            return {}
        return peaks(self.t, self.torque, self.actuated, limits_of(self.limits, self.actuated).effort)

    @property
    def saturation(self) -> dict[str, list[list[float]]] | None:
        """Per actuated joint with an effort limit: the [t_start, t_end] intervals (at the output
        samples) where a saturating loop held its torque at the limit; None unless it saturated."""
        from .saturation import limits_of, saturated

        if self.limit_mode != "saturate" or self.limits is None or self.torque is None:
            return None
        return saturated(self.t, self.torque, self.actuated, limits_of(self.limits, self.actuated).effort)

    def limit_warning(self) -> str | None:
        """One line naming every position, velocity or effort limit the run exceeded (None: it kept
        within all)."""
        from .saturation import warning

        return warning(self.velocity_peaks(), self.effort_peaks(), self.position_spans())

    # --- views ---

    def actuated_index(self) -> list[int]:
        """The actuated coordinates' columns in `vms_position`."""
        return [self.coordinate_names.index(a) for a in self.actuated]

    def peaks(self) -> dict[str, tuple[float, float]]:
        """Per actuated coordinate: (peak deviation q - q_d, time of the peak), the peak located
        between samples where a local cubic spline's derivative vanishes."""
        out: dict[str, tuple[float, float]] = {}
        if self.desired is None:
            return out
        for j, (name, i) in enumerate(zip(self.actuated, self.actuated_index())):
            out[name] = find_peak(self.t, self.p[:, i] - self.desired[:, j])
        return out

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Header names and the matching (N, k) table written by `to_csv`."""
        names = column_names(self, self.kinematics, torques=False, grasp=False)
        blocks = [self.t[:, None], self.vms_position, self.vms_twist, self.satellite_position, self.satellite_twist,
                  self.kinetic_energy[:, None], self.linear_momentum, self.angular_momentum]
        if self.grasp_wrench is not None:
            names += GRASP_COLUMNS
            blocks.append(self.grasp_wrench)
        if self.torque is not None:  # last: readers of older files find the torques at the end
            names += [f"torque_{c}" for c in self.actuated]
            blocks.append(self.torque)
        return names, np.hstack(blocks)

    def to_csv(self, path: str | Path) -> Path:
        """Write the trajectory as CSV with a header row naming every column (atomic write)."""
        path = as_file_name(None, "path", path)
        names, table = self.columns()
        lines = [",".join(names)] + [",".join(f"{x:.17g}" for x in row) for row in table]
        return atomic_write(path, "\n".join(lines) + "\n")

    def to_parquet(self, path: str | Path) -> Path:
        """Write the trajectory as Parquet, the CSV's columns as float64 (atomic write): a long
        run's table, read back bit for bit."""
        from .tables import write_array

        return write_array(as_file_name(None, "path", path), *self.columns())

    def to_dict(self) -> dict:
        """The `vmscap simulate --json` summary: final states (the one twist convention), energy,
        and per actuated coordinate the peak deviation and its time."""
        out: dict = {
            "t_final": float(self.t[-1]),
            "coordinates": list(self.coordinate_names),
            "final_vms_position": plain(self.vms_position[-1]),
            "final_vms_velocity": plain(self.vms_twist[-1]),
            "final_satellite_position": plain(self.satellite_position[-1]),
            "final_satellite_velocity": plain(self.satellite_twist[-1]),
            "kinetic_energy": {"initial": float(self.kinetic_energy[0]), "final": float(self.kinetic_energy[-1])},
        }
        peak = self.peak_grasp()
        if peak is not None:
            out["peak_grasp_force"], out["peak_grasp_moment"] = peak
        if self.torques is not None:
            peaks = self.peaks()
            out["peak_deviation"] = {name: dev for name, (dev, _) in peaks.items()}
            out["peak_time"] = {name: t for name, (_, t) in peaks.items()}
        if self.limits is not None:
            out["position_limits"] = {name: r.to_dict() for name, r in self.position_spans().items()}
            out["velocity_limits"] = {name: p.to_dict() for name, p in self.velocity_peaks().items()}
            if self.torque is not None:
                out["effort_limits"] = {name: p.to_dict() for name, p in self.effort_peaks().items()}
            if self.saturation is not None:
                out["saturation"] = self.saturation
        return out

    def plot(self, path: str | Path | None = None, **options):
        """The coordinates against time (Figs 4.2, 4.3): the figure, written to `path` if given."""
        from .figures import plot_coordinates

        path = None if path is None else as_file_name(None, "path", path)
        return plot_coordinates(self, path, **_plot_options("plot", options, PLOT_OPTIONS))

    def plot_grasp(self, path: str | Path | None = None, **options):
        """The grasp wrench (force, moment about the satellite's centre of mass) against time."""
        from .figures import plot_grasp

        if self.grasp_wrench is None:
            raise UserError("this trajectory has no grasp wrench (the pinv map has no satellite body)")
        path = None if path is None else as_file_name(None, "path", path)
        return plot_grasp(self, path, **_plot_options("plot_grasp", options, ("labels", "limits")))

    def plot_torques(self, path: str | Path | None = None, **options):
        """The controller's torques against time (controlled runs only)."""
        from .figures import plot_torques

        if self.torques is None:
            raise UserError("this trajectory ran without a controller: no torques to plot")
        path = None if path is None else as_file_name(None, "path", path)
        return plot_torques(self, path, **_plot_options("plot_torques", options, ("labels",)))

    def replay(self, path: str | Path, title: str = "vmscap replay") -> Path:
        """A self-contained HTML animation of this trajectory (meshcat), with the geometry of the
        scenario's combined model that made it."""
        from .replay import write_html

        path = as_file_name(None, "path", path)
        if not isinstance(title, str):
            fail(None, "title", title, "expected a string")
        return write_html(self, self.source.system, path, title)


def _plot_options(key: str, options: dict, allowed) -> dict:
    """A plot's options, checked: known ones, `labels` one string for the one run, `title` a string."""
    as_options(None, key, options, allowed)
    labels, title = options.get("labels"), options.get("title")
    if labels is not None and (not isinstance(labels, (list, tuple)) or len(labels) != 1
                               or not all(isinstance(x, str) for x in labels)):
        fail(None, f"{key}(labels=...)", labels, "expected a list of one string (one run)")
    if "title" in options and not isinstance(title, str):
        fail(None, f"{key}(title=...)", title, "expected a string")
    return options


class Columns:
    """The states of a trajectory read from CSV: its columns, converted back to generalized
    velocities where the model needs them (a free-flyer's LOCAL ones)."""

    def __init__(self, system, P, W_vms, Psi, W_sat, diagnostics=None, grasp=None):
        self.system = system
        self.P, self.W_vms, self.Psi, self.W_sat, self._diagnostics = P, W_vms, Psi, W_sat, diagnostics
        self._grasp = grasp

    def grasp(self, torque=None):
        return self._grasp

    def vms(self):
        return self.P, self.generalized()[0]

    def satellite(self):
        return self.Psi, self.generalized()[1]

    def generalized(self):
        X, W = np.hstack([self.P, self.Psi]), np.hstack([self.W_vms, self.W_sat])
        return self.system.split(self.system.local_velocity(X, W))

    def world(self, *_):
        return self.W_vms, self.W_sat

    def diagnostics(self, P, Pdot, Psi, Psidot):
        if self._diagnostics is not None:
            return self._diagnostics
        return energy_and_momenta(self.system, np.hstack([P, Psi]), np.hstack([Pdot, Psidot]))


def energy_and_momenta(system, X, Xdot) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Kinetic energy (N,), linear and angular momentum about the world origin (N, 3) of rows of
    the combined model's states."""
    return system.energy_and_momenta_many(X, Xdot)


def find_peak(t: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """(value, time) of the largest |y|, located between samples where the derivative of a local
    cubic spline (seven samples around the largest) vanishes."""
    from scipy.interpolate import CubicSpline

    k = int(np.argmax(np.abs(y)))
    lo, hi = max(k - 3, 0), min(k + 4, len(y))
    if hi - lo < 4:
        return float(y[k]), float(t[k])
    spline = CubicSpline(t[lo:hi], y[lo:hi])
    roots = [r for r in spline.derivative().roots(extrapolate=False) if t[max(k - 1, 0)] <= r <= t[min(k + 1, len(t) - 1)]]
    if not roots:
        return float(y[k]), float(t[k])
    best = max(roots, key=lambda r: abs(spline(r)))
    return float(spline(best)), float(best)


def needed_columns(scenario) -> list[str]:
    """The columns a trajectory table of this scenario must have (`read_csv` finds them by name)."""
    vms, kin = scenario.vms, scenario.kinematics
    return ["t", *vms.coordinate_names, *velocity_columns(vms.velocity_names, vms.coordinate_names),
            *kin.satellite_pose_names, *kin.satellite_twist_names]


def read_header(path: str | Path) -> list[str]:
    """The column names of a trajectory table (a CSV's first line, a Parquet file's schema)."""
    from .safeio import read_input

    if Path(path).suffix.lower() == ".parquet":
        from .tables import read

        return list(read(path))
    text = read_input(Path(path), "CSV")
    return [h.strip() for h in text.split("\n", 1)[0].split(",")]


def _csv_table(path: Path) -> tuple[list[str], np.ndarray]:
    from .errors import UserError
    from .safeio import read_input

    lines = [ln for ln in read_input(path, "CSV").splitlines() if ln.strip()]
    if len(lines) < 3:
        raise UserError(f"{path}: expected a header row and at least two samples, got {len(lines)} lines")
    header = [h.strip() for h in lines[0].split(",")]
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raise UserError(f"{path}: line {k}: expected {len(header)} values, got {len(cells)}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise UserError(f"{path}: line {k}: a value is not a number") from None
    return header, np.array(rows)


def _parquet(path: Path) -> tuple[list[str], np.ndarray]:
    from .errors import UserError
    from .tables import read_array

    header, table = read_array(path)
    if len(table) < 2:
        raise UserError(f"{path}: expected at least two samples, got {len(table)}")
    return header, table


def read_csv(path: str | Path, scenario) -> Trajectory:
    """A trajectory written by `to_csv` (or `to_parquet`: a `.parquet` path), its columns found by
    name and checked against the scenario's: t (finite, strictly increasing), the VMS's coordinates
    and rates, the satellite's pose and twist must be there; energy and momenta are recomputed when
    missing."""
    from .errors import UserError

    path = as_file_name(None, "path", path)
    if not all(hasattr(scenario, a) for a in ("vms", "kinematics", "system")):
        fail(None, "scenario", scenario, "expected a Scenario")
    if path.suffix.lower() == ".parquet":
        header, table = _parquet(path)
    else:
        header, table = _csv_table(path)
    vms, kin = scenario.vms, scenario.kinematics
    vel = velocity_columns(vms.velocity_names, vms.coordinate_names)
    needed = needed_columns(scenario)
    missing = [n for n in needed if n not in header]
    if missing:
        raise UserError(f"{path}: line 1: missing column {missing[0]!r}: this trajectory is not this scenario's "
                        f"(its VMS has coordinates {', '.join(vms.coordinate_names)})")
    bad = np.argwhere(~np.isfinite(table))
    if bad.size:
        raise UserError(f"{path}: line {bad[0][0] + 2}: column {header[bad[0][1]]} is not finite")
    col = lambda names: table[:, [header.index(n) for n in names]]  # noqa: E731
    t = table[:, header.index("t")]
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise UserError(f"{path}: line {k + 3}: t = {t[k + 1]:g} after t = {t[k]:g}: time must increase")
    diag_names = ["kinetic_energy", *(f"{m}_momentum_{a}" for m in ("linear", "angular") for a in "xyz")]
    diagnostics = None
    if all(n in header for n in diag_names):
        d = col(diag_names)
        diagnostics = (d[:, 0], d[:, 1:4], d[:, 4:7])
    grasp = col(GRASP_COLUMNS) if all(n in header for n in GRASP_COLUMNS) else None
    P, Psi = col(vms.coordinate_names), col(kin.satellite_pose_names)
    if not kin.planar:  # unit quaternions, whatever the file's rounding
        P, Psi = vms.normalize(P), scenario.satellite.normalize(Psi)
    source = Columns(scenario.system, P, col(vel), Psi, col(kin.satellite_twist_names), diagnostics, grasp)
    return Trajectory(capture="unknown", t=t, q=np.hstack([P, Psi]), v=np.hstack(source.generalized()), source=source,
                      coordinate_names=vms.coordinate_names, velocity_names=vms.velocity_names, kinematics=kin,
                      scenario=scenario.spec.path)
