"""Nelder-Mead's simplex search (Nelder & Mead 1965; reflection 1, expansion 2, contraction 1/2,
shrink 1/2), step for step as scipy.optimize.minimize(method="Nelder-Mead") takes it (Gao & Han's
non-adaptive coefficients, its ordering and its stopping test, scipy's BSD-licensed
`_minimize_neldermead`), so that the same function gives the same points: the grasp search's
refinement without importing scipy.optimize, which costs a fresh process about half a second.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


class _Spent(Exception):
    """The evaluations are spent: the step under way is dropped, as scipy's wrapper drops it."""


def nelder_mead(f: Callable[[np.ndarray], float], simplex, xatol: float, fatol: float, maxfev: int) -> np.ndarray:
    """The best vertex when the simplex (N + 1, N) spans at most xatol in every coordinate and
    fatol in value, or after maxfev evaluations of f."""
    sim = np.array(simplex, float)
    n = sim.shape[1]
    fsim = np.full(n + 1, np.inf)
    calls = 0

    def value(x) -> float:
        nonlocal calls
        if calls >= maxfev:
            raise _Spent
        calls += 1
        return float(f(np.array(x)))

    try:
        for k in range(n + 1):
            fsim[k] = value(sim[k])
    except _Spent:
        pass
    order = np.argsort(fsim)
    sim, fsim = sim[order], fsim[order]
    while calls < maxfev:
        with np.errstate(invalid="ignore"):  # inf - inf (vertices outside the domain): nan, not converged
            spread = np.max(np.abs(fsim[0] - fsim[1:]))
        if np.max(np.abs(sim[1:] - sim[0])) <= xatol and spread <= fatol:
            break
        try:
            _step(value, sim, fsim, n)
        except _Spent:
            pass
        order = np.argsort(fsim)
        sim, fsim = sim[order], fsim[order]
    return sim[0]


def _step(value, sim: np.ndarray, fsim: np.ndarray, n: int) -> None:
    """One reflection, then an expansion, a contraction or a shrink, in place."""
    xbar = np.add.reduce(sim[:-1], 0) / n
    xr = 2 * xbar - sim[-1]
    fxr = value(xr)
    if fxr < fsim[0]:
        xe = 3 * xbar - 2 * sim[-1]
        fxe = value(xe)
        sim[-1], fsim[-1] = (xe, fxe) if fxe < fxr else (xr, fxr)
    elif fxr < fsim[-2]:
        sim[-1], fsim[-1] = xr, fxr
    else:
        if fxr < fsim[-1]:  # outside the simplex: contract towards the reflection
            xc = 1.5 * xbar - 0.5 * sim[-1]
            fxc = value(xc)
            accepted = fxc <= fxr
            if accepted:
                sim[-1], fsim[-1] = xc, fxc
        else:  # inside
            xcc = 0.5 * xbar + 0.5 * sim[-1]
            fxcc = value(xcc)
            accepted = fxcc < fsim[-1]
            if accepted:
                sim[-1], fsim[-1] = xcc, fxcc
        if not accepted:  # shrink towards the best vertex
            for j in range(1, n + 1):
                sim[j] = sim[0] + 0.5 * (sim[j] - sim[0])
                fsim[j] = value(sim[j])
