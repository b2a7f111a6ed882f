"""Mass from the coupled linearised model (§5.2), both joints at once.

The linear ODE (5.7) is solved exactly by matrix exponentials (where the thesis used Maple), and
the mass minimises
- ``coupled-continuous``: Gamma(m) = int_0^T sum_i [q_i(m, t) - q_i,data(t)]^2 dt   (5.21)-(5.22),
  the integral by Simpson's rule on the data's samples;
- ``coupled-discrete``: Gamma(m) = sum_{k=0}^{N_p} sum_i [q_i(m, kT/N_p) - q_i,data(kT/N_p)]^2   (5.23),
  the data interpolated at those instants (cubic spline), N_p = 5 as in the thesis.

The initial rates come from the data at t = 0 as in the thesis (rates="data"), or, with
rates="fit", are fitted with the mass: q(t) is linear in them, so for each m they follow from a
linear least-squares problem (variable projection). The second is what noisy data need: a
derivative read off noisy samples is far worse than the samples.
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from .decoupled import grid_then_bounded
from .linearised import LinearModel


def _data(model: LinearModel, y: dict) -> np.ndarray:
    return np.column_stack([y[n] for n in model.names])


def _predictor(model: LinearModel, times, data, rates: dict | None):
    """q_model(m) at `times`: from the given rates, or with the rates that fit `data` best."""
    if rates is not None:
        v0 = np.array([rates[n] for n in model.names])
        return lambda m: model.response(m, times, v0)

    def predict(m):
        Phi = model.response_basis(m, times)
        v0, *_ = np.linalg.lstsq(Phi.reshape(-1, Phi.shape[2]), (data - model.q_d).ravel(), rcond=None)
        return model.q_d + Phi @ v0  # (fitted_rates, with the basis kept for the product)

    return predict


def fitted_rates(model: LinearModel, t, y: dict, m: float) -> dict[str, float]:
    """The initial rates that fit the data best for the mass m (the variable projection's inner
    problem): far better than a derivative read off noisy samples at t = 0."""
    data = _data(model, y)
    Phi = model.response_basis(m, t)
    v0, *_ = np.linalg.lstsq(Phi.reshape(-1, Phi.shape[2]), (data - model.q_d).ravel(), rcond=None)
    return dict(zip(model.names, map(float, v0)))


def continuous(model: LinearModel, t, y: dict, rates: dict | None, rough: bool = False) -> tuple[float, Callable]:
    """(5.21)-(5.22). rates=None fits the initial rates (variable projection). rough: a coarser
    search, to 1e-3 (a starting point for the nonlinear fit)."""
    from scipy.integrate import simpson

    data = _data(model, y)
    predict = _predictor(model, t, data, rates)

    def cost(m):
        return float(simpson(np.sum((predict(m) - data) ** 2, axis=1), x=t))

    def residual(m):
        return (predict(m) - data).ravel()

    if rough:
        return grid_then_bounded(cost, model.guess_mass, points=21, xatol=1e-3), residual
    return grid_then_bounded(cost, model.guess_mass), residual


def discrete(model: LinearModel, t, y: dict, rates: dict | None, points: int = 5) -> tuple[float, Callable]:
    """(5.23) on N_p + 1 instants. rates=None fits the initial rates (variable projection)."""
    from scipy.interpolate import CubicSpline

    data = _data(model, y)
    tk = np.linspace(0.0, t[-1], points + 1)
    dk = CubicSpline(t, data, axis=0)(tk)
    predict = _predictor(model, tk, dk, rates)

    def residual(m):
        return (predict(m) - dk).ravel()

    return grid_then_bounded(lambda m: float(residual(m) @ residual(m)), model.guess_mass), residual
