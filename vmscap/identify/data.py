"""Measurements after the capture: joint angles q(t), simulated or read from a CSV file.

The time origin is the impact: the first sample is at t = 0, in the capture configuration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from ..config import ControlSpec, as_count, as_float
from ..errors import ScenarioError, UserError
from ..results import frozen_arrays
from ..safeio import atomic_write, read_csv_rows
from ..scenario import check_mass
from ..trajectory import column_names

#: The fewest samples a file may hold: enough for a rate at t = 0 and a fit.
MIN_SAMPLES = 20


@dataclass(frozen=True, eq=False)
class Measurements:
    """Sampled channels (VMS coordinate names, e.g. ("q1", "q2")) at times t (s since the impact)."""

    t: np.ndarray
    names: tuple[str, ...]
    values: np.ndarray  # (N, k)
    source: str = "simulated"
    noise: float | None = None  # the standard deviation that was added, when simulated
    truth: dict | None = None  # true mass and velocity, when simulated

    def __post_init__(self):
        frozen_arrays(self)

    def to_dict(self) -> dict:
        """JSON-ready: times, channel names and values, source, noise, truth."""
        return {"t": self.t.tolist(), "names": list(self.names), "values": self.values.tolist(), "source": self.source,
                "noise": self.noise, "truth": self.truth}

    def channel(self, name: str) -> np.ndarray:
        """The samples (N,) of one channel, by name."""
        return self.values[:, self.names.index(name)]

    def to_csv(self, path) -> Path:
        """Write `t,channel,...` CSV (the format `read_csv` and `--data` read), atomically."""
        rows = [",".join(("t", *self.names))]
        rows += [",".join(f"{x:.17g}" for x in (ti, *row)) for ti, row in zip(self.t, self.values)]
        return atomic_write(Path(path), "\n".join(rows) + "\n")


def simulate_measurements(scenario, guess_mass: float, *, channels=None, noise: float = 0.0, seed: int | None = None,
                          capture: str | None = None, control: ControlSpec | None = None, times=None) -> Measurements:
    """Joint angles after a capture: the plant with the scenario's (true) mass, the controller with
    `guess_mass`, optional white noise N(0, noise^2) with a seed (the thesis: 0.005 rad, Fig. 5.3).

    channels: VMS coordinates to measure (default: the actuated ones that are not the base's).
    """
    control = controller_with_guess(scenario, guess_mass, control)
    names = resolve_channels(scenario, channels) if channels is not None else default_channels(scenario, control)
    noise = check_noise(noise)
    if seed is not None:
        try:
            as_count(None, "seed", seed, 0, 2**63 - 1)
        except ScenarioError as exc:
            raise UserError(str(exc)) from None
    run = scenario.run(times=times, capture=capture, control=control)
    return measure(scenario, run.model, run.t, run.q, run.v, names, noise, seed)


def measure(scenario, dynamics, t, Q, V, names, noise: float = 0.0, seed: int | None = None) -> Measurements:
    """The channels `names` of a simulated post-capture motion (Q, V in the model's coordinates),
    with white noise N(0, noise^2) of the given seed."""
    index = [scenario.vms.coordinate_names.index(n) for n in names]
    values = np.array(dynamics.vms_state(Q, V)[0][:, index])
    if noise > 0:
        values = values + np.random.default_rng(seed).normal(0.0, noise, values.shape)
    truth = {"mass": scenario.satellite.mass, "satellite_velocity": scenario.satellite_twist.tolist()}
    if not scenario.kinematics.planar:
        truth.update(scenario.satellite.inertia.to_dict())
    return Measurements(t, tuple(names), values, "simulated", noise, truth)


def controller_with_guess(scenario, guess_mass: float, control: ControlSpec | None = None,
                          key: str = "--guess-mass") -> ControlSpec:
    """The controller that ran (default: the scenario's [control]) holding the guessed mass (`key`
    names it in messages)."""
    control = control or scenario.spec.control
    if control is None:
        raise UserError(f"{scenario.spec.path}: identification needs the controller that ran: add a [control] table")
    guess = check_guess(guess_mass, key)
    check_mass(None, key, guess, scenario.vms.total_mass)
    return replace(control, guess_mass=guess)


def default_channels(scenario, control: ControlSpec) -> tuple[str, ...]:
    """The actuated arm joints: what a robot's encoders measure."""
    base = scenario.vms.base_names
    return tuple(a for a in scenario.actuated(control) if a not in base)


def resolve_channels(scenario, names) -> tuple[str, ...]:
    """Measurement channels checked against the scenario's VMS coordinates: at least one, each a
    configuration coordinate (not a rate, a torque or the satellite's), none twice."""
    known = scenario.vms.coordinate_names
    names = (names,) if isinstance(names, str) else tuple(names)
    if not names:
        raise UserError(f"no measurement channel given; expected some of {', '.join(known)}")
    for n in names:
        if not isinstance(n, str) or n not in known:
            raise UserError(f"measurement channel {n!r} is not a VMS coordinate; expected some of {', '.join(known)}")
    twice = next((n for i, n in enumerate(names) if n in names[:i]), None)
    if twice is not None:
        raise UserError(f"measurement channel {twice!r} is named twice in {','.join(names)}; name each once")
    return names


#: A joint moved if its largest excursion exceeds this many times max(noise level, resolution):
#: noise alone, over a thousand samples, reaches about 4.6 sigma from the first one (`estimate`);
#: a channel's first sample may lie this many times its noise off the capture configuration.
MOTION_FACTOR = 6.0

#: How far (rad or m) a channel's first sample may lie from the scenario's capture configuration
#: (besides MOTION_FACTOR times its noise): a few degrees; data of another capture (another arm
#: configuration) are further off, and fitted to this one's model give a confident wrong mass.
CAPTURE_TOLERANCE = 0.05


def check_capture_state(scenario, meas: Measurements) -> None:
    """Refuse measurements whose first sample (the impact, t = 0) is not the scenario's capture
    configuration: each channel within CAPTURE_TOLERANCE, or MOTION_FACTOR times its noise."""
    names = scenario.vms.coordinate_names
    for j, n in enumerate(meas.names):
        y = meas.values[:, j]
        expected = float(scenario.p0[names.index(n)])
        allowed = max(CAPTURE_TOLERANCE, MOTION_FACTOR * noise_level(y[:, None]))
        if not abs(y[0] - expected) <= allowed:
            raise UserError(f"{meas.source}: the first sample's {n} = {y[0]:.6g} is {abs(y[0] - expected):.3g} from "
                            f"the scenario's capture configuration ({n} = {expected:.6g}, allowed {allowed:.3g}): "
                            "data of another capture? the fit would model this one's")


def check_noise(noise) -> float:
    """The standard deviation of simulated noise: a finite number >= 0."""
    try:
        return as_float(None, "noise", noise, nonnegative=True)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None


def read_csv(path: str | Path, scenario=None, channels=None, control: ControlSpec | None = None) -> Measurements:
    """A user's measurements: header `t,q1,q2,...` (VMS configuration coordinates), t from 0,
    increasing. A `vmscap simulate` trajectory CSV will do: its other columns (rates, the
    satellite, energy, momenta, torques) are ignored, by name. `channels` picks some columns;
    without, a scenario's are the actuated arm joints (`default_channels`, of `control` or the
    scenario's [control]), as a robot's encoders measure them, not every coordinate the file has."""
    path = Path(path)
    header, rows = read_csv_rows(path, "a header row t,q1,q2,... and samples")
    if header[0] != "t":
        raise UserError(f"{path}: line 1: expected a header row starting with 't' (e.g. t,q1,q2), got {','.join(header)[:60]!r}")
    names = tuple(header[1:])
    if not names:
        raise UserError(f"{path}: line 1: the header names no channel after 't'")
    if len(set(header)) != len(header):
        raise UserError(f"{path}: line 1: a column is named twice in {','.join(header)[:80]!r}")
    keep = list(range(len(header)))
    if scenario is not None:
        known = scenario.vms.coordinate_names
        ignored = set(trajectory_columns(scenario)) - set(known)
        for n in names:
            if n not in known and n not in ignored:
                raise UserError(f"{path}: line 1: column {n!r} is not a VMS coordinate; expected some of "
                                f"{', '.join(known)}")
        control = control or scenario.spec.control
        if channels is not None:
            wanted = list(resolve_channels(scenario, channels))
        elif control is not None:
            wanted = list(default_channels(scenario, control))
            for n in wanted:
                if n not in names:
                    raise UserError(f"{path}: line 1: no column {n!r}: the default channels are the actuated arm "
                                    f"joints ({', '.join(wanted)}); give --channels to use the file's "
                                    f"{', '.join(c for c in names if c in known) or 'none'}")
        else:
            wanted = [n for n in names if n in known]
        for n in wanted:
            if n not in names:
                raise UserError(f"{path}: line 1: no column {n!r} (its columns: {', '.join(names)})")
        keep = [0, *(header.index(n) for n in wanted)]
    data = []
    for lineno, row in enumerate(rows, start=2):
        if len(row) != len(header):
            raise UserError(f"{path}: line {lineno}: expected {len(header)} values, got {len(row)}")
        values = []
        for name, cell in zip(header, row):
            try:
                x = float(cell)
            except ValueError:
                raise UserError(f"{path}: line {lineno}: column {name} = {cell.strip()[:30]!r}: expected a number") from None
            if not math.isfinite(x):
                raise UserError(f"{path}: line {lineno}: column {name} = {cell.strip()!r}: expected a finite number")
            values.append(x)
        data.append(values)
    if len(data) < MIN_SAMPLES:
        raise UserError(f"{path}: {len(data)} samples; expected at least {MIN_SAMPLES}")
    table = np.array(data)[:, keep]
    names = tuple(header[i] for i in keep[1:])
    t = table[:, 0]
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0))
        raise UserError(f"{path}: line {k + 3}: t = {t[k + 1]:g} after t = {t[k]:g}: time must increase")
    if abs(t[0]) > 1e-9 * max(1.0, t[-1]):
        raise UserError(f"{path}: line 2: t = {t[0]:g}: the first sample must be at the impact, t = 0")
    return Measurements(t - t[0], names, table[:, 1:], str(path))


