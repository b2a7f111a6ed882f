"""Recover the satellite's mass and pre-impact velocity from the joint motion after the capture.

    >>> meas = simulate_measurements(sc, guess_mass=2000.0, noise=0.005, seed=1)
    >>> est = identify(sc, meas, guess_mass=2000.0, method="nonlinear")

Methods: the thesis's decoupled ones (§5.1: position-roots, mass-fit, derivative-roots,
damping-fit) and coupled ones (§5.2: coupled-continuous, coupled-discrete) on the linearised model
(5.3)-(5.7), and ``nonlinear`` on the full model. Each retrieves the velocity too (5.24)-(5.25).
"""

from __future__ import annotations

import time
import warnings
from dataclasses import replace

import numpy as np

from ..config import ControlSpec
from ..errors import NotIdentifiable, PoorFitWarning, SimulationError, UserError, VmscapError
from ..procs import WallTimeExceeded, capped
from . import coupled, decoupled
from .data import Measurements, controller_with_guess, read_csv, simulate_measurements
from .estimate import NOISE_FACTOR, RESOLUTION, Estimate, fit_std, noise_floor, rates_at_impact, require_motion
from .linearised import LinearModel, linearise
from .nonlinear import continued_fit, velocity_estimate
from .nonlinear import fit as nonlinear_fit
from .parameters import PARAMETRISATIONS, InertiaAndTwist, MassAndTwist
from .velocity import retrieve_velocity

LINEAR_METHODS = (*decoupled.METHODS, "coupled-continuous", "coupled-discrete")
METHODS = (*LINEAR_METHODS, "nonlinear")

__all__ = ["METHODS", "Estimate", "LinearModel", "Measurements", "identify", "linearise", "read_csv",
           "simulate_measurements"]


#: Wall time one identification may take (s), all its starts and integrations together: the
#: thesis's fit takes 1.5 s, a 3D inertia fit tens of seconds; minutes mean a record too long (a
#: 20 000 s one ran for ten minutes) or too finely sampled for a session.
FIT_WALL_S = 300.0


