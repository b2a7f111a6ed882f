"""``nonlinear``: the satellite's parameters fitted on the full nonlinear model, plane and space.

The thesis fits a model linearised about the capture configuration, and its masses are off by up
to ~5 % for that reason alone (its inconsistency 6, docs/thesis-notes.md). Here the model is the one
that made the data: the Pinocchio plant, the impact of the chosen capture model, and the
computed-torque controller with its known guessed satellite. The parameters theta (a
`parameters.MassAndTwist` or `InertiaAndTwist`) minimise the output error
sum |q_model(t_k; theta) - q_data(t_k)|^2 over the measured channels, by Levenberg-Marquardt with
analytic or finite-difference sensitivities, in scaled units and through an SVD, so that a
direction the data do not determine is found rather than followed.

Uncertainty: sigma^2 (J^T J)^-1 with J at the solution, sigma^2 from the residual (the data's own
noise) over its N - p degrees of freedom.

Identifiability, decided at the solution, not at the start. The singular values s_k of the scaled
Jacobian, relative to the largest, sort its directions: below RANK_TOLERANCE / MARGIN a direction
is null (the parameter that carries it most is not identifiable: no number; a velocity component
held at zero, an inertial parameter at its start, the others fitted with it held); above
RANK_TOLERANCE * MARGIN it is determined; in between it is marginal: fitted with the others and
reported with its standard deviation (huge under any noise), named in `marginal`. The data barely
tell it, a verdict on it would turn on round-off, and the fit's steps, damped at 1e-12 of the
largest curvature, barely move along it: its number is little more than where the start put it. A
start is no place to judge from: where the model's mass is the controller's guess, the controller
is exact and the joints' motion depends on the twist through the measured rates alone, so the spin
looks null there (at a start at the guessed mass; and at the solution too when the guess was right,
where it is so). The start's structure only chooses what the first pass holds; the structure at the
solution decides, and a parameter held at the start but not null at the solution is freed and
fitted again (and the reverse). Each point is judged in its own units (`parameters.scale` there: a
start at rest has a twist unit of 1 mm/s, which would make every twist direction look a thousand
times weaker than at the solution). So every start that reaches the same minimum gets the same
verdict.

Finite differences (pinv, flexible links) would blur an exact null direction into the runs'
round-off (the thesis's pinv spin, exactly unseen by the joints, came out at 3e-5 of the largest
at a guess of 8000 kg: "identifiable", at -1225 rad/s). Every impact map is linear in the
velocities and the motion depends on the pre-impact twist only through the state just after the
impact, so the twist is differenced only along the directions the impact map does not annul
(`OutputError.difference_basis`), and an annulled one is exactly null.

A start from which the model itself runs away raises SimulationError (an unstable closed loop: a
hinged satellite whirling up under a wrong guess); a fit's runs of a rigid model stop at
FIT_EVALUATIONS_PER_SAMPLE. `continued_fit` reaches a minimum from a start by continuation in time,
which `identify` runs when a fit's residual stays above the data's noise (a worse minimum).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import NamedTuple, Protocol

import numpy as np

from ..batch import run_cases
from ..errors import NotIdentifiable, SimulationError, VmscapError
from ..procs import WallTimeExceeded, check_wall_time
from ..variational import ClosedLoopSensitivities, supported
from . import together
from .velocity import RANK_TOLERANCE as VELOCITY_RANK_TOLERANCE
from .velocity import VelocityEstimate, carriers

#: Singular values of the scaled Jacobian below this fraction of the largest are null directions
#: (the steps of the fit leave them); with MARGIN, what the verdict on a parameter takes.
RANK_TOLERANCE = 1e-7
#: A direction within this factor of RANK_TOLERANCE (either side) is marginal, neither null nor
#: determined. Analytic sensitivities resolve ~1e-9 of the largest (the hinge's spin under a
#: controller 1e-9 off the fitted mass), differences of runs ~1e-8 (the pinv spin at most guesses
#: before `OutputError.difference_basis` made it exact). The hinge's spin sits in the band for a
#: guess within ~1e-6 of the true mass (its singular value ~ 1.3 x the guess's relative error).
MARGIN = 10.0
#: A step smaller than this fraction of the parameter's standard deviation changes no conclusion.
STATISTICAL_TOL = 1e-2
#: A Jacobian is refreshed when a step is more than this fraction of the one before it.
REFRESH_RATE = 0.1
#: Right-hand sides a fit's run of a rigid model may take per sample of the data (at least
#: FIT_MIN_EVALUATIONS) before it counts as running away: a run near the data's motion takes well
#: under one per sample (140-650 for 1001 samples in the plane, at most ~2300 in space), while a
#: trial theta whose closed loop is unstable (a hinged satellite whirling up under a wrong guess)
#: would spend the general budget, 200 000, and 6-20 s, to say so.
FIT_EVALUATIONS_PER_SAMPLE = 20
FIT_MIN_EVALUATIONS = 20_000


def run_budget(samples: int, rigid: bool) -> int | None:
    """The right-hand sides a run of a rigid model over `samples` samples of data may take before it
    counts as running away (None: the general budget, for models with springs)."""
    return max(FIT_EVALUATIONS_PER_SAMPLE * samples, FIT_MIN_EVALUATIONS) if rigid else None


class Residual(Protocol):
    """r(theta): what a least-squares fit minimises, one or many thetas at a time."""

    def __call__(self, theta: np.ndarray) -> np.ndarray: ...

    def residuals_many(self, thetas: np.ndarray) -> np.ndarray: ...


class OutputError:
    """q_model(theta) - q_data on the measured channels (configuration coordinates of the VMS).

    `analytic`: a rigid weld or hinge capture, whose residual and Jacobian come from one integration
    of the motion and its forward sensitivities (`jacobian`, `vmscap.variational`), and whose
    batches of thetas share one Pinocchio model per role whatever their satellites. Otherwise (pinv,
    flexible links) Jacobians are differences of runs."""

    def __init__(self, scenario, meas, control, capture: str, parameters, progress=None):
        self.scenario, self.meas, self.control, self.capture = scenario, meas, control, capture
        self.parameters = parameters
        self.progress = progress  # hears progress(n) after every n runs of the model
        self.index = [scenario.vms.coordinate_names.index(n) for n in meas.names]
        self.data = meas.values.ravel()
        self.calls = 0
        self.analytic = supported(scenario, capture, control)
        rigid = self.analytic or capture == "pinv"  # no springs, whose fast modes take their own steps
        self.budget = run_budget(len(meas.t), rigid)
        self._loop: ClosedLoopSensitivities | None = None
        self._last: tuple[bytes, np.ndarray, np.ndarray] | None = None  # the last jacobian's theta, r, J

    def _count(self, runs: int) -> None:
        self.calls += runs
        if self.progress is not None:
            self.progress(runs)

    def _sensitivities(self) -> ClosedLoopSensitivities:
        if self._loop is None:
            self._loop = ClosedLoopSensitivities(self.scenario, self.capture, self.control)
        return self._loop

    def _run(self, thetas: np.ndarray, sensitivities: bool):
        """The motion of the thetas (K, n) (and its derivatives) by `variational`."""
        cases = self.parameters.cases(self.scenario, thetas, self.control.guess_mass)
        inertial = np.array([self.parameters.inertia_jacobian(self.scenario, th) for th in thetas])
        scale = self.parameters.scale(self.scenario, thetas[0])
        gathering = together.current()
        if gathering is not None:  # many fits at once: this run joins the others' batch
            return gathering.ask(self._batch_key(), self._sensitivities, cases, self.meas.t, inertial, scale,
                                 sensitivities, self.parameters.tolerances, self.budget)
        return self._sensitivities().run(cases, self.meas.t, inertial=inertial, sensitivities=sensitivities,
                                         scale=scale, budget=self.budget, **self.parameters.tolerances)

    def _batch_key(self) -> tuple:
        """What runs of other fits must share with this one's to ride in one batch: everything
        `ClosedLoopSensitivities` holds but the satellite's inertia, twist and the guess."""
        sc, control = self.scenario, self.control
        sim = sc.spec.simulation
        return (str(sc.spec.path), self.capture, sim.restitution, sc.p0.tobytes(), sc.pdot0.tobytes(),
                sc.psi0.tobytes(), control.actuated, np.asarray(control.kp, float).tobytes(),
                np.asarray(control.damping_ratio, float).tobytes(), control.desired_position, control.model,
                self.meas.t.tobytes(), tuple(sorted(self.parameters.tolerances.items())), self.parameters.names)

    def predict(self, theta: np.ndarray) -> np.ndarray:
        check_wall_time()  # the fit's cap (`identify`): a failed run below is a residual, this is not
        if not self.parameters.valid(theta):
            return np.full(self.meas.values.shape, np.inf)
        self._count(1)
        try:
            if self.analytic:  # no model to build for this theta (in space, building one costs seconds)
                return self._run(np.asarray(theta, float)[None], False).q[:, 0, self.index]
            sc = self.parameters.scenario(self.scenario, theta)
            Q = sc.run(times=self.meas.t, capture=self.capture, control=self.control, budget=self.budget,
                       **self.parameters.tolerances).q
        except WallTimeExceeded:
            raise
        except (VmscapError, np.linalg.LinAlgError):
            return np.full(self.meas.values.shape, np.inf)
        return Q[:, self.index]

    def jacobian(self, theta: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """r(theta) and dr/dtheta (len(data), n) from one integration with forward sensitivities
        (`analytic` models only); an invalid theta or a failed run gives r = inf, J = NaN. The last
        theta's are kept: the fit's verdict asks again for its last step's."""
        theta = np.asarray(theta, float)
        if self._last is not None and self._last[0] == theta.tobytes():
            return self._last[1].copy(), self._last[2].copy()
        failed = np.full(self.data.size, np.inf), np.full((self.data.size, len(theta)), np.nan)
        if not self.parameters.valid(theta):
            return failed
        self._count(1)
        check_wall_time()
        try:
            run = self._run(theta[None], True)
        except WallTimeExceeded:
            raise
        except (VmscapError, np.linalg.LinAlgError):
            return failed
        assert run.dq is not None
        r, J = run.q[:, 0, self.index].ravel() - self.data, run.dq[:, 0, self.index].reshape(self.data.size, -1)
        self._last = (theta.tobytes(), r, J)
        return r.copy(), J.copy()

    def impact_map(self, theta: np.ndarray) -> np.ndarray:
        """d v+ / d twist (n_v, n_twist): the system's velocity just after the impact per unit of
        each component of the pre-impact twist, at theta's inertia (the map is linear)."""
        twist = np.arange(len(theta))[self.parameters.twist]

        def after(values) -> np.ndarray:
            th = np.array(theta, float)
            th[twist] = values
            return self.parameters.scenario(self.scenario, th).impact(self.capture).velocity

        rest = after(np.zeros(len(twist)))
        return np.column_stack([after(e) - rest for e in np.eye(len(twist))])

    def difference_basis(self, theta: np.ndarray, free, steps) -> np.ndarray:
        """Displacements (columns, in units of each free component's step) to difference the motion
        along: one per free component, except the twist's, which are the directions of the free
        twist components that the impact maps onto some post-impact velocity. The motion depends on
        the pre-impact twist only through that velocity, so a twist direction the map annuls changes
        nothing: it is left out, and the Jacobian is exactly null along it instead of round-off
        (`free_jacobian`)."""
        free, steps = np.asarray(free, int), np.asarray(steps, float)
        twist = np.arange(len(theta))[self.parameters.twist]
        cols = [j for j, i in enumerate(free) if i in twist]
        others = [j for j in range(len(free)) if j not in cols]
        basis = np.eye(len(free))[:, others]
        if not cols:
            return basis
        T = self.impact_map(theta)[:, free[cols] - twist[0]] * steps[cols]
        _, s, Vt = np.linalg.svd(T, full_matrices=True)
        rank = int(np.sum(s > VELOCITY_RANK_TOLERANCE * s[0])) if s.size and s[0] > 0 else 0
        seen = np.zeros((len(free), rank))
        seen[cols] = Vt[:rank].T
        return np.hstack([basis, seen])

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        return self.predict(theta).ravel() - self.data

    def residuals_many(self, thetas: np.ndarray) -> np.ndarray:
        """Residuals (K, len(data)) of K parameter sets: one batched integration (`batch`) for a
        single-tree capture model, which also gives all of them the same step sequence (smooth
        finite differences); case by case for pinv."""
        thetas = np.asarray(thetas, float)
        if self.capture == "pinv" or not all(self.parameters.valid(th) for th in thetas):
            return np.array([self(th) for th in thetas])
        self._count(len(thetas))
        check_wall_time()
        try:
            if self.analytic:  # one shared model whatever the satellites
                Q = self._run(thetas, False).q
            else:
                cases = self.parameters.cases(self.scenario, thetas, self.control.guess_mass)
                Q = run_cases(self.scenario, cases, times=self.meas.t, capture=self.capture, control=self.control,
                              **self.parameters.tolerances).q
        except WallTimeExceeded:
            raise
        except (VmscapError, np.linalg.LinAlgError):
            return np.full((len(thetas), self.data.size), np.inf)
        return Q[:, :, self.index].transpose(1, 0, 2).reshape(len(thetas), -1) - self.data


class Fit(NamedTuple):
    """A Levenberg-Marquardt result: theta, the residual there, the last Jacobian of the free
    components (at most one step old), the iterations taken, and whether it converged (not: out
    of iterations, or a start the model runs away from)."""

    theta: np.ndarray
    residual: np.ndarray
    jacobian: np.ndarray
    iterations: int
    converged: bool = False


def levenberg_marquardt(f: Residual, theta0, scale, free, first=None, max_iter: int = 30, tol: float = 1e-8,
                        geodesic: bool = False) -> Fit:
    """Minimise |f(theta)|^2 over the `free` components of theta (the rest held), in units of
    `scale`; converged when the next step would move no parameter by more than `tol` of its scale.

    Each Jacobian costs a batch of simulations, each step one: a Jacobian is kept while the steps
    it gives shrink fast (a chord iteration, converging as fast as the Jacobian changes, which
    near the minimum is little) and refreshed when a step fails or shrinks by less than
    REFRESH_RATE. first = (r, J) at theta0, if known. geodesic: add the geodesic acceleration
    (Transtrum and Sethna, 2012), one more run per step, which follows curved valleys where plain
    steps crawl. A theta0 whose model fails (runs away) is returned as it is, its residual
    infinite; a Jacobian that fails where its residual did not (a longer run with the
    sensitivities) leaves the last one in use.
    """
    theta = np.array(theta0, float)
    free = np.asarray(free, int)
    steps = 1e-6 * scale[free]
    r, J = first if first is not None else free_jacobian(f, theta, free, steps)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J))):
        return Fit(theta, r, J, 0)
    cost, fresh, last, lam, it = float(r @ r), True, np.inf, 1e-6, 0
    converged = False
    for it in range(1, max_iter + 1):
        U, s, Vt = np.linalg.svd(J * scale[free], full_matrices=False)
        keep = s > RANK_TOLERANCE * s[0]
        g = U[:, keep].T @ r
        delta = _step(U, s, Vt, keep, g, lam)
        # converged: the step is below tol, or below STATISTICAL_TOL of a standard deviation
        std = np.sqrt(cost / max(r.size - len(free), 1) * np.sum((Vt[keep].T / s[keep]) ** 2, axis=1))
        if np.max(np.abs(delta) / np.maximum(tol, STATISTICAL_TOL * std)) < 1.0:
            converged = True
            break
        for _ in range(12):
            if geodesic:
                delta = _accelerated(f, theta, free, scale, r, J, (U, s, Vt, keep), lam, delta)
            trial = _put(theta, free, theta[free] + scale[free] * delta)
            r_new = f(trial)
            cost_new = float(r_new @ r_new)
            if np.isfinite(cost_new) and cost_new <= cost:
                break
            if not fresh:  # a stale Jacobian first, damping after
                r, J = _refreshed(f, theta, free, steps, r, J)
                U, s, Vt = np.linalg.svd(J * scale[free], full_matrices=False)
                keep = s > RANK_TOLERANCE * s[0]
                g, fresh = U[:, keep].T @ r, True
            else:
                lam *= 10.0
            delta = _step(U, s, Vt, keep, g, lam)
        else:
            converged = True
            break  # no step lowers the cost: at the minimum to round-off
        size = float(np.max(np.abs(delta)))
        theta, r, cost = trial, r_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        fresh = size > REFRESH_RATE * last
        if fresh:
            r_J = _refreshed(f, theta, free, steps, r, J)
            fresh = r_J[1] is not J
            r, J = r_J
        last = size
    return Fit(theta, r, J, it, converged)


