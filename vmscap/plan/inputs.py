"""The arguments of `plan_capture` checked before any work, the Python API's as the command line's:
each a one-line `UserError` naming it, never numpy's or the estimator's error from deep inside."""

from __future__ import annotations

from ..config.spec import plan_samples
from ..config.values import fail
from ..errors import UserError
from .measure import PoseMeasurements, check_noise


def _flag(key: str, value, none: bool = False) -> None:
    if not (isinstance(value, bool) or none and value is None):
        fail(None, key, value, "expected True or False" + (" (or None: the default)" if none else ""))


def check_plan_options(scenario, measurements, noise, self_motion, soft, samples, simulate
                       ) -> tuple[float, float] | None:
    """The options of `plan_capture` (see there); returns the noise checked (None: not given)."""
    if scenario.vms.built.elastic:  # Pinocchio's frame Jacobian refused the reduced model: an internal error
        raise UserError(f"{scenario.spec.path}: capture planning takes rigid links: remove [flexible]")
    if measurements is not None and not isinstance(measurements, PoseMeasurements):
        fail(None, "measurements", measurements, "expected PoseMeasurements (vmscap.plan.read_poses of a CSV, or "
             "simulate_poses)")
    if noise is not None and measurements is None:  # it would weigh nothing: the scenario's state is exact
        fail(None, "noise", noise, "is the measurements' noise: give measurements too (simulate_poses makes them)")
    _flag("self_motion", self_motion, none=True)
    _flag("soft", soft)
    _flag("simulate", simulate)
    if samples is not None:
        plan_samples(None, "samples", samples)
    return None if noise is None else check_noise(noise)
