"""Scenario files: TOML in, one validated frozen `ScenarioSpec` out, planar or 3D.

Every check names the file, the key and the value, so that a user can fix a scenario from the
message alone. A file is data: it is parsed with a TOML parser and never evaluated.
"""

from .schemas import (
                      FLEXIBLE_MODELS,
                      ROBOT_PREFIX,
                      inertia_matrix,
                      is_3d,
                      load_spec,
                      parse_flexible,
                      parse_scenario,
                      quaternion_pose,
)
from .spec import (
                      CAPTURE_MODELS,
                      LIMIT_MODES,
                      BaseSpec,
                      ControlSpec,
                      FlexibleSpec,
                      InitialSpec,
                      SatelliteSpec,
                      ScenarioSpec,
                      SimulationSpec,
                      VmsSpec,
                      check_control_lengths,
                      check_simulation_value,
                      parse_control,
)
from .values import as_choice, as_count, as_float, as_names, as_str, as_vector, fail, read_toml, resolve_file

__all__ = [
    "BaseSpec", "CAPTURE_MODELS", "ControlSpec", "FLEXIBLE_MODELS", "FlexibleSpec", "InitialSpec", "LIMIT_MODES",
    "ROBOT_PREFIX",
    "SatelliteSpec", "ScenarioSpec", "SimulationSpec", "VmsSpec", "as_choice", "as_count", "as_float", "as_names",
    "as_str", "as_vector", "check_control_lengths", "check_simulation_value", "fail", "inertia_matrix", "is_3d",
    "load_spec", "parse_control", "parse_flexible", "parse_scenario", "quaternion_pose", "read_toml", "resolve_file",
]
