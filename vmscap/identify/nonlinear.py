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
from .velocity import COMPONENTS, VelocityEstimate, carriers

PARAMS = ("mass", *COMPONENTS)
#: Singular values of the scaled Jacobian below this fraction of the largest are null directions.
RANK_TOLERANCE = 1e-7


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
            *_, Q, _ = sc.run(times=self.meas.t, capture=self.capture, control=self.control)
        except VmscapError:
            return np.full(self.data.shape, np.inf)
        return Q[:, self.index]

    def __call__(self, theta: np.ndarray) -> np.ndarray:
        return self.predict(theta).ravel() - self.data


def _jacobian(f, theta, r0, steps) -> np.ndarray:
    cols = []
    for i, h in enumerate(steps):
        x = theta.copy()
        x[i] += h
        cols.append((f(x) - r0) / h)
    return np.column_stack(cols)


def levenberg_marquardt(f, theta0, scale, free, J0=None, max_iter: int = 30, tol: float = 1e-9):
    """Minimise |f(theta)|^2 over the `free` components of theta (the rest held), in units of
    `scale`. Stops when a step moves no parameter by more than `tol` of its scale. Returns theta,
    the residual, the Jacobian of the free components at the last linearisation, iterations.
    J0, if given, is the Jacobian at theta0."""
    theta = np.array(theta0, float)
    free = np.asarray(free, int)
    steps = 1e-6 * scale[free]
    r = f(theta)
    cost = float(r @ r)
    J = J0 if J0 is not None else _jacobian(lambda x: f(_put(theta, free, x)), theta[free], r, steps)
    lam = 1e-6
    it = 0
    for it in range(1, max_iter + 1):
        U, s, Vt = np.linalg.svd(J * scale[free], full_matrices=False)
        keep = s > RANK_TOLERANCE * s[0]
        g = U[:, keep].T @ r
        for _ in range(12):
            delta = -(Vt[keep].T @ (s[keep] / (s[keep] ** 2 + lam * s[0] ** 2) * g))
            trial = _put(theta, free, theta[free] + scale[free] * delta)
            r_new = f(trial)
            cost_new = float(r_new @ r_new)
            if np.isfinite(cost_new) and cost_new <= cost:
                break
            lam *= 10.0
        else:
            break  # no step lowers the cost: at the minimum to round-off
        theta, r, cost = trial, r_new, cost_new
        lam = max(lam / 10.0, 1e-12)
        if np.max(np.abs(delta)) < tol:
            break
        J = _jacobian(lambda x: f(_put(theta, free, x)), theta[free], r, steps)
    return theta, r, J, it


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
    r0 = f(theta0)
    J_all = _jacobian(f, theta0, r0, 1e-6 * scale)
    hidden = _hidden(J_all * scale, [0, 1, 2, 3])
    if 0 in hidden:
        raise NotIdentifiable("nonlinear: the measured motion does not determine the satellite's mass "
                              "(a null direction of the sensitivities)")
    free = [i for i in range(4) if i not in hidden]
    J0 = J_all[:, free]
    if hidden and np.any(theta0[hidden] != 0):
        theta0[hidden] = 0.0
        J0 = None
    theta, r, J, iters = levenberg_marquardt(f, theta0, scale, free, J0=J0)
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
    _, s, Vt = np.linalg.svd(Js, full_matrices=True)
    rank = int(np.sum(s > RANK_TOLERANCE * s[0]))
    return [free[i] for i in carriers(Vt[rank:].T)]