def _refreshed(f, theta, free, steps, r, J) -> tuple[np.ndarray, np.ndarray]:
    """(r, J) at theta anew, or the given ones if the new Jacobian is not finite."""
    r_new, J_new = free_jacobian(f, theta, free, steps)
    if np.all(np.isfinite(r_new)) and np.all(np.isfinite(J_new)):
        return r_new, J_new
    return r, J


def _accelerated(f, theta, free, scale, r, J, svd, lam, delta, h: float = 0.1, ratio: float = 0.75) -> np.ndarray:
    """delta + a/2, a the geodesic acceleration from the second directional derivative of the
    residual along delta (a finite difference of step h); delta alone if |a| > ratio |delta|."""
    U, s, Vt, keep = svd
    r_h = f(_put(theta, free, theta[free] + h * scale[free] * delta))
    if not np.all(np.isfinite(r_h)):
        return delta
    r_vv = (2.0 / h) * ((r_h - r) / h - (J * scale[free]) @ delta)
    a = _step(U, s, Vt, keep, U[:, keep].T @ r_vv, lam)
    return delta + 0.5 * a if np.linalg.norm(a) <= ratio * np.linalg.norm(delta) else delta


def _step(U, s, Vt, keep, g, lam) -> np.ndarray:
    """The Levenberg-Marquardt step in scaled units, through the SVD of the scaled Jacobian."""
    return -(Vt[keep].T @ (s[keep] / (s[keep] ** 2 + lam * s[0] ** 2) * g))


