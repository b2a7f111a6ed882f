"""A robot's joint limits, as its URDF states them, in plain arrays.

Pinocchio stores a URDF's `<limit lower upper velocity effort>` in `Model.lowerPositionLimit`,
`upperPositionLimit`, `velocityLimit` and `effortLimit`, and fills what a file does not say with
numbers that only mean "none": +-1.8e308 for a free-flyer's or continuous joint's position, and the
open limits `model.urdf.OPEN_LIMIT` vmscap gives a revolute joint that has no `<limit>` (+-1e6 rad,
1e9 N m, 1e9 rad/s). Here every such number becomes +-inf, so that a limit a caller compares with is
a real one. The detumbling and capture-planning laws take their bounds from here.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..results import frozen_arrays
from .urdf import OPEN_LIMIT

#: At or beyond these a URDF's (or Pinocchio's default) number is no limit at all.
_NO_POSITION = float(OPEN_LIMIT["upper"])
_NO_RATE = float(OPEN_LIMIT["upper"])  # 1e6 rad/s: the shipped planar URDFs say "none" so
_NO_EFFORT = float(OPEN_LIMIT["effort"])


@dataclass(frozen=True, eq=False)
class JointLimits:
    """Limits of one-degree-of-freedom joints, in the order of `names` (rad or m, rad/s or m/s,
    N m or N); +-inf where the robot states none."""

    names: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    velocity: np.ndarray
    effort: np.ndarray

    def __post_init__(self):
        frozen_arrays(self)

    def to_dict(self) -> dict:
        """JSON-ready: None where there is no limit."""
        def finite(x):
            return [float(v) if np.isfinite(v) else None for v in x]

        return {"names": list(self.names), "lower": finite(self.lower), "upper": finite(self.upper),
                "velocity": finite(self.velocity), "effort": finite(self.effort)}

    def outside(self, positions) -> tuple[int, str, float] | None:
        """The first joint whose position (one per name, in order) lies beyond a limit: (its index,
        "lower" or "upper", that limit); None when every one is within. A position on its limit is
        within (robot-data's reference configurations sit on some)."""
        positions = np.asarray(positions, float)
        for j, x in enumerate(positions):
            if x < self.lower[j]:
                return j, "lower", float(self.lower[j])
            if x > self.upper[j]:
                return j, "upper", float(self.upper[j])
        return None


def _open(values: np.ndarray, none_at: float) -> np.ndarray:
    return np.where(np.abs(values) >= none_at, np.inf * np.sign(values), values)


def joint_limits(model: pin.Model, names) -> JointLimits:
    """The limits of the named joints of a Pinocchio model (each one degree of freedom)."""
    lower, upper, rate, effort = [], [], [], []
    for name in names:
        joint = model.joints[model.getJointId(name)]
        iq, iv = joint.idx_q, joint.idx_v
        if joint.nq == 1:
            lower.append(model.lowerPositionLimit[iq])
            upper.append(model.upperPositionLimit[iq])
        else:  # a continuous joint (cos, sin): its angle has no limit
            lower.append(-np.inf)
            upper.append(np.inf)
        rate.append(model.velocityLimit[iv])
        effort.append(model.effortLimit[iv])
    return JointLimits(tuple(names), _open(np.array(lower, float), _NO_POSITION),
                       _open(np.array(upper, float), _NO_POSITION), _open(np.array(rate, float), _NO_RATE),
                       _open(np.array(effort, float), _NO_EFFORT))
