"""A law on the stack inside vmscap's own integrator (`rk.dop853`), step by step.

A sampled law (a QP) computes the generalized force at each control step's start and holds it over
the step (zero-order hold: each step one error-controlled DOP853 integration of its own, so that no
step straddles the switch); a continuous one (4.30) is evaluated inside the right-hand side. With
thrusters the state carries the integrals of their wrench (world axes): the impulse of their force,
of their moment about the world origin (the force acts at the base's origin), and of the force's and
moment's magnitudes (the propellant's measure). The run stops once the target velocities have stayed
within the tolerance for `settle` seconds, or at the horizon.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..engine import cross3
from ..errors import SimulationError
from ..procs import check_wall_time
from ..rk import StepFailure, dop853

#: the thrusters' integrals carried in the state: impulse (3), angular impulse about the origin (3),
#: integral of |force|, of |moment|
THRUST_STATES = 8


@dataclass(frozen=True, eq=False)
class Samples:
    """States at the control steps' ends, t (N,), Q (N, nq), V (N, nv); U (N, nv) the force applied
    over the step starting at each sample (the last one repeats the one before it); thrust (N, 8)
    the thrusters' integrals (zeros without thrusters); reached: the first time from which the
    target stayed within tolerance (None: not within the horizon); wall_s the run's time."""

    t: np.ndarray
    Q: np.ndarray
    V: np.ndarray
    U: np.ndarray
    thrust: np.ndarray
    reached: float | None
    wall_s: float


def thrust_wrench(stack, q, u) -> tuple[np.ndarray, np.ndarray]:
    """The thrusters' force and moment in world axes from the base's generalized force: the plane's
    (F_x, F_y, tau_z) in world axes; a free-flyer's body-axis force and moment at its origin."""
    if stack.planar:
        F = np.array([u[stack.base_linear[0]], u[stack.base_linear[1]], 0.0])
        return F, np.array([0.0, 0.0, u[stack.base_angular[0]]])
    R = stack.base_rotation(q)
    return R @ u[stack.base_linear], R @ u[stack.base_angular]


def rates_within(target_v, tolerance: float):
    """within(q, v) for `run_law`: every target rate at most `tolerance`."""
    def within(q, v) -> bool:
        return float(np.abs(v[target_v]).max()) <= tolerance

    return within


def run_law(stack, law, q0, v0, dt: float, horizon: float, within, settle: float, rtol: float, atol: float,
            thrusters: bool = False) -> Samples:
    """Integrate the stack under `law` from (q0, v0) until within(q, v) has held for `settle` s or
    t reaches `horizon`."""
    nq, nv = stack.nq, stack.nv
    extra = THRUST_STATES if thrusters else 0
    started = time.perf_counter()
    x = np.concatenate([q0, v0, np.zeros(extra)])
    held = np.zeros(nv)

    def rhs(t, x):
        q, v = x[:nq], x[nq:nq + nv]
        u = held if law.sampled else law(t, q, v)
        out = np.empty_like(x)
        out[:nq] = stack.configuration_rate(q, v)
        out[nq:nq + nv] = stack.forward_dynamics(q, v, u)
        if extra:
            F, tau = thrust_wrench(stack, q, u)
            r = stack.frame_placement_of_joint(stack.base_joint, q)
            out[nq + nv:] = np.concatenate([F, tau + cross3(r, F), [np.linalg.norm(F), np.linalg.norm(tau)]])
        return out

    T, X, U = [0.0], [x.copy()], []
    reached = 0.0 if within(q0, v0) else None
    t, k = 0.0, 0
    while True:
        q, v = x[:nq], x[nq:nq + nv]
        held = law(t, q, v) if law.sampled else law(t, q, v)
        U.append(held.copy())
        if reached is not None and t - reached >= settle - 1e-12 or t >= horizon - 1e-12:
            break
        check_wall_time()  # the command's cap: a run of many slow QP steps ends in a message
        try:
            x = dop853(rhs, x, np.array([t, t + dt]), rtol, atol)[-1]
        except StepFailure as stop:
            raise SimulationError(f"detumbling: integration failed at t = {stop.t:.6g} s (the step size fell to "
                                  "round-off)") from None
        if not np.all(np.isfinite(x)):
            raise SimulationError(f"detumbling: the state left floating point at t = {t + dt:.6g} s")
        x[:nq] = stack.normalize(x[:nq])
        k += 1
        t = k * dt
        T.append(t)
        X.append(x.copy())
        if within(x[:nq], x[nq:nq + nv]):
            reached = t if reached is None else reached
        else:
            reached = None
    Xa = np.array(X)
    return Samples(np.array(T), Xa[:, :nq], Xa[:, nq:nq + nv], np.array(U), Xa[:, nq + nv:] if extra else
                   np.zeros((len(T), THRUST_STATES)), reached, time.perf_counter() - started)


def then(first: Samples, second: Samples) -> Samples:
    """`second`, run from `first`'s last state, appended to it: one run (times and the thrusters'
    integrals carried on; the force held from the joining sample is the second run's)."""
    U = np.vstack([first.U[:-1], second.U])
    reached = None if second.reached is None else float(first.t[-1] + second.reached)
    return Samples(np.concatenate([first.t, first.t[-1] + second.t[1:]]), np.vstack([first.Q, second.Q[1:]]),
                   np.vstack([first.V, second.V[1:]]), U, np.vstack([first.thrust, first.thrust[-1] + second.thrust[1:]]),
                   reached, first.wall_s + second.wall_s)