def free_jacobian(f: Residual, theta, free, steps) -> tuple[np.ndarray, np.ndarray]:
    """The residual at theta and its Jacobian in the `free` components: from the residual's own
    sensitivities when it has them (`OutputError.analytic`), else forward differences, all from one
    batch (one step sequence: smooth differences), along the residual's `difference_basis` when it
    has one (the twist only where the impact sees it) and the components' axes otherwise."""
    analytic = getattr(f, "jacobian", None) if getattr(f, "analytic", False) else None
    if analytic is not None:
        r, J = analytic(np.asarray(theta, float))
        return r, J[:, np.asarray(free, int)]
    theta = np.asarray(theta, float)
    free, steps = np.asarray(free, int), np.asarray(steps, float)
    along = getattr(f, "difference_basis", None)
    basis = np.eye(len(free)) if along is None else along(theta, free, steps)
    thetas = np.array([theta] + [_put(theta, free, theta[free] + steps * b) for b in basis.T])
    R = f.residuals_many(thetas)
    D = (R[1:] - R[0]).T  # per unit step along each displacement
    return R[0], (D @ basis.T) / steps


def _put(theta, free, values):
    out = theta.copy()
    out[free] = values
    return out


@dataclass(frozen=True, eq=False)
class ParameterFit:
    """theta and its standard deviations (NaN where not identifiable), the verdict on each
    parameter (`identifiable`: determined; `marginal`: fitted, but barely determined; neither: not
    identifiable, no number), how the reported velocity components shift per unit of a hidden
    one, and the fit's details."""

    theta: np.ndarray
    std: np.ndarray
    identifiable: tuple[bool, ...]
    coupling: dict
    details: dict
    marginal: tuple[bool, ...] = ()
    weakest: np.ndarray | None = None  # the reported parameters' least determined direction, in theta's units
    weakest_std: float = np.inf  # the standard deviation along it, in its units
    weakest_seen: float = 1.0  # its singular value relative to the largest: how much the joints see of it
    weakest_twist: float = 0.0  # the share of the twist in it (of its squared norm, in scaled units)

    def reported(self, i: int) -> bool:
        """Whether parameter i gets a number: determined or marginal."""
        return self.identifiable[i] or bool(self.marginal and self.marginal[i])


