"""Capture planning: predict the tumbling target, then choose when and in which arm configuration
to grasp it, and how the arm gets there.

- `tumble`: the target's torque-free motion (Euler's equations, full inertia tensor) from a state;
- `measure`: pose measurements, simulated (seeded noise) or read from a CSV by column name;
- `estimate`: the target's twist and inertia ratios, with covariance, by a batch fit on SO(3) (the plane: the
  constant turn and the centre of mass's track; no ratios, the poses hold nothing of the inertia);
- `grasp`: inverse kinematics, self-motion, objectives, the impact of a candidate grasp, the search;
- `approach`: the arm's joint motion to the grasp, the free-floating base reacting;
- `planner`: `plan_capture` -> `CapturePlan` (predict, search, approach, simulate, compare);
- `cli`: `vmscap plan`.
"""

from .estimate import TargetEstimate, estimate
from .grasp import OBJECTIVES, Objective
from .measure import PoseMeasurements, read_poses, simulate_poses
from .planner import CapturePlan, plan_capture
from .tumble import TargetState, Tumble, propagate

__all__ = ["CapturePlan", "OBJECTIVES", "Objective", "PoseMeasurements", "TargetEstimate", "TargetState", "Tumble",
           "estimate", "plan_capture", "propagate", "read_poses", "simulate_poses"]
