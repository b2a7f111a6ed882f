"""Capture planning: predict the tumbling target, then choose when and in which arm configuration
to grasp it, and how the arm gets there.

- `tumble`: the target's torque-free motion (Euler's equations, full inertia tensor) from a state;
- `measure`: pose measurements, simulated (seeded noise) or read from a CSV by column name;
- `estimate`: the target's twist and inertia ratios, with covariance, by a batch fit on SO(3);
- `grasp`: inverse kinematics, self-motion, objectives and the impact of a candidate grasp;
"""

from .estimate import TargetEstimate, estimate
from .measure import PoseMeasurements, read_poses, simulate_poses
from .tumble import TargetState, Tumble, propagate

__all__ = ["PoseMeasurements", "TargetEstimate", "TargetState", "Tumble", "estimate", "propagate", "read_poses",
           "simulate_poses"]
