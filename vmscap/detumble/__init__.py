"""Detumbling after the capture: stop the captured satellite within the hardware's limits.

- `stack`: the post-capture stack (weld or hinge) as one Pinocchio tree, with reaction wheels as joints
  (engine level)
- `laws`: hold (4.30), qp (a proxsuite QP per control step), aghili (Aghili 2009)
- `run`: a law inside vmscap's integrator (`rk.dop853`), zero-order hold per control step
- `core.detumble`: the entry point behind `Scenario.detumble`; `result.Detumble` what it returns
- `optimal`: crocoddyl's minimum-time law (`law = "optimal"`), when present
"""

from .core import detumble
from .laws import LAWS, aghili_moment
from .result import Detumble

__all__ = ["LAWS", "Detumble", "aghili_moment", "detumble"]
