"""Mass from each joint alone (§5.1): the joints decoupled, eqs. (5.11)-(5.20).

Each moving joint i is taken as m~_i(m) e'' + m^_i k_d e' + m^_i k_p e = 0 (5.11), m~_i the i-th
diagonal entry of the linearised mass matrix (the other joints' accelerations set to zero), so
that xi' = xi sqrt(m^_i / m~_i) (5.13). Each method gives one mass per moving joint; the result is
their mean (§6.1), a joint that does not move being left out.
"""

from __future__ import annotations

import numpy as np

from ..trajectory import find_peak
from .linearised import LinearModel

#: Masses are searched over guess / SPAN ... guess * SPAN.
SPAN = 100.0


def _roots(f, guess: float) -> float | None:
    """The root of f(m) nearest to the guess (in log m), by sign changes on a log grid and Brent."""
    from scipy.optimize import brentq

    grid = guess * np.logspace(-np.log10(SPAN), np.log10(SPAN), 241)
    values = np.array([f(m) for m in grid])
    roots = []
    for a, b, fa, fb in zip(grid, grid[1:], values, values[1:]):
        if np.isfinite(fa) and np.isfinite(fb) and fa * fb <= 0:
            roots.append(brentq(f, a, b, xtol=1e-12 * a, rtol=1e-14) if fa != fb else a)
    if not roots:
        return None
    return min(roots, key=lambda m: abs(np.log(m / guess)))


def grid_then_bounded(cost, guess: float, points: int = 81, xatol: float = 1e-10) -> float:
    """Minimise a cost over m > 0: a log grid of `points`, then a bounded search around its best
    point to `xatol` in log m."""
    from scipy.optimize import minimize_scalar

    grid = guess * np.logspace(-np.log10(SPAN), np.log10(SPAN), points)
    k = int(np.argmin([cost(m) for m in grid]))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    res = minimize_scalar(lambda u: cost(np.exp(u)), bounds=(np.log(lo), np.log(hi)), method="bounded",
                          options={"xatol": xatol})
    return float(np.exp(res.x))


def _per_joint(model: LinearModel, y: dict, solve) -> dict:
    """{joint: solve(i, joint)} over the model's joints present in the data."""
    return {name: solve(i, name) for i, name in enumerate(model.names) if name in y}


def _closed_loop_ratio(model: LinearModel, i: int, m: float) -> float:
    """m^_i / m~_i(m): the factor (5.12) puts on the gains of joint i."""
    return model.M_hat[i, i] / model.decoupled_masses(m)[i]


def position_roots(model: LinearModel, t, y: dict, rates: dict) -> dict:
    """(5.14): the peak (t*, q*) of the data, then q_i(t*, m) = q* solved for m."""

    def solve(i, name):
        value, t_peak = find_peak(t, y[name] - model.q_d[i])
        return _roots(lambda m: model.decoupled_response(i, m, [t_peak], rates[name])[0] - model.q_d[i] - value,
                      model.guess_mass)

    return _per_joint(model, y, solve)


def mass_fit(model: LinearModel, t, y: dict, rates: dict) -> dict:
    """§5.1.1.2: least squares of the decoupled closed-form response over m, joint by joint."""

    def solve(i, name):
        return grid_then_bounded(
            lambda m: float(np.sum((model.decoupled_response(i, m, t, rates[name]) - y[name]) ** 2)), model.guess_mass)

    return _per_joint(model, y, solve)


def peak_time(xi: float, wn: float) -> float:
    """Time of the first extremum of e'' + 2 xi wn e' + wn^2 e = 0 from e(0) = 0, e'(0) != 0:
    arccos(xi) / omega_d when underdamped, the root of (5.19)-(5.20); 1/wn critically damped;
    ln(s2/s1)/(s1 - s2) overdamped."""
    if abs(xi - 1.0) < 1e-12:
        return 1.0 / wn
    if xi < 1.0:
        return float(np.arccos(xi) / (wn * np.sqrt(1.0 - xi**2)))
    root = np.sqrt(xi**2 - 1.0)
    s1, s2 = -wn * (xi - root), -wn * (xi + root)
    return float(np.log(s2 / s1) / (s1 - s2))


def derivative_roots(model: LinearModel, t, y: dict, rates: dict) -> dict:
    """(5.19)-(5.20): the peak time t* of the data gives the closed-loop damping, then m by (5.13)."""

    def solve(i, name):
        _, t_peak = find_peak(t, y[name] - model.q_d[i])
        xi = model.kd[i] / (2 * np.sqrt(model.kp[i]))

        def f(m):
            ratio = _closed_loop_ratio(model, i, m)
            return peak_time(xi * np.sqrt(ratio), np.sqrt(model.kp[i] * ratio)) - t_peak

        return _roots(f, model.guess_mass)

    return _per_joint(model, y, solve)


def damping_fit(model: LinearModel, t, y: dict, rates: dict) -> dict:
    """§5.1.2.2: fit xi' and omega_n' of (5.18) freely, then m from both by (5.13)."""
    from scipy.optimize import least_squares

    from ..control import error_response

    def solve(i, name):
        xi0, kp = model.kd[i] / (2 * np.sqrt(model.kp[i])), model.kp[i]
        e = y[name] - model.q_d[i]

        def residual(u):
            xi, wn = np.exp(u)
            return error_response(0.0, rates[name], wn**2, 2 * xi * wn, t) - e

        fit = least_squares(residual, np.log([xi0, np.sqrt(kp)]), xtol=1e-14, ftol=1e-14, gtol=1e-14)
        xi_fit, wn_fit = np.exp(fit.x)
        ratio = 0.5 * ((xi_fit / xi0) ** 2 + wn_fit**2 / kp)  # m^/m~ from the damping and from the frequency
        return model.mass_from_decoupled(i, model.M_hat[i, i] / ratio)

    return _per_joint(model, y, solve)


METHODS = {
    "position-roots": position_roots,
    "mass-fit": mass_fit,
    "derivative-roots": derivative_roots,
    "damping-fit": damping_fit,
}