@capped(lambda: FIT_WALL_S, "identify", "a shorter record, or fewer samples of it (--data), or a guess closer to the truth")
def identify(scenario, meas: Measurements, guess_mass: float, method: str = "nonlinear", *,
             capture: str | None = None, control: ControlSpec | None = None, points: int = 5,
             initial_rates: str = "data", resolution: float = RESOLUTION, parameters: str | None = None,
             starts=()) -> Estimate:
    """Estimate the satellite's mass (and velocity, and in space its inertia) from measurements after
    the capture.

    scenario: the capture case (geometry, VMS, satellite shape; its mass is what is sought and is
    not used). guess_mass: the mass inside the controller that ran. capture: the capture model the
    fit assumes (default: the scenario's). points: N_p of coupled-discrete. initial_rates: "data" reads the
    coupled methods' initial rates off the data at t = 0 (the thesis), "fit" fits them.
    resolution: the sensor's resolution (rad), below which motion is not information.
    parameters: what `nonlinear` seeks: "mass" (and the twist; the default in the plane) or
    "inertia" (the 10 inertial parameters and the twist; the default in space). starts: more
    `BodyInertia` for the 3D fit to start from besides the controller's model (the satellite's shape
    at the guessed mass); the lowest minimum wins and `details["starts"]` lists each one's.

    `nonlinear` starts in the plane from the linear estimate (`_linear_start`), in space from the
    controller's model. A fit whose residual is not down to the data's noise (`noise_floor`, by
    NOISE_FACTOR) has found a worse minimum, or started where the model runs away: the same start
    then goes by continuation in time (`nonlinear.continued_fit`), and the lower minimum wins; if
    that one too stays above the noise, a PoorFitWarning says so (`details["residual_over_noise"]`).
    Not a start at the guessed mass: there the controller is exact and the twist's sensitivities
    degenerate, and from the hinge's guess 500 kg it lands in the same worse minimum.
    `details["starts"]` lists every start with its cost and which won.
    """
    planar = scenario.kinematics.planar
    if method not in METHODS:
        raise UserError(f"--method {method!r}: expected one of {', '.join(METHODS)}")
    if not planar and method != "nonlinear":
        raise UserError(f"--method {method}: the thesis's linearised methods are planar; a 3D scenario is "
                        "identified by `nonlinear`")
    if initial_rates not in ("data", "fit"):
        raise UserError(f"--initial-rates {initial_rates!r}: expected 'data' or 'fit'")
    parameters = parameters or ("mass" if planar else "inertia")
    if parameters not in PARAMETRISATIONS or (planar and parameters != "mass"):
        choices = "mass" if planar else "mass, inertia"
        raise UserError(f"--parameters {parameters!r}: expected one of {choices}")
    start = time.perf_counter()
    control = controller_with_guess(scenario, guess_mass, control)
    capture = capture or scenario.spec.simulation.capture
    actuated = scenario.actuated(control)
    arm = [n for n in meas.names if n in actuated]
    if planar and not arm:
        raise UserError(f"the measurements ({', '.join(meas.names)}) hold no actuated arm joint "
                        f"({', '.join(a for a in actuated if a not in scenario.vms.base_names)})")
    moved = require_motion(meas, arm or list(meas.names), method, resolution)
    rates = rates_at_impact(meas, meas.names)
    details: dict = {"moving_joints": moved}
    if planar:
        details["rates_at_impact"] = rates
    if method != "nonlinear":
        mass, std, per_joint = _linear_estimate(scenario, meas, guess_mass, control, capture, method, rates, moved,
                                                points, fit_rates=initial_rates == "fit")
        details["per_joint"] = per_joint
        velocity = retrieve_velocity(scenario, mass, capture, rates)
        return Estimate(method, mass, std, velocity, time.perf_counter() - start, details)
    param: MassAndTwist | InertiaAndTwist = PARAMETRISATIONS[parameters].of(scenario)
    theta0 = param.start(scenario, guess_mass)
    if planar:
        theta0 = _linear_start(scenario, meas, guess_mass, control, capture, rates, moved, points)
    candidates = [("linear estimate" if planar else "guess", theta0)]
    for inertia in starts:  # a start far from the truth can end in another minimum: the lowest wins
        extra = theta0.copy()
        extra[:10] = inertia.dynamic_parameters()
        candidates.append(("given", extra))
    attempts = [_attempt(name, theta, lambda theta=theta: nonlinear_fit(scenario, meas, control, capture, theta, param))
                for name, theta in candidates]
    floor = noise_floor(meas, resolution)
    best = _best(attempts)
    if best is None or best.details["residual_rms"] > NOISE_FACTOR * floor:
        # not down to the noise: a worse minimum (or a start the model runs away from); the same
        # start by continuation in time, which keeps out of the valleys a long record has
        attempts.append(_attempt("continuation", theta0, lambda: continued_fit(scenario, meas, control, capture,
                                                                               theta0, param),
                                 (SimulationError, NotIdentifiable)))
        best = _best(attempts)
    if best is None:
        raise next(a["failure"] for a in attempts if a["failure"] is not None)
    result = best
    ratio = result.details["residual_rms"] / floor
    details.update(result.details, start=next(a["theta0"] for a in attempts if a["fit"] is best), noise_floor=floor,
                   residual_over_noise=ratio)
    if ratio > NOISE_FACTOR:
        warnings.warn(f"nonlinear: the residual, {result.details['residual_rms']:.3g} rad rms, stays at {ratio:.3g} x "
                      f"the data's noise ({floor:.3g} rad) from every start: a worse minimum, or a model that did not "
                      "make the data; the standard deviations do not hold", PoorFitWarning, stacklevel=2)
    details["starts"] = [{"start": a["name"], "theta0": a["theta0"].tolist(),
                          "mass": None if a["fit"] is None else float(a["fit"].theta[0]),
                          "cost": None if a["fit"] is None else a["fit"].details["cost"],
                          "residual_rms": None if a["fit"] is None else a["fit"].details["residual_rms"],
                          "chosen": a["fit"] is best, **({} if a["failure"] is None else {"error": str(a["failure"])})}
                         for a in attempts]
    std = [float(result.std[i]) if result.reported(i) else None for i in range(len(result.theta))]
    marginal = tuple(name for i, name in enumerate(param.names) if result.reported(i) and not result.identifiable[i])
    inertial = None
    inertia = None
    if parameters == "inertia":
        inertial = {name: (float(result.theta[i]) if result.reported(i) else None, std[i])
                    for i, name in enumerate(param.names[:10])}
        inertia = param.inertia(scenario, result.theta) if all(result.reported(i) for i in range(10)) else None
        details["physical"] = bool(inertia is not None and inertia.is_physical())
    return Estimate("nonlinear", float(result.theta[0]), std[0], velocity_estimate(result, param, meas.names),
                    time.perf_counter() - start, details, inertia, inertial, marginal)


