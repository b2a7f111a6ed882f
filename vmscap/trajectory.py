"""The result of a simulation: a time series of the VMS, the satellite and what they conserve."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .impact import ImpactResult
from .safeio import atomic_write

SATELLITE_NAMES = ("x_O", "y_O", "theta_O")


@dataclass(frozen=True, eq=False)
class Trajectory:
    """Post-capture motion sampled at times `t` (s, from the impact).

    p, pdot: (N, n) VMS coordinates (x_b, y_b, theta0, q1, q2) and rates; psi, psidot: (N, 3) the
    satellite's (x_O, y_O, theta_O); kinetic_energy (N,); linear_momentum and angular_momentum
    (N, 3), about the world origin. `torque` (N, k) holds the actuator torques on the coordinates
    `actuated` when a controller ran.
    """

    capture: str
    t: np.ndarray
    p: np.ndarray
    pdot: np.ndarray
    psi: np.ndarray
    psidot: np.ndarray
    kinetic_energy: np.ndarray
    linear_momentum: np.ndarray
    angular_momentum: np.ndarray
    coordinate_names: tuple[str, ...]
    impact: ImpactResult | None = None
    actuated: tuple[str, ...] = ()
    torque: np.ndarray | None = None
    desired: np.ndarray | None = None
    scenario: Path | None = None  # the scenario file that made it (replay rebuilds its geometry from it)

    def actuated_index(self) -> list[int]:
        return [self.coordinate_names.index(a) for a in self.actuated]

    def peaks(self) -> dict[str, tuple[float, float]]:
        """Per actuated coordinate: (peak deviation q - q_d, time of the peak), the peak located
        between samples by a parabola through the largest sample and its neighbours."""
        out = {}
        for j, (name, i) in enumerate(zip(self.actuated, self.actuated_index())):
            dev = self.p[:, i] - self.desired[:, j]
            out[name] = find_peak(self.t, dev)
        return out

    def columns(self) -> tuple[list[str], np.ndarray]:
        """Header names and the matching (N, k) table written by `to_csv`."""
        names = ["t", *self.coordinate_names, *(f"{c}_dot" for c in self.coordinate_names)]
        names += [*SATELLITE_NAMES, *(f"{c}_dot" for c in SATELLITE_NAMES), "kinetic_energy"]
        names += [f"linear_momentum_{a}" for a in "xyz"] + [f"angular_momentum_{a}" for a in "xyz"]
        blocks = [self.t[:, None], self.p, self.pdot, self.psi, self.psidot, self.kinetic_energy[:, None],
                  self.linear_momentum, self.angular_momentum]
        if self.torque is not None:
            names += [f"torque_{c}" for c in self.actuated]
            blocks.append(self.torque)
        return names, np.hstack(blocks)

    def to_csv(self, path: str | Path) -> Path:
        """Write the trajectory as CSV with a header row naming every column (atomic write)."""
        names, table = self.columns()
        lines = [",".join(names)] + [",".join(f"{x:.17g}" for x in row) for row in table]
        return atomic_write(Path(path), "\n".join(lines) + "\n")

    def plot(self, path: str | Path) -> Path:
        """Generalized coordinates against time, as the thesis's Figs 4.2 and 4.3."""
        from .figures import plot_coordinates

        return plot_coordinates(self, path)

    def replay(self, path: str | Path, system=None, title: str = "vmscap replay") -> Path:
        """A self-contained HTML animation of this trajectory (meshcat). `system` is the scenario's
        combined model (`Scenario.system`); by default it is rebuilt from the scenario file."""
        from .replay import write_html

        if system is None:
            if self.scenario is None:
                raise ValueError("this trajectory does not know its scenario: pass system=Scenario.system")
            from .scenario import Scenario

            system = Scenario.load(self.scenario).system
        return write_html(self, system, path, title)

    def plot_torques(self, path: str | Path) -> Path:
        """The controller's torques against time (controlled runs only)."""
        from .figures import plot_torques

        if self.torque is None:
            raise ValueError("this trajectory ran without a controller: no torques to plot")
        return plot_torques(self, path)


def read_csv(path: str | Path, coordinate_names: tuple[str, ...], capture: str = "unknown") -> "Trajectory":
    """A trajectory written by `to_csv`, checked against the scenario's coordinates: the columns t,
    the coordinates, their rates, the satellite's pose and rates must all be there, t increasing."""
    from .errors import UserError
    from .safeio import read_input

    path = Path(path)
    lines = [ln for ln in read_input(path, "CSV").splitlines() if ln.strip()]
    if len(lines) < 3:
        raise UserError(f"{path}: expected a header row and at least two samples, got {len(lines)} lines")
    header = [h.strip() for h in lines[0].split(",")]
    needed = ["t", *coordinate_names, *(f"{c}_dot" for c in coordinate_names), *SATELLITE_NAMES,
              *(f"{c}_dot" for c in SATELLITE_NAMES)]
    missing = [n for n in needed if n not in header]
    if missing:
        raise UserError(f"{path}: line 1: missing column {missing[0]!r}: this trajectory does not fit the scenario "
                        f"(its VMS has coordinates {', '.join(coordinate_names)})")
    rows = []
    for k, line in enumerate(lines[1:], start=2):
        cells = line.split(",")
        if len(cells) != len(header):
            raise UserError(f"{path}: line {k}: expected {len(header)} values, got {len(cells)}")
        try:
            rows.append([float(c) for c in cells])
        except ValueError:
            raise UserError(f"{path}: line {k}: a value is not a number") from None
    table = np.array(rows)
    if not np.all(np.isfinite(table)):
        raise UserError(f"{path}: non-finite values")
    col = lambda names: table[:, [header.index(n) for n in names]]  # noqa: E731
    t = table[:, 0]
    if np.any(np.diff(t) <= 0):
        raise UserError(f"{path}: time must increase")
    optional = lambda name: table[:, header.index(name)] if name in header else np.full(len(t), np.nan)  # noqa: E731
    return Trajectory(
        capture=capture, t=t, p=col(coordinate_names), pdot=col([f"{c}_dot" for c in coordinate_names]),
        psi=col(SATELLITE_NAMES), psidot=col([f"{c}_dot" for c in SATELLITE_NAMES]),
        kinetic_energy=optional("kinetic_energy"),
        linear_momentum=np.column_stack([optional(f"linear_momentum_{a}") for a in "xyz"]),
        angular_momentum=np.column_stack([optional(f"angular_momentum_{a}") for a in "xyz"]),
        coordinate_names=tuple(coordinate_names),
    )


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