#: Passes of the fit, each holding what the structure at the last solution found null.
PASSES = 3


def fit(scenario, meas, control, capture: str, theta0, parameters, progress=None) -> ParameterFit:
    """The nonlinear output-error fit of `parameters` from theta0, with identifiability.

    The null directions of the sensitivities decide which parameters the data determine (they
    depend on the capture model and on the measured channels, not on the noise), at the solution
    (the module's docstring): the first pass holds what is null at the start, a pass from the
    solution follows if the solution's null set differs, and the last solution's structure is the
    verdict. A start whose twist is zero (a satellite "at rest", nothing known) fits the twist
    first, the inertia held: until the satellite moves relative to the arm, nothing tells its
    inertia. Raises SimulationError when the model runs away from the start itself. progress(n)
    hears every n runs of the model.
    """
    f = OutputError(scenario, meas, control, capture, parameters, progress)
    theta0 = np.array(theta0, float)
    n = len(theta0)
    everything = np.arange(n)
    twist = everything[parameters.twist]
    scale = parameters.scale(scenario, theta0)
    steps = 1e-6 * scale
    if not np.any(theta0[twist]):
        theta0 = levenberg_marquardt(f, theta0, scale, twist, max_iter=8, tol=1e-4).theta
    r, J_all = free_jacobian(f, theta0, everything, steps)
    if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J_all))):
        raise SimulationError(f"nonlinear: the model runs away from the start theta = "
                              f"{np.array2string(theta0, precision=6)} (an unstable closed loop there)")
    held = structure(J_all * parameters.scale(scenario, theta0))[0]  # in the units of the point judged
    _not_identifiable(held, parameters)
    theta, iterations, passes = theta0, 0, 0
    while True:
        passes += 1
        free = [i for i in everything if i not in held]
        start = theta.copy()
        start[[i for i in held if i in twist]] = 0.0  # the thesis's assumption for a hidden component
        first = (r, J_all[:, free]) if np.array_equal(start, theta) else None
        result = levenberg_marquardt(f, start, scale, free, first=first, geodesic=not scenario.kinematics.planar)
        theta, iterations, converged = result.theta, iterations + result.iterations, result.converged
        r, J_all = free_jacobian(f, theta, everything, steps)  # the verdict's sensitivities, at the solution
        if not (np.all(np.isfinite(r)) and np.all(np.isfinite(J_all))):
            raise SimulationError("nonlinear: the sensitivities cannot be integrated at the solution theta = "
                                  f"{np.array2string(theta, precision=6)}")
        null, weak = structure(J_all * parameters.scale(scenario, theta))
        if sorted(null) == sorted(held) or passes == PASSES:
            break
        held = null
        _not_identifiable(held, parameters)
    hidden = sorted(held)
    unsettled = set(null) ^ set(held)  # the passes ran out with the null set still moving: no firm verdict
    marginal = [i for i in everything if (i in weak or i in unsettled) and i not in hidden]
    free = [i for i in everything if i not in hidden]
    names = parameters.names
    coupling = {}
    held_twist = [i for i in hidden if i in twist]
    J = J_all[:, free]
    if held_twist:  # how the reported components would move per unit of a hidden one
        shift = -np.linalg.lstsq(J, J_all[:, held_twist], rcond=None)[0]
        for j, i in enumerate(free):
            for k, h in enumerate(held_twist):
                if i in twist and abs(shift[j, k]) > 0:
                    coupling[f"{names[i]} per {names[h]}"] = float(shift[j, k])
    sigma2 = float(r @ r) / max(r.size - len(free), 1)
    _, s, Vt = np.linalg.svd(J * scale[free], full_matrices=False)
    std = np.full(n, np.nan)
    with np.errstate(divide="ignore"):
        std[free] = scale[free] * np.sqrt(sigma2 * np.sum((Vt.T / s) ** 2, axis=1))
    weakest = np.zeros(n)
    weakest[free] = scale[free] * Vt[-1]
    weakest_std = float(np.sqrt(sigma2) / s[-1]) if s[-1] > 0 else np.inf
    weakest_seen = float(s[-1] / s[0]) if s[0] > 0 else 0.0
    weakest_twist = float(sum(Vt[-1][j] ** 2 for j, i in enumerate(free) if i in twist))
    s_all = np.linalg.svd(J_all * parameters.scale(scenario, theta), compute_uv=False)
    verdict = {names[i]: "not identifiable" if i in hidden else "marginal" if i in marginal else "identifiable"
               for i in everything}
    details = {"iterations": iterations, "passes": passes, "converged": converged, "model_runs": f.calls,
               "residual_rms": float(np.sqrt(np.mean(r**2))), "cost": float(r @ r),
               "capture": capture, "channels": list(meas.names), "parameters": list(names), "verdict": verdict,
               "singular_values": (s_all / s_all[0]).tolist()}
    return ParameterFit(theta, std, tuple(verdict[names[i]] == "identifiable" for i in everything), coupling, details,
                        tuple(i in marginal for i in everything), weakest, weakest_std,
                        weakest_seen, weakest_twist)


