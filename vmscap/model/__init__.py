"""URDF and robot-data -> Pinocchio models, with the root joint as a parameter (planar chain or
free-flyer). The only package, with `engine.py`, that holds Pinocchio objects."""

from .build import (
                    SatelliteModel,
                    VmsModel,
                    build_flexible_vms,
                    build_satellite,
                    build_vms,
                    captured_tree,
                    combined_model,
                    with_inertia,
)
from .urdf import load_urdf

__all__ = ["SatelliteModel", "VmsModel", "build_flexible_vms", "build_satellite", "build_vms", "captured_tree",
           "combined_model", "load_urdf", "with_inertia"]
