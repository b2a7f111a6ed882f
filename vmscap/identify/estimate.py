"""The result of an identification, and what every method shares: which joints moved, the rates
at t = 0, the residual-based uncertainty of a least-squares fit, the noise a fit's residual should
come down to."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import NotIdentifiable
from ..inertia import BodyInertia
from ..results import plain
from .data import MOTION_FACTOR, Measurements, initial_rates, noise_level
from .velocity import VelocityEstimate

#: Default sensor resolution (rad): about a 19-bit absolute encoder. Noise-free data are read as
#: if measured with it, so that micro-radian motion is not taken for information.
RESOLUTION = 1e-5
#: A fit whose residual's rms exceeds this many times the noise floor has not explained the data:
#: a worse minimum (or a model that did not make them). The floor's own estimate is good to a few
#: per cent over a thousand samples, and at the right minimum the rms is the noise's to ~3 %.
NOISE_FACTOR = 1.5
#: The fit's own runs reproduce the motion that made noise-free data to this many times their
#: tolerances (rtol on the joints' excursion, atol): measured at the true parameters, 0.002-0.05 of
#: it on the plane's captures and the 3D whole robots, so a factor of 100 to spare.
MODEL_ACCURACY = 100.0


@dataclass(frozen=True, eq=False)
class Estimate:
    """What an identification found: the satellite's mass (and its standard deviation, None where
    the method gives none), its pre-impact velocity (world-axis twist components, None where not
    observable), and, when the whole inertia was sought, each inertial parameter. `marginal` names
    the parameters the data barely determine (`nonlinear`'s verdict): they have numbers, and are
    neither identifiable nor observable."""

    method: str
    mass: float
    mass_std: float | None
    velocity: VelocityEstimate
    wall_s: float = 0.0
    details: dict = field(default_factory=dict)
    inertia: BodyInertia | None = None  # the fitted inertia (InertiaAndTwist)
    inertial_parameters: dict | None = None  # name -> (value or None, std or None)
    marginal: tuple[str, ...] = ()

    @property
    def satellite_velocity(self):
        """The estimated pre-impact twist, one value (or None: not observable) per component."""
        return self.velocity.values

    def to_dict(self) -> dict:
        """The `vmscap identify --json` object (mass, velocity, their deviations and verdicts, details)."""
        out = {"method": self.method, "mass": self.mass, "mass_std": self.mass_std}
        out.update(self.velocity.to_dict())
        if self.inertial_parameters is not None:
            params = self.inertial_parameters
            out["inertial_parameters"] = [v for v, _ in params.values()]
            out["inertial_parameters_std"] = [s for _, s in params.values()]
            out["identifiable"] = {k: v is not None and k not in self.marginal for k, (v, _) in params.items()}
            if self.inertia is not None:
                out["center_of_mass"] = self.inertia.com.tolist()
                out["inertia"] = self.inertia.rotational.tolist()
        out["marginal"] = list(self.marginal)
        out["wall_s"] = self.wall_s
        out["details"] = plain(self.details)
        return out


def noise_floor(meas: Measurements, resolution: float = RESOLUTION) -> float:
    """The rms residual the right model at the right parameters leaves: the data's white noise
    (`noise_level`, all channels pooled) or the sensor's quantisation, resolution / sqrt(12),
    whichever is larger."""
    return max(noise_level(meas.values), resolution / np.sqrt(12.0))


def reachable_floor(meas: Measurements, tolerances: dict, resolution: float = RESOLUTION) -> float:
    """The rms residual the right parameters reach on these data: their white noise, or for
    noise-free data the accuracy of the fit's own runs (MODEL_ACCURACY times the tolerances, rtol
    taken on the signal's own size, its rms excursion from the first sample); for data on the
    sensor's grid (every value a multiple of `resolution`), its quantisation, resolution / sqrt(12),
    which the fourth differences underestimate where a joint moves less than a step per sample.
    Unlike `noise_floor`, not the resolution otherwise: noise-free data are not quantised, and a fit
    that leaves 1e-6 rad of a 0.02 rad motion unexplained has not found the parameters that made it,
    however far below an encoder's step that is."""
    excursion = float(np.sqrt(np.mean((meas.values - meas.values[0]) ** 2)))
    model = MODEL_ACCURACY * max(tolerances["rtol"] * excursion, tolerances["atol"])
    steps = meas.values / resolution
    quantised = resolution / np.sqrt(12.0) if np.all(np.abs(steps - np.round(steps)) < 1e-6) else 0.0
    return max(noise_level(meas.values), model, quantised)


def motion_floor(y: np.ndarray, resolution: float = RESOLUTION) -> float:
    return MOTION_FACTOR * max(noise_level(y[:, None]), resolution)


def moving_joints(meas: Measurements, names, resolution: float = RESOLUTION) -> list[str]:
    """The channels among `names` that moved after the impact more than noise and sensor
    resolution can explain."""
    out = []
    for n in names:
        y = meas.channel(n)
        if np.max(np.abs(y - y[0])) > motion_floor(y, resolution):
            out.append(n)
    return out


def require_motion(meas: Measurements, names, method: str, resolution: float = RESOLUTION) -> list[str]:
    moved = moving_joints(meas, names, resolution)
    if not moved:
        excursion = max(float(np.max(np.abs(meas.channel(n) - meas.channel(n)[0]))) for n in names)
        floor = max(motion_floor(meas.channel(n), resolution) for n in names)
        raise NotIdentifiable(
            f"{method}: the joints {', '.join(names)} move after the impact no more than noise and resolution "
            f"explain (largest excursion {excursion:.3g} rad, within {floor:.3g} rad = {MOTION_FACTOR:g} x noise or "
            "resolution): the motion does not depend on the mass beyond the noise floor, so the data carry no "
            "information about it (an impact along a singular direction of the arm, e.g. q1 = q2 = 0 with a "
            "north-to-south approach, §6.1, or too little motion for the noise)")
    return moved


def rates_at_impact(meas: Measurements, names) -> dict[str, float]:
    rates = initial_rates(meas.t, np.column_stack([meas.channel(n) for n in names]))
    return dict(zip(names, map(float, rates)))


def fit_std(residual, x: float, step: float) -> float | None:
    """Standard error of a one-parameter least-squares fit: sigma^2 (J^T J)^-1, sigma^2 from the
    residual, J by central differences."""
    r0 = residual(x)
    J = (residual(x + step) - residual(x - step)) / (2 * step)
    dof = r0.size - 1
    if dof <= 0 or not np.any(J):
        return None
    sigma2 = float(r0 @ r0) / dof
    return float(np.sqrt(sigma2 / float(J @ J)))