def _not_identifiable(hidden, parameters) -> None:
    if set(parameters.inertial) <= set(hidden):
        raise NotIdentifiable("nonlinear: the measured motion does not determine the satellite's mass or inertia "
                              "(a null direction of the sensitivities)")


def velocity_estimate(result: ParameterFit, parameters, channels) -> VelocityEstimate:
    """The twist part of a fit as the velocity every method reports: a number for a determined or
    marginal component, observable only for a determined one."""
    idx = np.arange(len(result.theta))[parameters.twist]
    names = parameters.names
    values = tuple(float(result.theta[i]) if result.reported(i) else None for i in idx)
    stds = tuple(float(result.std[i]) if result.reported(i) else None for i in idx)
    observable = {names[i]: result.identifiable[i] for i in idx}
    hidden = [names[i] for i in idx if not result.reported(i)]
    weak = [names[i] for i in idx if result.reported(i) and not result.identifiable[i]]
    notes = []
    if hidden:
        listed = ", ".join(hidden)
        notes.append(f"{listed} not observable: the measured channels ({', '.join(channels)}) do not depend on it; "
                     f"the other components assume {listed} = 0 and shift by velocity_coupling per unit of it")
    if weak:
        notes.append(f"{', '.join(weak)} marginal: the measured channels barely depend on it (a direction of the "
                     "sensitivities within a factor of the rank tolerance); its number is little more than the "
                     "start's, and the verdict on it is not firm")
    return VelocityEstimate(values, stds, observable, "; ".join(notes), dict(result.coupling))


