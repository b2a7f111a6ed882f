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

from ..config import CAPTURE_MODELS, ControlSpec, as_count, as_float
from ..errors import NotIdentifiable, PoorFitWarning, ScenarioError, SimulationError, UserError, VmscapError
from ..inertia import BodyInertia
from ..procs import WallTimeExceeded, capped
from . import coupled, decoupled
from .data import Measurements, check_capture_state, controller_with_guess, read_csv, resolve_channels, simulate_measurements
from .estimate import NOISE_FACTOR, RESOLUTION, Estimate, fit_std, noise_floor, rates_at_impact, reachable_floor, require_motion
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
             starts=(), progress=None) -> Estimate:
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
    controller's model. A fit whose residual is not down to what the data reach
    (`reachable_floor`, by NOISE_FACTOR: their noise, or noise-free the fit's own accuracy on the
    signal's size, not the sensor's resolution) has found a worse minimum, or started where the
    model runs away: the same start then goes by continuation in time (`nonlinear.continued_fit`),
    and in 3D the fit runs again (first) from either side of the best one along its least determined
    direction if that is a twist direction the joints barely see (`WEAK_STEP`, `BARELY_SEEN`; also
    whenever the data resolve a minimum that far along it), and the lowest minimum wins. Another
    minimum that fits as well (`RIVAL_CHI2`) makes the parameters it differs in marginal, their
    standard deviations spanning both (`details["rival_minima"]`). A residual
    above the sensor's noise (`noise_floor`) from every start, or above what the data reach, gives
    a PoorFitWarning (`details["residual_over_noise"]`, `["residual_over_reachable"]`).
    Not a start at the guessed mass: there the controller is exact and the twist's sensitivities
    degenerate, and from the hinge's guess 500 kg it lands in the same worse minimum.
    `details["starts"]` lists every start with its cost and which won. progress(start, n): hears
    the name of the start running and every n runs of the model (a progress bar's feed).
    """
    planar = scenario.kinematics.planar
    if not isinstance(meas, Measurements):
        raise UserError(f"identify: measurements must be a Measurements (simulate_measurements, read_csv), "
                        f"got {type(meas).__name__}")
    if not isinstance(method, str) or method not in METHODS:
        raise UserError(f"--method {method!r}: expected one of {', '.join(METHODS)}")
    if capture is not None and capture not in CAPTURE_MODELS:
        raise UserError(f"--capture {capture!r}: expected one of {', '.join(CAPTURE_MODELS)}")
    try:
        as_count(None, "--points", points, 1, 1000)
        as_float(None, "--resolution", resolution, positive=True)
    except ScenarioError as exc:
        raise UserError(str(exc)) from None
    starts = tuple(starts)
    if not all(isinstance(inertia, BodyInertia) for inertia in starts):
        raise UserError("identify: starts must be BodyInertia values (the satellite's inertia to start from)")
    resolve_channels(scenario, meas.names)
    check_capture_state(scenario, meas)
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
    heard = (lambda name: None) if progress is None else (lambda name: lambda n: progress(name, n))
    attempts = [_attempt(name, theta, lambda theta=theta, name=name: nonlinear_fit(scenario, meas, control, capture,
                                                                                  theta, param, heard(name)))
                for name, theta in candidates]
    floor = noise_floor(meas, resolution)
    reach = reachable_floor(meas, param.tolerances, resolution)
    best = _best(attempts)
    # Not down to what the data reach: a worse minimum (or a start the model runs away from). Two
    # further tries, each only while still not: the same start by continuation in time, which keeps
    # out of the valleys a long record has (a hinged satellite's whirl in the plane); and a start
    # either side of the best fit along the direction the joints barely see, where a wrong twist's
    # valley runs (the right one a fraction of a scale unit along it, past a low ridge), first.
    # The weakest-direction starts only where that direction is mostly the twist and the joints
    # barely see it (`_weakest`); then also when the data would tell a minimum there from this
    # one (the standard deviation along it below the step): one at 1e-6 rad of a 0.02 rad motion
    # fits as well as the truth under an encoder's quantisation, yet chi^2 tells them apart. (The
    # 10-parameter fit's weakest direction is inertial: on the UR5 and the Panda noise-free the
    # starts found the same minimum again, at two fits' cost.) Not in the plane: there the honesty
    # tests' coverage holds with the continuation alone, and in random_captures' case 61, a hinge
    # that whirls, the starts took the case from 90 s to 6 min and stayed above the noise all the same.
    tries = (_continuation,) if planar else (_weakest, _continuation)
    for more in tries:
        resolved = not planar and more is _weakest and best is not None and best.weakest_std < WEAK_STEP
        if best is None or best.details["residual_rms"] > NOISE_FACTOR * reach or resolved:
            attempts += more(best, lambda theta, name: nonlinear_fit(scenario, meas, control, capture, theta, param,
                                                                     heard(name)),
                             lambda: continued_fit(scenario, meas, control, capture, theta0, param,
                                                   progress=heard("continuation")), theta0)
            best = _best(attempts)
    if best is None:
        raise next(a["failure"] for a in attempts if a["failure"] is not None)
    result, rivals = _undecided(best, attempts, reach, param.scale(scenario, best.theta))
    ratio = result.details["residual_rms"] / floor
    details.update(result.details, start=next(a["theta0"] for a in attempts if a["fit"] is best), noise_floor=floor,
                   residual_over_noise=ratio, reachable_floor=reach,
                   residual_over_reachable=result.details["residual_rms"] / reach)
    if ratio > NOISE_FACTOR:
        warnings.warn(f"nonlinear: the residual, {result.details['residual_rms']:.3g} rad rms, stays at {ratio:.3g} x "
                      f"the data's noise ({floor:.3g} rad) from every start: a worse minimum, or a model that did not "
                      "make the data; the standard deviations do not hold", PoorFitWarning, stacklevel=2)
    elif result.details["residual_rms"] > NOISE_FACTOR * reach:
        weak = ", ".join(n for n, v in result.details["verdict"].items() if v == "marginal")
        warnings.warn(f"nonlinear: the residual, {result.details['residual_rms']:.3g} rad rms, is below the sensor's "
                      f"floor ({floor:.3g} rad) but {result.details['residual_rms'] / reach:.3g} x what these data "
                      f"reach ({reach:.3g} rad) from every start: another minimum may fit as well, and {weak} cannot "
                      "be told from it; the standard deviations do not hold", PoorFitWarning, stacklevel=2)
    if rivals:
        details["rival_minima"] = rivals
    details["starts"] = [{"start": a["name"], "theta0": a["theta0"].tolist(),
                          "mass": None if a["fit"] is None else float(a["fit"].theta[0]),
                          "theta": None if a["fit"] is None else a["fit"].theta.tolist(),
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
    velocity = velocity_estimate(result, param, meas.names)
    if rivals:
        told = "; ".join(filter(None, (velocity.note, f"{', '.join(r['differ'] for r in rivals)}: another minimum fits "
                                       "the data as well (details['rival_minima']); the standard deviations span both")))
        velocity = replace(velocity, note=told)
    return Estimate("nonlinear", float(result.theta[0]), std[0], velocity, time.perf_counter() - start, details,
                    inertia, inertial, marginal)


#: The weakest-direction starts lie this far either side of the best fit, in the fit's scaled units
#: (the wrong twists of the rebuilt whole-robot case sat 0.24-0.53 of them from the truth along it).
WEAK_STEP = 0.5
#: A direction whose singular value is below this fraction of the largest is one the joints barely
#: see (the rebuilt whole-robot case's wrong twists: 4e-4 to 2e-3; the shipped UR5 and space robot's
#: weakest, 0.06 and 0.02).
BARELY_SEEN = 1e-2
#: Two minima are different where a parameter differs by more than this many combined standard
#: deviations (and more than 1e-6 of its scale: round-off).
DIFFERENT = 3.0
#: Another minimum fits the data as well as the best if its cost exceeds the best's by less than
#: this many variances of the data's noise: the likelihood-ratio statistic of the two, 3 sigma for
#: one degree of freedom.
RIVAL_CHI2 = 9.0


def _undecided(best, attempts, reach: float, scale) -> tuple:
    """The best fit, with the verdict on what it cannot tell: a parameter in which another minimum
    that fits the data as well (its cost within RIVAL_CHI2 noise variances of the best's, the noise
    the best's residual or what the data reach, the larger) differs is marginal, its standard
    deviation widened to span both; and if no start reached the data's floor, the parameters that
    carry the fit's least determined direction are marginal (an undiscovered minimum lies most
    likely along it). Also the rivals, as plain numbers for `details`."""
    sigma2 = max(reach, best.details["residual_rms"]) ** 2  # the noise the data have, at least what they reach
    std = best.std.copy()
    weak = set()
    rivals = []
    names = best.details["parameters"]
    for a in attempts:
        other = a["fit"]
        if other is None or other is best or other.details["cost"] - best.details["cost"] > RIVAL_CHI2 * sigma2:
            continue
        gap = np.abs(other.theta - best.theta)
        spread = DIFFERENT * np.hypot(np.nan_to_num(best.std), np.nan_to_num(other.std))
        differ = [i for i in range(len(gap)) if best.reported(i) and gap[i] > max(spread[i], 1e-6 * scale[i])]
        if differ:
            weak.update(differ)
            std[differ] = np.hypot(std[differ], gap[differ])
            rivals.append({"start": a["name"], "theta": other.theta.tolist(),
                           "residual_rms": other.details["residual_rms"], "differ": ", ".join(names[i] for i in differ)})
    if best.details["residual_rms"] > NOISE_FACTOR * reach and best.weakest is not None:
        w = np.abs(best.weakest / scale)
        weak.update(i for i in range(len(w)) if best.reported(i) and w[i] >= 0.5 * w.max())
    if not weak:
        return best, rivals
    verdict = {n: ("marginal" if i in weak else v) for i, (n, v) in enumerate(best.details["verdict"].items())}
    marginal = tuple(bool(best.marginal and best.marginal[i]) or i in weak for i in range(len(names)))
    identifiable = tuple(ok and i not in weak for i, ok in enumerate(best.identifiable))
    return replace(best, std=std, identifiable=identifiable, marginal=marginal,
                   details={**best.details, "verdict": verdict}), rivals


def _continuation(best, fit_from, continued, theta0) -> list[dict]:
    return [_attempt("continuation", theta0, continued, (SimulationError, NotIdentifiable))]


def _weakest(best, fit_from, continued, theta0) -> list[dict]:
    if best is None or best.weakest is None or best.weakest_seen >= BARELY_SEEN or best.weakest_twist < 0.5:
        return []  # not a twist direction the joints barely see: no second valley found along such
    thetas = {f"weakest direction {sign:+g}": best.theta + sign * WEAK_STEP * best.weakest for sign in (-1.0, 1.0)}
    return [_attempt(name, theta, lambda theta=theta, name=name: fit_from(theta, name), (SimulationError, NotIdentifiable))
            for name, theta in thetas.items()]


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
    missing = [n for n in model.names if n not in meas.names]
    if missing:  # the linearised model's equations couple every actuated joint
        raise UserError(f"{method}: the measurements ({', '.join(meas.names)}) lack the actuated joint "
                        f"{', '.join(missing)}, which the linearised model needs; measure it, or use nonlinear")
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
