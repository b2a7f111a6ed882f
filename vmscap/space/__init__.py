"""3D capture (issue: real arms on a free-flying spacecraft, a tumbling 3D satellite)."""

from .scenario import Scenario3D

__all__ = ["Scenario3D"]