def structure(Js: np.ndarray) -> tuple[list[int], list[int]]:
    """The parameters that carry the null directions of the scaled Jacobian Js (relative singular
    value below RANK_TOLERANCE / MARGIN), and those that carry its marginal ones (below
    RANK_TOLERANCE * MARGIN): each direction's largest component, the smallest directions first
    and a component taken once (`velocity.carriers`)."""
    _, s, Vt = np.linalg.svd(Js, full_matrices=False)  # Js has more rows than columns: every direction
    relative = s / s[0] if s.size and s[0] > 0 else np.zeros_like(s)
    order = np.argsort(relative, kind="stable")
    n_null = int(np.sum(relative < RANK_TOLERANCE / MARGIN))
    n_weak = int(np.sum(relative < RANK_TOLERANCE * MARGIN))
    carried = carriers(Vt[order[:n_weak]].T)
    return carried[:n_null], carried[n_null:]


#: The continuation start's window: this fraction of the record, at least MIN_WINDOW samples.
WINDOW = 0.3
MIN_WINDOW = 20


def continued_fit(scenario, meas, control, capture: str, theta0, parameters, fraction: float = WINDOW,
                  progress=None) -> ParameterFit:
    """The fit from theta0 by continuation in time: the twist (the inertia held), then every
    parameter, on the first `fraction` of the record, then the whole record from there. Early on,
    the motion is nearly linear in the parameters and a start some way off still lies in the
    right basin; later, a hinged satellite's whirl, which grows with the errors in mass and spin,
    makes the cost many-valleyed (a start that a fit of the whole record takes to a worse minimum)."""
    theta = np.array(theta0, float)
    k = meas.t <= meas.t[0] + fraction * (meas.t[-1] - meas.t[0])
    if np.sum(k) >= MIN_WINDOW:
        short = replace(meas, t=meas.t[k], values=meas.values[k])
        f = OutputError(scenario, short, control, capture, parameters, progress)
        twist = np.arange(len(theta))[parameters.twist]
        prefit = levenberg_marquardt(f, theta, parameters.scale(scenario, theta), twist, max_iter=8, tol=1e-4)
        if np.all(np.isfinite(prefit.residual)):
            theta = prefit.theta
        try:
            theta = fit(scenario, short, control, capture, theta, parameters, progress).theta
        except (NotIdentifiable, SimulationError):
            pass  # the window alone tells too little, or runs away from there: the whole record from theta
    return fit(scenario, meas, control, capture, theta, parameters, progress)
