"""A run against its joints' limits: the positions it swept, its peak rates and torques beside the
URDF's `<limit lower upper velocity effort>`, the intervals where a saturating loop clamped a torque, and the one-line warning of
`[control] limits = "warn"`.

Pure functions of sampled arrays: everything here is read at the output samples, so an interval
is known to the output step (`[simulation] output_step`) and a peak between two samples is missed
by at most what the motion does in one step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .model.limits import JointLimits


@dataclass(frozen=True)
class Peak:
    """The largest |value| of one joint's series over a run, when it happened, and its limit."""

    peak: float
    time: float
    limit: float  # inf: none

    @property
    def exceeded(self) -> bool:
        return self.peak > self.limit

    def to_dict(self) -> dict:
        return {"peak": self.peak, "time": self.time, "limit": self.limit if np.isfinite(self.limit) else None,
                "exceeded": self.exceeded}


@dataclass(frozen=True)
class Span:
    """The range one joint's position swept over a run (from the start), against its limits."""

    low: float
    high: float
    lower: float  # -inf: none
    upper: float  # inf: none

    @property
    def exceeded(self) -> bool:
        return self.low < self.lower or self.high > self.upper

    def to_dict(self) -> dict:
        finite = lambda x: float(x) if np.isfinite(x) else None  # noqa: E731
        return {"min": self.low, "max": self.high, "lower": finite(self.lower), "upper": finite(self.upper),
                "exceeded": self.exceeded}


def spans(positions, names, lower, upper) -> dict[str, Span]:
    """Per column of positions (N, k), named by `names`: the range it swept against [lower, upper]."""
    positions = np.asarray(positions, float)
    return {name: Span(float(positions[:, j].min()), float(positions[:, j].max()), float(lower[j]), float(upper[j]))
            for j, name in enumerate(names)}


def peaks(t, values, names, limits) -> dict[str, Peak]:
    """Per column of values (N, k), named by `names`: its Peak against limits (k,)."""
    values = np.abs(np.asarray(values, float))
    out = {}
    for j, name in enumerate(names):
        i = int(np.argmax(values[:, j]))
        out[name] = Peak(float(values[i, j]), float(t[i]), float(limits[j]))
    return out


def intervals(t, mask) -> list[list[float]]:
    """[t_start, t_end] of each run of consecutive samples where mask holds (a single sample: t, t)."""
    mask = np.asarray(mask, bool)
    edges = np.flatnonzero(np.diff(np.concatenate([[False], mask, [False]]).astype(np.int8)))
    return [[float(t[a]), float(t[b - 1])] for a, b in zip(edges[::2], edges[1::2])]


def saturated(t, torque, names, effort) -> dict[str, list[list[float]]]:
    """Per actuator with a bound: the intervals where its (clamped) torque sits at +-effort."""
    torque = np.abs(np.asarray(torque, float))
    return {name: intervals(t, torque[:, j] >= effort[j]) for j, name in enumerate(names) if np.isfinite(effort[j])}


def limits_of(limits: JointLimits, names) -> JointLimits:
    """The rows of `limits` for `names`, in that order."""
    rows = [limits.names.index(n) for n in names]
    return JointLimits(tuple(names), limits.lower[rows], limits.upper[rows], limits.velocity[rows],
                       limits.effort[rows])


def warning(velocity: dict[str, Peak], effort: dict[str, Peak], position: dict[str, Span] | None = None) -> str | None:
    """One line naming every limit a run exceeded, at its peak (None if it kept within all)."""
    parts = [f"{name} position in [{r.low:.4g}, {r.high:.4g}] beyond [{r.lower:.4g}, {r.upper:.4g}] (position limits)"
             for name, r in (position or {}).items() if r.exceeded]
    parts += [f"{name} rate {p.peak:.4g} > {p.limit:.4g} (velocity limit) at t = {p.time:.4g} s"
              for name, p in velocity.items() if p.exceeded]
    parts += [f"{name} torque {p.peak:.4g} > {p.limit:.4g} (effort limit) at t = {p.time:.4g} s"
              for name, p in effort.items() if p.exceeded]
    if not parts:
        return None
    return "joint limits exceeded: " + "; ".join(parts) + ' (the URDF\'s <limit>; [control] limits = "saturate" ' \
        "clamps the torques)"
