"""vmscap: dynamics of a free-floating space robot capturing a tumbling satellite.

Pinocchio is the multibody engine; the VMS and the satellite are URDF models. Start with
`Scenario.load(path)`, then `.impact()` and `.simulate()`.
"""

from .errors import NotIdentifiable, ScenarioError, UserError, VmscapError
from .impact import BeforeAfter, ImpactResult
from .inertia import BodyInertia
from .paths import default_scenario, models_dir
from .scenario import Run, Scenario
from .trajectory import Trajectory

__version__ = "0.1.0"

__all__ = [
    "BeforeAfter",
    "BodyInertia",
    "ImpactResult",
    "NotIdentifiable",
    "Run",
    "Scenario",
    "ScenarioError",
    "Trajectory",
    "UserError",
    "VmscapError",
    "default_scenario",
    "models_dir",
]
