"""An integrator for stiff models, and the choice between it and the explicit DOP853 (`vmscap.rk`).

A model is stiff when it holds motions far faster than the motion of interest that die out (the
segments chain's N^2 band with structural damping): an explicit method's step stays bounded by its
stability on the fastest eigenvalue lambda of the linearised motion, |h lambda| of order one, long
after that motion has decayed. An implicit, L-stable method has no such bound; here Radau IIA of
order 5 (scipy's `Radau`; Hairer & Wanner, Solving Ordinary Differential Equations II, §IV.8), or
scipy's `BDF`, stepped one step at a time so that the evaluation budget and the samples are this
project's. Their Newton iterations need the Jacobian of x' = (q-dot, q-ddot),

    J = [[0, I], [d a/d q + M^-1 d tau/d q, d a/d q-dot + M^-1 d tau/d q-dot]],

whose dynamics' part is Pinocchio's (`derivatives.ElasticMultibody`: ABA derivatives with the
springs; `reduced.Reduced`: RNEA derivatives projected), and the torque law's part central
differences (the control law is not differentiated by hand).

What no integrator does: step over a fast motion that is excited and undamped. An undamped
segments chain after a plastic capture is such a case: the springs take no impulse, so the impact
kicks every mode of the chain, the N^2 band too, and any error-controlled method must follow it
(measured in the README). The choice `auto` therefore takes the implicit method only when the
fastest modes are damped, and the evaluation budget's message tells that case from a runaway.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .rk import StepFailure

#: Damping ratio of the fastest modes above which they count as decaying (an implicit method pays).
DAMPED = 0.05
#: Right-hand sides per radian of the fastest mode that DOP853 takes at tight tolerances when that
#: mode is excited (measured: 38-40 at rtol 1e-10 on the assumed-modes links and the segments chain).
EVALUATIONS_PER_RADIAN = 40
#: Beyond this many right-hand sides an integration is not worth starting (~10 min here).
MAX_EVALUATIONS = 20_000_000
#: An explicit integration this cheap is taken whatever the model.
CHEAP = 200_000


class Stiffness(NamedTuple):
    """The linearised motion's fastest eigenvalue: its modulus (rad/s) and its damping ratio."""

    fastest: float
    damping: float

    @property
    def damped(self) -> bool:
        return self.damping >= DAMPED


def body_of(dynamics):
    """The `Multibody` of a post-capture model (a capture tree's, else the VMS's, else itself)."""
    return getattr(dynamics, "tree", None) or getattr(dynamics, "vms", None) or dynamics


def has_springs(dynamics) -> bool:
    return bool(getattr(body_of(dynamics), "has_springs", False))


def _central(f, x, scale) -> np.ndarray:
    """Columns d f/d x_k by central differences, steps of relative size 1e-6."""
    cols = []
    for k in range(len(x)):
        step = 1e-6 * max(scale, abs(x[k]))
        e = np.zeros(len(x))
        e[k] = step
        cols.append((f(x + e) - f(x - e)) / (2 * step))
    return np.column_stack(cols)


def jacobian(dynamics, torque, t: float, q, v) -> np.ndarray:
    """J (2n, 2n) of x' = (v, a(q, v, tau(t, q, v))) at (q, v); see the module's docstring."""
    q, v = np.asarray(q, float), np.asarray(v, float)
    n = len(q)
    tau = np.zeros(n) if torque is None else np.asarray(torque(t, q, v), float)
    # a capture tree's own derivatives (the pinv model adds the satellite outside the VMS's body)
    derivatives = getattr(getattr(dynamics, "tree", None), "forward_dynamics_derivatives", None)
    if derivatives is not None:
        _, da_dq, da_dv, Minv = derivatives(q, v, tau)
    else:  # no analytic derivatives (a rigid tree, the pinv model): differences of the dynamics
        x = np.concatenate([q, v])
        da = _central(lambda y: dynamics.forward_dynamics(y[:n], y[n:], tau), x, 1.0)
        da_dq, da_dv = da[:, :n], da[:, n:]
        Minv = np.linalg.inv(dynamics.mass_matrix(q))
    J = np.zeros((2 * n, 2 * n))
    J[:n, n:] = np.eye(n)
    J[n:, :n], J[n:, n:] = da_dq, da_dv
    if torque is not None:
        x = np.concatenate([q, v])
        dtau = _central(lambda y: np.asarray(torque(t, y[:n], y[n:]), float), x, 1.0)
        J[n:] += Minv @ dtau
    return J


def stiffness(dynamics, torque, t: float, q, v) -> Stiffness:
    """The fastest eigenvalue of the motion linearised at (q, v), and the smallest damping ratio
    -Re(lambda)/|lambda| among the eigenvalues within a factor 2 of it."""
    lam = np.linalg.eigvals(jacobian(dynamics, torque, t, q, v))
    size = np.abs(lam)
    fastest = float(size.max())
    if fastest == 0.0:
        return Stiffness(0.0, 1.0)
    fast = lam[size >= 0.5 * fastest]
    return Stiffness(fastest, float(np.min(-fast.real / np.abs(fast))))


def explicit_evaluations(stiff: Stiffness | None, duration: float) -> float:
    """What DOP853 would spend if the fastest mode is excited: EVALUATIONS_PER_RADIAN per radian."""
    return 0.0 if stiff is None else EVALUATIONS_PER_RADIAN * stiff.fastest * duration


def choose(stiff: Stiffness | None, duration: float) -> str:
    """`auto`: DOP853 unless its steps would be bounded by fast motions that decay (and it would
    need more than CHEAP right-hand sides)."""
    if stiff is None or explicit_evaluations(stiff, duration) <= CHEAP or not stiff.damped:
        return "dop853"
    return "radau"


def advice(stiff: Stiffness | None, method: str) -> str:
    """What to do about steps bounded by the fastest mode."""
    if stiff is not None and stiff.damped and method == "dop853":
        return 'use [simulation] integrator = "radau"'
    return ("that mode is undamped and excited, and no integrator steps over it: give the links damping "
            '(flexible.damping_ratio > 0, then [simulation] integrator = "radau") or fewer degrees of freedom '
            '(flexible.model = "assumed-modes", fewer modes)')


def implicit(f, jac, x0, times, rtol: float, atol: float, method: str = "radau", on_step=None) -> np.ndarray:
    """Integrate x' = f(t, x) with scipy's Radau (or BDF), stepped here: the states at `times`
    (from the solver's dense output), on_step(t, x, h) after each accepted step. Raises
    StepFailure when the solver cannot go on."""
    from scipy.integrate import BDF, Radau

    times = np.asarray(times, float)
    x = np.array(x0, float)
    out = np.empty((len(times), len(x)))
    out[0] = x
    if len(times) == 1 or times[-1] == times[0]:
        out[:] = x
        return out
    solver = {"radau": Radau, "bdf": BDF}[method](f, times[0], x, times[-1], rtol=rtol, atol=atol,
                                                  jac=jac)
    filled = 1
    while solver.status == "running":
        t_old = solver.t
        message = solver.step()
        if solver.status == "failed":
            raise StepFailure(solver.t, solver.y) from RuntimeError(message)
        last = np.searchsorted(times, solver.t, side="right") if solver.status == "running" else len(times)
        if last > filled:
            dense = solver.dense_output()
            out[filled:last] = dense(times[filled:last]).T
            filled = last
        if on_step is not None:
            on_step(solver.t, solver.y, solver.t - t_old)
    return out
