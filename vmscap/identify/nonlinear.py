"""``nonlinear``: the satellite's mass and pre-impact velocity fitted on the full nonlinear model.

The thesis fits a model linearised about the capture configuration, and its masses are off by up
to ~5 % for that reason alone (NOTES.md item 6). Here the model is the one that made the data: the
Pinocchio plant, the impact of the chosen capture model, and the computed-torque controller with
its known guessed mass. The parameters theta = (m, x_O-dot, y_O-dot, theta_O-dot) minimise the
output error sum |q_model(t_k; theta) - q_data(t_k)|^2 over the measured channels, by
Levenberg-Marquardt with finite-difference sensitivities, in scaled units and through an SVD, so
that a direction the data do not determine is found rather than followed.

Uncertainty: sigma^2 (J^T J)^-1 at the solution, sigma^2 from the residual (the data's own noise).
A parameter along a (numerically) null direction of J is not identifiable: for the mass that is
`NotIdentifiable`; for a velocity component it is reported without a number, the others fitted
with it at zero.
"""

from __future__ import annotations

import numpy as np

from ..errors import NotIdentifiable, VmscapError
from ..batch import Cases, run_cases
from .velocity import COMPONENTS, VelocityEstimate, carriers

PARAMS = ("mass", *COMPONENTS)
#: The fit's own simulations: their error (~1e-8 rad on the joints) is far below what a 1e-4
#: change of the mass moves them (~1e-5 rad), and they cost half the scenario's default 1e-10.
FIT_TOLERANCES = {"rtol": 1e-7, "atol": 1e-9}
#: Singular values of the scaled Jacobian below this fraction of the largest are null directions.
RANK_TOLERANCE = 1e-7
#: A step smaller than this fraction of the parameter's standard deviation changes no conclusion.
STATISTICAL_TOL = 1e-2
#: A Jacobian is refreshed when a step is more than this fraction of the one before it.
REFRESH_RATE = 0.1


class OutputError:
    """q_model(theta) - q_data on the measured channels."""

    def __init__(self, scenario, meas, control, capture: str):
        self.scenario, self.meas, self.control, self.capture = scenario, meas, control, capture
        self.index = [scenario.vms.coordinate_names.index(n) for n in meas.names]
        self.data = meas.values.ravel()
        self.calls = 0

    def predict(self, theta: np.ndarray) -> np.ndarray:
        if not theta[0] > 0:
            return np.full(self.data.shape, np.inf)
        self.calls += 1
        sc = self.scenario.with_satellite(mass=float(theta[0]), velocity=theta[1:4])
        try:
            *_, Q, _ = sc.run(times=self.meas.t, capture=self.capture, control=self.control, **FIT_TOLERANCES)
        except VmscapError:
            return np.full(self.data.shape, np.inf)
        return Q[:, self.index]

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        return self.predict(theta).ravel() - self.data

    def residuals_many(self, thetas: np.ndarray) -> np.ndarray:
        """Residuals (K, len(data)) of K parameter sets: one batched integration (`batch`) for a
        single-tree capture model, which also gives all of them the same step sequence (smooth
        finite differences); case by case for pinv."""
        thetas = np.asarray(thetas, float)
        if self.capture == "pinv" or np.any(thetas[:, 0] <= 0):
            return np.array([self(th) for th in thetas])
        self.calls += len(thetas)
        cases = Cases.of(self.scenario, velocity=thetas[:, 1:4], mass=thetas[:, 0], guess_mass=self.control.guess_mass,
                         n=len(thetas))
        try:
            _, Q, _, _ = run_cases(self.scenario, cases, times=self.meas.t, capture=self.capture, control=self.control,
                                   **FIT_TOLERANCES)
        except VmscapError:
            return np.full((len(thetas), self.data.size), np.inf)
        return Q[:, :, self.index].transpose(1, 0, 2).reshape(len(thetas), -1) - self.data