def trajectory_columns(scenario) -> list[str]:
    """Every column a `vmscap simulate` trajectory CSV of this scenario may hold."""
    return column_names(scenario.vms, scenario.kinematics)


def check_guess(guess_mass, key: str = "--guess-mass") -> float:
    """The controller's guessed mass: a finite number > 0."""
    try:
        return as_float(None, key, guess_mass, positive=True)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None


def initial_rates(t: np.ndarray, values: np.ndarray, points: int = 11, degree: int = 4) -> np.ndarray:
    """Rates at t = 0 of each column: derivative of a least-squares polynomial through the first
    samples (the post-impact velocities the thesis reads off the data, §5.1.2, §5.3)."""
    n = min(points, len(t))
    tau = t[:n] / t[n - 1]
    coeffs = np.polynomial.polynomial.polyfit(tau, values[:n], min(degree, n - 2))
    return coeffs[1] / t[n - 1]


def noise_level(values: np.ndarray) -> float:
    """Robust estimate of white measurement noise: MAD of fourth differences (smooth motion has
    almost none), scaled for a Gaussian (var of the 4th difference = 70 sigma^2)."""
    d4 = np.diff(values, n=4, axis=0)
    if d4.size == 0:
        return 0.0
    return float(np.median(np.abs(d4 - np.median(d4, axis=0))) / 0.6745 / np.sqrt(70.0))
