"""Pose measurements of the target: simulated from a scenario (seeded noise) or read from a CSV.

A sample is the satellite link frame's pose at time t: position (m, world) and attitude (a unit
quaternion x, y, z, w; in the plane the angle theta). Columns are named as a `vmscap simulate`
trajectory CSV names the satellite's pose (`x_O, y_O, z_O, qx_O, qy_O, qz_O, qw_O`, or
`x_O, y_O, theta_O`), so that such a file will do; other columns are ignored by name.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..config.spec import MAX_DURATION, MAX_SAMPLES
from ..config.values import as_count, as_file_name, as_float, as_vector, fail
from ..errors import UserError
from ..kinematics import quaternion_of, rotation_of
from ..results import frozen_arrays
from ..safeio import atomic_write, read_csv_rows
from ..simulate import integrate
from . import so3

#: The fewest samples an estimate takes: 20 parameters (attitude, rates, ratios, centre of mass,
#: its velocity and offset) from 6 numbers a sample, with room for the noise.
MIN_SAMPLES = 10
#: Measured poses: the closest samples (s) and the farthest position from the origin (m) a file may hold.
MIN_STEP = 1e-6
MAX_DISTANCE = 1e6


@dataclass(frozen=True, eq=False)
class PoseMeasurements:
    """Poses of the satellite's link frame at times `t` (s, increasing): `position` (N, 3) world,
    `rotation` (N, 3, 3) world <- body. `noise`: the (position m, attitude rad) standard
    deviations, when known (simulated); `truth`: the simulated target's state, when simulated."""

    t: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    planar: bool = False
    noise: tuple[float, float] | None = None
    source: str = "simulated"

    def __post_init__(self):
        frozen_arrays(self)

    def columns(self) -> tuple[list[str], np.ndarray]:
        if self.planar:
            angle = np.arctan2(self.rotation[:, 1, 0], self.rotation[:, 0, 0])
            return ["t", "x_O", "y_O", "theta_O"], np.column_stack([self.t, self.position[:, :2], np.unwrap(angle)])
        quat = np.array([quaternion_of(R) for R in self.rotation])
        return (["t", "x_O", "y_O", "z_O", "qx_O", "qy_O", "qz_O", "qw_O"],
                np.column_stack([self.t, self.position, quat]))

    def to_csv(self, path) -> Path:
        names, table = self.columns()
        rows = [",".join(names)] + [",".join(f"{x:.17g}" for x in row) for row in table]
        return atomic_write(Path(path), "\n".join(rows) + "\n")


def check_noise(noise) -> tuple[float, float]:
    """(position, attitude) standard deviations, each finite and >= 0."""
    what = "expected two numbers >= 0: position (m), attitude (rad)"
    if not isinstance(noise, (list, tuple, np.ndarray)):
        fail(None, "--noise", noise, what)
    if len(noise) != 2:
        fail(None, "--noise", list(noise), what)
    pair = tuple(as_float(None, f"--noise[{i}]", x, nonnegative=True) for i, x in enumerate(noise))
    return pair[0], pair[1]


def simulate_poses(scenario, window: tuple[float, float], rate: float = 10.0, noise=(0.0, 0.0),
                   seed: int | None = None) -> PoseMeasurements:
    """The satellite's poses over `window` (s from the scenario's capture instant) at `rate` (Hz),
    with white noise: N(0, sigma_p^2) on each position axis, R exp([d]x) with d ~ N(0, sigma_a^2 I)
    on the attitude. The truth is vmscap's own free-flyer dynamics (Pinocchio's ABA, torque-free,
    integrated by DOP853), not the estimator's Euler equations."""
    sigma_p, sigma_a = check_noise(noise)
    t0, t1 = as_vector(None, "--measure", window, 2, " (T0, T1: s)")
    rate = as_float(None, "--rate", rate)
    if seed is not None:
        as_count(None, "--seed", seed, 0, 2**63 - 1)
    if not (0 <= t0 < t1 <= MAX_DURATION) or not rate > 0:
        raise UserError(f"measurement window {t0:g},{t1:g} s at {rate:g} Hz: expected 0 <= T0 < T1 <= "
                        f"{MAX_DURATION:g} and a rate > 0")
    count = (t1 - t0) * rate
    n = int(math.floor(count + 1e-9)) + 1 if count <= MAX_SAMPLES else MAX_SAMPLES + 1  # inf: no int()
    if not MIN_SAMPLES <= n <= MAX_SAMPLES:
        raise UserError(f"measurement window {t0:g},{t1:g} s at {rate:g} Hz gives {count + 1:.6g} samples; "
                        f"expected at least {MIN_SAMPLES} and at most {MAX_SAMPLES}")
    times = t0 + np.arange(n) / rate
    sat, kin = scenario.satellite, scenario.kinematics
    grid = times if t0 == 0.0 else np.concatenate([[0.0], times])
    _, Q, _ = integrate(sat, scenario.psi0, scenario.psidot0, grid, 1e-12, 1e-14)
    Q = Q[len(grid) - n:]
    position = np.zeros((n, 3))
    rotation = np.empty((n, 3, 3))
    for i, q in enumerate(Q):
        rotation[i] = kin.rotation(q)
        position[i, : 2 if kin.planar else 3] = q[:2] if kin.planar else q[:3]
    rng = np.random.default_rng(seed)
    if sigma_p > 0:
        position[:, : 2 if kin.planar else 3] += rng.normal(0.0, sigma_p, (n, 2 if kin.planar else 3))
    if sigma_a > 0:
        if kin.planar:
            d = rng.normal(0.0, sigma_a, n)
            rotation = np.array([R @ so3.exp([0.0, 0.0, a]) for R, a in zip(rotation, d)])
        else:
            rotation = np.array([R @ so3.exp(d) for R, d in zip(rotation, rng.normal(0.0, sigma_a, (n, 3)))])
    return PoseMeasurements(times, position, rotation, kin.planar, (sigma_p, sigma_a))