def levenberg_marquardt(f: OutputError, theta0, scale, free, first=None, max_iter: int = 30, tol: float = 1e-8,
                        geodesic: bool = False):
    """Minimise |f(theta)|^2 over the `free` components of theta (the rest held), in units of
    `scale`; converged when the next step would move no parameter by more than `tol` of its scale.

    Each Jacobian costs a batch of simulations, each step one: a Jacobian is kept while the steps
    it gives shrink fast (a chord iteration, converging as fast as the Jacobian changes, which
    near the minimum is little) and refreshed when a step fails or shrinks by less than
    REFRESH_RATE. first = (r, J) at theta0, if known. geodesic: add the geodesic acceleration
    (Transtrum and Sethna, 2012), one more run per step, which follows curved valleys where plain
    steps crawl. Returns theta, the residual, the last Jacobian of the free components (at most
    one step old), iterations.
    """
    theta = np.array(theta0, float)
    free = np.asarray(free, int)
    steps = 1e-6 * scale[free]
    r, J = first if first is not None else _free_jacobian(f, theta, free, steps)
    cost, fresh, last, lam, it = float(r @ r), True, np.inf, 1e-6, 0
    for it in range(1, max_iter + 1):
        U, s, Vt = np.linalg.svd(J * scale[free], full_matrices=False)
        keep = s > RANK_TOLERANCE * s[0]
        g = U[:, keep].T @ r
        delta = _step(U, s, Vt, keep, g, lam)
        # converged: the step is below tol, or below STATISTICAL_TOL of a standard deviation
        std = np.sqrt(cost / max(r.size - len(free), 1) * np.sum((Vt[keep].T / s[keep]) ** 2, axis=1))
        if np.max(np.abs(delta) / np.maximum(tol, STATISTICAL_TOL * std)) < 1.0:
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
                r, J = _free_jacobian(f, theta, free, steps)
                U, s, Vt = np.linalg.svd(J * scale[free], full_matrices=False)
                keep = s > RANK_TOLERANCE * s[0]
                g, fresh = U[:, keep].T @ r, True
            else:
                lam *= 10.0
            delta = _step(U, s, Vt, keep, g, lam)
        else:
            break  # no step lowers the cost: at the minimum to round-off
        size = float(np.max(np.abs(delta)))
        theta, r, cost = trial, r_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        if size > REFRESH_RATE * last:
            r, J = _free_jacobian(f, theta, free, steps)
            fresh = True
        else:
            fresh = False
        last = size
    return theta, r, J, it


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


def _free_jacobian(f: OutputError, theta, free, steps) -> tuple[np.ndarray, np.ndarray]:
    """The residual at theta and its forward-difference Jacobian in the `free` components, all
    from one batch (one step sequence: smooth differences)."""
    full = np.zeros(len(theta))
    full[free] = steps
    thetas = np.array([theta] + [theta + h * e for h, e in zip(full, np.eye(len(theta))) if h])
    R = f.residuals_many(thetas)
    return R[0], ((R[1:] - R[0]) / np.asarray(steps)[:, None]).T


def _put(theta, free, values):
    out = theta.copy()
    out[free] = values
    return out


def fit(scenario, meas, control, capture: str, theta0) -> tuple[float, float, VelocityEstimate, dict]:
    """The nonlinear output-error fit, with identifiability of each parameter.

    The null directions of the sensitivities at the start decide which parameters the data
    determine (they depend on the capture model and on the measured channels, not on the noise);
    the fit then runs over those, the others held at zero.
    """
    f = OutputError(scenario, meas, control, capture)
    theta0 = np.array(theta0, float)
    vscale = max(float(np.linalg.norm(theta0[1:3])), 1e-3)
    scale = np.array([theta0[0], vscale, vscale, vscale / scenario.satellite.radius])
    r0, J_all = _free_jacobian(f, theta0, np.arange(4), 1e-6 * scale)
    hidden = _hidden(J_all * scale, [0, 1, 2, 3])
    if 0 in hidden:
        raise NotIdentifiable("nonlinear: the measured motion does not determine the satellite's mass "
                              "(a null direction of the sensitivities)")
    free = [i for i in range(4) if i not in hidden]
    first = (r0, J_all[:, free])
    if hidden and np.any(theta0[hidden] != 0):
        theta0[hidden] = 0.0
        first = None
    theta, r, J, iters = levenberg_marquardt(f, theta0, scale, free, first=first)
    coupling = {}
    if hidden:  # how the reported components would move per unit of a hidden one
        shift = -np.linalg.lstsq(J, J_all[:, hidden], rcond=None)[0]
        for j, i in enumerate(free):
            for k, h in enumerate(hidden):
                if i and abs(shift[j, k]) > 0:
                    coupling[f"{PARAMS[i]} per {PARAMS[h]}"] = float(shift[j, k])
    dof = max(r.size - len(free), 1)
    sigma2 = float(r @ r) / dof
    cov = sigma2 * np.linalg.pinv(J.T @ J)
    std = np.zeros(4)
    std[free] = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    values = tuple(None if i in hidden else float(theta[i]) for i in (1, 2, 3))
    stds = tuple(None if i in hidden else float(std[i]) for i in (1, 2, 3))
    observable = {PARAMS[i]: i not in hidden for i in (1, 2, 3)}
    note = ""
    if hidden:
        names = ", ".join(PARAMS[h] for h in hidden)
        note = (f"{names} not observable: the measured channels ({', '.join(meas.names)}) do not depend on it; "
                f"the other components assume {names} = 0 and shift by velocity_coupling per unit of it")
    details = {"iterations": iters, "model_runs": f.calls, "residual_rms": float(np.sqrt(np.mean(r**2))),
               "capture": capture, "channels": list(meas.names)}
    return float(theta[0]), float(std[0]), VelocityEstimate(values, stds, observable, note, coupling), details


def _hidden(Js: np.ndarray, free) -> list[int]:
    """Parameters that carry the null directions of the scaled Jacobian."""
    _, s, Vt = np.linalg.svd(Js, full_matrices=False)  # Vt holds every right singular vector
    rank = int(np.sum(s > RANK_TOLERANCE * s[0]))
    return [free[i] for i in carriers(Vt[rank:].T)]
