"""Chebyshev-Picard integration of x' = f(x) over one segment: the whole trajectory at once.

On the Chebyshev-Gauss-Lobatto nodes tau_j = -cos(pi j / N) of [-1, 1] (t = t_0 + (tau + 1) T / 2),
Picard's iteration x_{k+1}(tau) = x_0 + T/2 int_{-1}^{tau} f(x_k(s)) ds takes the integral of the
degree-N interpolant of f at the nodes: one matrix product over all nodes (Clenshaw & Norton,
"The solution of nonlinear ordinary differential equations in Chebyshev series", Computer J.
1963; Bai & Junkins, "Modified Chebyshev-Picard iteration methods for orbit propagation",
J. Astronaut. Sci. 2011). Every iteration is one vectorised evaluation of f on the N + 1 nodes,
where a step-by-step Runge-Kutta method pays numpy's per-call cost at every stage of every step.
It converges where the segment is short beside the motion's time scale (the contraction is
(L T)^k / k!, L the Lipschitz constant); the caller shortens a segment that does not converge. The
nodal values converge to the collocation solution, whose own error is the Chebyshev series' tail:
`resolved` checks it.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numpy.polynomial import chebyshev

#: The degree of the interpolant: N + 1 nodes a segment.
DEGREE = 24
#: Iterations whose change may still grow (a start far from the solution) before growth means
#: the segment is too long for the iteration to contract.
GROWTH_ALLOWED = 4


@lru_cache(maxsize=4)
def nodes(degree: int = DEGREE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tau, C, S): the nodes (N + 1,); C (N + 1, N + 1) takes nodal values to Chebyshev
    coefficients; S (N + 1, N + 1) takes nodal values of f to the nodal values of its
    interpolant's integral from -1."""
    tau = -np.cos(np.pi * np.arange(degree + 1) / degree)
    C = np.linalg.inv(chebyshev.chebvander(tau, degree))
    integral = chebyshev.chebint(np.eye(degree + 1), lbnd=-1.0, axis=0)  # (N + 2, N + 1) coefficients
    S = chebyshev.chebvander(tau, degree + 1) @ integral @ C
    for a in (tau, C, S):
        a.setflags(write=False)
    return tau, C, S


def picard(f, x0: np.ndarray, half_span: float, scale: np.ndarray, iterations: int) -> np.ndarray | None:
    """The nodal values (N + 1, d) of x' = f(X) (f vectorised over the nodes' rows) from x0 at
    tau = -1, half_span = T / 2: iterated until no value changes by more than a tenth of `scale`
    (d,), its own absolute tolerance. None when it has not in `iterations`, or when the change
    grows after GROWTH_ALLOWED iterations (the segment is too long for the iteration to contract)."""
    _, _, S = nodes()

    def step(X):
        X_new = x0 + half_span * (S @ f(X))
        return X_new, float((np.abs(X_new - X) / scale).max())

    return _contract(step, np.tile(x0, (len(S), 1)), iterations)


def linear_picard(A: np.ndarray, b: np.ndarray, Y0: np.ndarray, half_span: float, rtol: float, atol: float,
                  iterations: int) -> np.ndarray | None:
    """`picard` for the linear Y' = A(t) Y + b(t), A (N + 1, m, m) and b (N + 1, m, p) at the
    nodes, Y0 (m, p): the variational equations along a converged trajectory, to a tenth of
    atol + rtol max |Y| (the columns grow along the segment)."""
    _, _, S = nodes()
    n, m, p = len(S), *Y0.shape

    def step(Y):
        Y_new = Y0 + half_span * (S @ (A @ Y + b).reshape(n, m * p)).reshape(n, m, p)
        return Y_new, float(np.abs(Y_new - Y).max()) / (atol + rtol * float(np.abs(Y_new).max()))

    return _contract(step, np.broadcast_to(Y0, (n, m, p)), iterations)


def _contract(step, X: np.ndarray, iterations: int) -> np.ndarray | None:
    """Picard's iteration X <- step(X) (the new nodal values and their change in tolerances) until the
    change is at most a tenth; None when it has not in `iterations`, or when it grows after
    GROWTH_ALLOWED iterations (the segment too long for the iteration to contract)."""
    change = np.inf
    for k in range(iterations):
        previous = change
        with np.errstate(over="ignore", invalid="ignore"):  # a diverging iteration: judged below, not warned of
            X, change = step(X)
        if not np.isfinite(change) or (change > previous and k >= GROWTH_ALLOWED):
            return None
        if change <= 0.1:
            return X
    return None


def resolved(X: np.ndarray, scale) -> bool:
    """The interpolant resolves the nodal values (N + 1, ...): its last two Chebyshev coefficients,
    the series' tail, each within `scale` (broadcast against a row)."""
    _, C, _ = nodes()
    tail = np.abs(C[-2:] @ X.reshape(len(X), -1)).reshape(2, *X.shape[1:])
    return bool(np.all(tail <= scale))


def interpolate(X: np.ndarray, tau: np.ndarray) -> np.ndarray:
    """The interpolant of nodal values X (N + 1, ...) at points tau in [-1, 1]: (len(tau), ...)."""
    _, C, _ = nodes()
    coefficients = C @ X.reshape(len(X), -1)
    return (chebyshev.chebvander(tau, len(X) - 1) @ coefficients).reshape(len(tau), *X.shape[1:])