def read_poses(path, kinematics) -> PoseMeasurements:
    """Pose measurements from a CSV with a header row naming its columns: t and the satellite's
    pose (`x_O, y_O, z_O, qx_O, qy_O, qz_O, qw_O`; the plane's `x_O, y_O, theta_O`), in any order;
    other columns are ignored. t in seconds from the scenario's capture instant, increasing."""
    path = as_file_name(None, "path", path)
    header, rows = read_csv_rows(path, "a header row naming t and the satellite's pose")
    wanted = ["t", *kinematics.satellite_pose_names]
    missing = [w for w in wanted if w not in header]
    if missing:
        raise UserError(f"{path}: line 1: no column {missing[0]!r}; expected {', '.join(wanted)} (any order)")
    if len(set(header)) != len(header):
        raise UserError(f"{path}: line 1: a column is named twice")
    index = [header.index(w) for w in wanted]
    table = np.empty((len(rows), len(wanted)))
    for lineno, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise UserError(f"{path}: line {lineno}: expected {len(header)} values, got {len(row)}")
        for k, i in enumerate(index):
            try:
                table[lineno - 2, k] = x = float(row[i])
            except ValueError:
                raise UserError(f"{path}: line {lineno}: column {wanted[k]} = {row[i].strip()[:30]!r}: "
                                "expected a number") from None
            if not math.isfinite(x):
                raise UserError(f"{path}: line {lineno}: column {wanted[k]} = {row[i].strip()!r}: expected a finite number")
    if len(table) < MIN_SAMPLES:
        raise UserError(f"{path}: {len(table)} samples; expected at least {MIN_SAMPLES}")
    t = table[:, 0]
    if np.any(np.diff(t) <= 0):
        k = int(np.argmax(np.diff(t) <= 0))
        raise UserError(f"{path}: line {k + 3}: t = {t[k + 1]:g} after t = {t[k]:g}: time must increase")
    if t[0] < 0:
        raise UserError(f"{path}: line 2: t = {t[0]:g}: measurements start at or after the capture instant, t = 0")
    # bounds the fit's arithmetic needs (times of 1e300 s broke its sums; steps of 1e-300 s, rates
    # that overflow, hung it), far beyond any real pose sensor's
    late = np.flatnonzero(t > MAX_DURATION)
    if len(late):
        raise UserError(f"{path}: line {late[0] + 2}: t = {t[late[0]]:g}: expected at most {MAX_DURATION:g} s")
    fast = np.flatnonzero(np.diff(t) < MIN_STEP)
    if len(fast):
        k = fast[0]
        raise UserError(f"{path}: line {k + 3}: t = {float(t[k + 1])!r} after t = {float(t[k])!r}: samples closer than "
                        f"{MIN_STEP:g} s (a pose sensor at more than {1 / MIN_STEP:g} Hz)")
    far = np.flatnonzero(np.abs(table[:, 1:1 + (2 if kinematics.planar else 3)]).max(axis=1) > MAX_DISTANCE)
    if len(far):
        raise UserError(f"{path}: line {far[0] + 2}: the satellite's position is more than {MAX_DISTANCE:g} m from "
                        "the world's origin: no arm reaches it (and the fit's sums would lose every digit)")
    position = np.zeros((len(t), 3))
    if kinematics.planar:
        position[:, :2] = table[:, 1:3]
        rotation = np.array([kinematics.rotation(np.array([0.0, 0.0, a])) for a in table[:, 3]])
    else:
        position[:] = table[:, 1:4]
        quat = table[:, 4:8]
        norm = np.linalg.norm(quat, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
        if len(bad):
            raise UserError(f"{path}: line {bad[0] + 2}: the quaternion qx_O..qw_O has norm {norm[bad[0]]:.6g}; "
                            "expected a unit quaternion")
        rotation = rotation_of(quat / norm[:, None])
    return PoseMeasurements(t, position, rotation, kinematics.planar, None, str(path))