def _attempt(name: str, theta0, run, failures=(SimulationError,)) -> dict:
    """One start of the nonlinear fit: its result, or the failure (a model that runs away there;
    for a second try, also one whose own start judges the mass not identifiable)."""
    try:
        return {"name": name, "theta0": np.asarray(theta0, float), "fit": run(), "failure": None}
    except failures as failure:
        return {"name": name, "theta0": np.asarray(theta0, float), "fit": None, "failure": failure}


def _best(attempts):
    """The fit of the lowest cost among the attempts that gave one (None if none did)."""
    fits = [a["fit"] for a in attempts if a["fit"] is not None]
    return min(fits, key=lambda fit: fit.details["cost"]) if fits else None


def _linear_start(scenario, meas, guess_mass, control, capture, rates, moved, points) -> np.ndarray:
    """The planar nonlinear fit's start: the coarse linear estimate of the mass, and the velocity
    (5.24) from the initial rates that estimate fits (far better than derivatives of noisy data)."""
    start_mass, start_rates = guess_mass, rates
    try:
        coarse = _coarse(meas)
        start_mass = _linear_estimate(scenario, coarse, guess_mass, control, capture, "coupled-continuous",
                                      rates, moved, points, fit_rates=True, rough=True)[0]
        model = linearise(scenario, guess_mass, control, capture)
        start_rates = {**rates, **coupled.fitted_rates(model, coarse.t, {n: coarse.channel(n) for n in model.names},
                                                       start_mass)}
    except WallTimeExceeded:
        raise
    except VmscapError:
        pass  # no linear estimate: the guessed mass and the rates read off the data are a start too
    start_velocity = retrieve_velocity(scenario, start_mass, capture, start_rates).values
    return np.array([start_mass, *(0.0 if v is None else v for v in start_velocity)])


def _coarse(meas: Measurements, samples: int = 101) -> Measurements:
    """Every k-th sample, at most `samples`: enough for a starting mass, ten times cheaper."""
    k = max(1, len(meas.t) // samples)
    return replace(meas, t=meas.t[::k], values=meas.values[::k])


def _linear_estimate(scenario, meas, guess_mass, control, capture, method, rates, moved, points, fit_rates=False,
                     rough=False):
    model = linearise(scenario, guess_mass, control, capture)
    t = meas.t
    if method in decoupled.METHODS:
        y = {n: meas.channel(n) for n in model.names if n in moved}
        per_joint = decoupled.METHODS[method](model, t, y, rates)
        found = {n: m for n, m in per_joint.items() if m is not None and m > 0}
        if not found:
            raise UserError(f"{method}: no mass solves the decoupled equation for the moving joints "
                            f"({', '.join(y)}); try another method")
        mass = float(np.mean(list(found.values())))
        std = None
        if method == "mass-fit":
            stds = []
            for i, n in enumerate(model.names):
                if n in found:
                    res = lambda m, i=i, n=n: model.decoupled_response(i, m, t, rates[n]) - y[n]  # noqa: E731
                    stds.append(fit_std(res, found[n], 1e-6 * found[n]))
            std = None if any(s is None for s in stds) else float(np.sqrt(np.sum(np.square(stds))) / len(stds))
        return mass, std, per_joint
    y = {n: meas.channel(n) for n in model.names}
    given = None if fit_rates else rates
    if method == "coupled-continuous":
        mass, residual = coupled.continuous(model, t, y, given, rough)
    else:
        mass, residual = coupled.discrete(model, t, y, given, points)
    return mass, fit_std(residual, mass, 1e-6 * mass), {}
