"""Mass from the coupled linearised model (§5.2), both joints at once.

The linear ODE (5.7) is solved exactly by matrix exponentials (where the thesis used Maple), and
the mass minimises
- ``coupled-continuous``: Gamma(m) = int_0^T sum_i [q_i(m, t) - q_i,data(t)]^2 dt   (5.21)-(5.22),
  the integral by Simpson's rule on the data's samples;
- ``coupled-discrete``: Gamma(m) = sum_{k=0}^{N_p} sum_i [q_i(m, kT/N_p) - q_i,data(kT/N_p)]^2   (5.23),
  the data interpolated at those instants (cubic spline), N_p = 5 as in the thesis.
"""

from __future__ import annotations

import numpy as np
from scipy.integrate import simpson
from scipy.interpolate import CubicSpline

from .decoupled import _grid_then_bounded
from .linearised import LinearModel


def _data(model: LinearModel, y: dict) -> np.ndarray:
    return np.column_stack([y[n] for n in model.names])


def continuous(model: LinearModel, t, y: dict, rates: dict) -> tuple[float, callable]:
    data = _data(model, y)
    v0 = np.array([rates[n] for n in model.names])

    def cost(m):
        return float(simpson(np.sum((model.response(m, t, v0) - data) ** 2, axis=1), x=t))

    def residual(m):
        return (model.response(m, t, v0) - data).ravel()

    return _grid_then_bounded(cost, model.guess_mass), residual


def discrete(model: LinearModel, t, y: dict, rates: dict, points: int = 5) -> tuple[float, callable]:
    data = _data(model, y)
    v0 = np.array([rates[n] for n in model.names])
    tk = np.linspace(0.0, t[-1], points + 1)
    dk = CubicSpline(t, data, axis=0)(tk)

    def residual(m):
        return (model.response(m, tk, v0) - dk).ravel()

    return _grid_then_bounded(lambda m: float(residual(m) @ residual(m)), model.guess_mass), residual
