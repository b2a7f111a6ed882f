"""Minimum-time detumbling by optimal control over the whole post-capture stack.

The stack (the spacecraft base, the arm, the satellite welded into its last link, wheels if any) is one
Pinocchio tree. For a horizon T the problem is a discrete optimal control problem on RK4 nodes
(crocoddyl's `IntegratedActionModelRK` over its free forward dynamics, every velocity dof driven by its own
generalized force, `ActuationModelFull`), the controls boxed per dof ([0, 0] where nothing acts): one code
path for a free-floating base, wheels, thrusters and the plane. It is solved by crocoddyl's box-constrained
feasibility-driven DDP (`SolverBoxFDDP`; Mastalli et al., "Crocoddyl: an efficient and versatile
framework for multi-contact optimal control", ICRA 2020; Mastalli et al., "A feasibility-driven approach
to control-limited DDP", Autonomous Robots 2022) and, when the grasp wrench is bounded, by mim-solvers'
constrained SQP (`SolverCSQP`; Jordana et al., "Stagewise implementations of sequential quadratic
programming for model-predictive control", 2023).

Minimum time is found by bisection on T: a horizon is feasible when the solver reaches the target (the
arm's rates, or every rate, within the tolerance) with its controls inside the box. A minimum-time control
is bang-bang (Aghili, "Optimal control for robotic capturing and passivation of a tumbling satellite with
unknown dynamics", ICRA 2009 / AIAA GNC 2008: a body whose moment is bounded by tau stops its angular
momentum h in |h| / tau at the earliest), so the cost does not ask for one: it only asks for the target, and
the horizon makes the plan minimum-time.

An optimum is proven, not trusted: every plan is re-simulated by vmscap's own integrator (`vmscap.rk.dop853`
with Pinocchio's ABA) under the controls held over each node plus the solver's feedback gains, on the
configuration manifold, and the plan reports how far the two are apart.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import crocoddyl
import numpy as np
import pinocchio as pin

from ..errors import VmscapError
from ..rk import dop853

_TARGETS = ("rigidise", "rest")


class OptimalControlError(VmscapError):
    """The optimal-control search found no plan: the reason and the best plan's residual (the largest
    target rate left at the end of the horizon, in rad/s or m/s). Exit 3, like any result vmscap cannot
    vouch for."""

    exit_code = 3

    def __init__(self, reason: str, residual: float, horizon: float):
        self.reason, self.residual, self.horizon = reason, float(residual), float(horizon)
        super().__init__(f"{reason}; best plan: T = {horizon:.4g} s, residual {residual:.3g}")


@dataclass(frozen=True)
class OptimalPlan:
    """A minimum-time plan and its re-simulation: numpy only (no crocoddyl or Pinocchio object).

    times (N+1,) s; xs (N+1, nq+nv) the planned states (q, v) at the nodes; us (N, nv) the controls held over
    each node; K (N, nv, 2 nv) the solver's feedback gains, u = us_k - K_k (x (-) xs_k) with (-) the
    manifold difference; resimulated (N+1, nq+nv) the states vmscap's integrator reaches under that law;
    applied (N, nv) the controls it applied (clipped to the box); resimulation_gap the largest difference
    between plan and re-simulation over the nodes, relative to the state's scale (positions over
    max(1, |q|), velocities over the largest planned speed).
    """

    times: np.ndarray
    xs: np.ndarray
    us: np.ndarray
    K: np.ndarray
    converged: bool
    iterations: int
    residual: float
    solve_s: float
    resimulated: np.ndarray
    applied: np.ndarray
    resimulation_gap: float
    target: str
    tolerance: float
    solves: int
    lower: np.ndarray
    upper: np.ndarray

    @property
    def horizon(self) -> float:
        """The minimum time found (s)."""
        return float(self.times[-1])

    target_v: np.ndarray
    estimate: float

    @property
    def resimulated_residual(self) -> float:
        """The largest target rate the re-simulation leaves at the end."""
        nq = self.xs.shape[1] - self.us.shape[1]
        return float(np.max(np.abs(self.resimulated[-1, nq:][self.target_v])))


def _crocoddyl_model(model: pin.Model) -> pin.Model:
    """A copy crocoddyl reads: it finds a floating base by the joint name `root_joint` only."""
    m = pin.Model(model)
    if m.njoints > 1 and m.joints[1].shortname() == "JointModelFreeFlyer":
        m.names[1] = "root_joint"
    return m


def _target_rows(model: pin.Model, target: str, arm_v) -> np.ndarray:
    """The velocity dofs the target brings within tolerance: all ("rest"), or the arm's and every dof that
    is not the base's ("rigidise": joints and wheels move relative to the base; the base's own six or three
    are left free)."""
    if target == "rest":
        return np.arange(model.nv)
    arm = np.asarray(arm_v, int)
    base = _base_dofs(model)
    others = np.setdiff1d(np.arange(model.nv), base)
    return np.union1d(arm, others)


def _base_dofs(model: pin.Model) -> np.ndarray:
    """The base's velocity dofs: a free-flyer's six, or the planar chain's x, y, theta (its first three
    one-dof joints)."""
    if model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer":
        return np.arange(6)
    if model.nv >= 3 and all(model.joints[j].nv == 1 for j in (1, 2, 3)):
        return np.arange(3)
    return np.arange(0)


class _Problem:
    """One horizon's optimal-control problem, built on crocoddyl's action models."""

    def __init__(self, model, x0, lower, upper, rows, node_dt, weights):
        self.model = model
        self.state = crocoddyl.StateMultibody(model)
        self.actuation = crocoddyl.ActuationModelFull(self.state)
        self.x0, self.lower, self.upper = x0, lower, upper
        self.rows = rows
        self.node_dt = node_dt
        self.w_run, self.w_term, self.w_u = weights
        nv = model.nv
        # the target as a weighted state residual: only the target's rates count, towards zero
        sel = np.zeros(self.state.ndx)
        sel[nv + rows] = 1.0
        self.sel = sel
        span = np.where(upper > lower, upper - lower, 1.0)
        # the control's regularisation in units of each dof's own range: it only makes the QP of a node
        # strictly convex (the unactuated dofs' Quu included); the target's weight dwarfs it
        self.u_weights = (2.0 / span) ** 2

    def _dam(self, terminal: bool):
        costs = crocoddyl.CostModelSum(self.state, self.actuation.nu)
        xref = self.state.zero()
        target = crocoddyl.CostModelResidual(
            self.state, crocoddyl.ActivationModelWeightedQuad(self.sel),
            crocoddyl.ResidualModelState(self.state, xref, self.actuation.nu))
        costs.addCost("target", target, self.w_term if terminal else self.w_run)
        if not terminal:
            reg = crocoddyl.CostModelResidual(
                self.state, crocoddyl.ActivationModelWeightedQuad(self.u_weights),
                crocoddyl.ResidualModelControl(self.state, self.actuation.nu))
            costs.addCost("effort", reg, self.w_u)
        return crocoddyl.DifferentialActionModelFreeFwdDynamics(self.state, self.actuation, costs)

    def shooting(self, horizon: float, n: int):
        dt = horizon / n
        running = []
        for _ in range(n):
            iam = crocoddyl.IntegratedActionModelRK(self._dam(False), crocoddyl.RKType.four, dt)
            iam.u_lb, iam.u_ub = self.lower.copy(), self.upper.copy()
            running.append(iam)
        terminal = crocoddyl.IntegratedActionModelRK(self._dam(True), crocoddyl.RKType.four, 0.0)
        return crocoddyl.ShootingProblem(self.x0.copy(), running, terminal)


@dataclass(frozen=True)
class _Solve:
    horizon: float
    xs: np.ndarray
    us: np.ndarray
    K: np.ndarray
    residual: float
    in_box: bool
    converged: bool
    iterations: int


class _Enough(Exception):
    """Raised by the solver's callback to end a solve early: the answer to "is this horizon feasible?" is
    known (the target is reached, or the residual has stopped falling)."""


class _Watch(crocoddyl.CallbackAbstract):
    """Ends a solve as soon as the plan is dynamically feasible and within tolerance (feasibility is what
    the bisection asks; polishing a feasible horizon is wasted), or once the residual has fallen by less
    than `stall` over `window` iterations (the horizon is too short: near the minimum time DDP creeps)."""

    def __init__(self, nq: int, rows: np.ndarray, tolerance: float, window: int = 20, stall: float = 0.03):
        super().__init__()
        self.nq, self.rows, self.tolerance = nq, rows, tolerance
        self.window, self.stall = window, stall
        self.residuals: list[float] = []

    def __call__(self, solver):
        r = float(np.max(np.abs(np.asarray(solver.xs[-1])[self.nq:][self.rows])))
        self.residuals.append(r)
        if solver.isFeasible and r <= self.tolerance:
            raise _Enough
        past = self.residuals[-self.window - 1] if len(self.residuals) > self.window else None
        if past is not None and r > (1.0 - self.stall) * past:
            raise _Enough


def _solve(prob: _Problem, horizon: float, n: int, us_guess, max_iterations: int, tolerance: float) -> _Solve:
    """Solve one horizon by BoxFDDP from a guess of the controls (rolled out: a dynamically feasible start)."""
    problem = prob.shooting(horizon, n)
    solver = crocoddyl.SolverBoxFDDP(problem)
    solver.th_stop = 1e-12  # the callback decides when to stop
    solver.setCallbacks([_Watch(prob.model.nq, prob.rows, 0.5 * tolerance)])
    us0 = [np.clip(u, prob.lower, prob.upper) for u in us_guess]
    xs0 = problem.rollout(us0)
    try:
        converged = bool(solver.solve(xs0, us0, max_iterations, False))
    except _Enough:
        converged = True
    xs = np.array(solver.xs)
    us = np.array(solver.us)
    K = np.array(solver.K)
    residual = float(np.max(np.abs(xs[-1, prob.model.nq:][prob.rows])))
    slack = 1e-9 * np.maximum(1.0, np.abs(prob.upper - prob.lower))
    in_box = bool(np.all(us >= prob.lower - slack) and np.all(us <= prob.upper + slack)) and solver.isFeasible
    return _Solve(horizon, xs, us, K, residual, in_box, converged, int(solver.iter) + 1)


def _resample(us: np.ndarray, n: int) -> list:
    """Controls held over n equal nodes, from a plan on another grid of the same normalised time."""
    m = len(us)
    idx = np.minimum((np.arange(n) + 0.5) * m / n, m - 1).astype(int)
    return [us[i].copy() for i in idx]


def momentum_estimate(model: pin.Model, q0, v0, lower, upper, rows) -> float:
    """The joint-momentum estimate of the time to stop the target dofs: max_j |(H* v)_j| / tau_j over them,
    H* the inertia of the driven dofs with the undriven ones (box [0, 0]: a free-floating base) eliminated,
    H* = H_dd - H_fd^T H_ff^-1 H_fd (Nenchev & Yoshida 1999's generalized inertia; Aghili 2009's |h| / tau for
    a lone body). An estimate, not a bound: the velocity terms move each dof's momentum too. inf when a
    target dof has no actuation and is moving."""
    data = model.createData()
    M = pin.crba(model, data, np.asarray(q0, float))
    M = np.triu(M) + np.triu(M, 1).T
    v0 = np.asarray(v0, float)
    free = np.flatnonzero((lower == 0) & (upper == 0))
    driven = np.setdiff1d(np.arange(model.nv), free)
    H = M[np.ix_(driven, driven)]
    if free.size:
        H = H - M[np.ix_(free, driven)].T @ np.linalg.solve(M[np.ix_(free, free)], M[np.ix_(free, driven)])
    p = H @ v0[driven]
    reach = np.maximum(np.abs(lower[driven]), np.abs(upper[driven]))
    times = [abs(p[i]) / reach[i] for i, j in enumerate(driven) if j in set(rows.tolist())]
    stuck = [j for j in rows if j in set(free.tolist()) and abs(v0[j]) > 0]
    return float("inf") if stuck else max(times, default=0.0)


def plan_min_time(model: pin.Model, q0, v0, lower, upper, *, target: str = "rigidise", arm_v=(),
                  tolerance: float = 1e-3, horizon_cap: float = 60.0, node_dt: float = 0.05,
                  grasp_frame: int | None = None, grasp_moment_limit: float | None = None,
                  grasp_force_limit: float | None = None, time_tolerance: float = 2e-3,
                  max_iterations: int = 300, weights: tuple[float, float, float] = (1.0, 1e4, 1e-6)) -> OptimalPlan:
    """The minimum-time plan bringing the target's rates within `tolerance`, controls inside [lower, upper].

    model: the post-capture stack (g = 0); q0, v0 its state after the capture; lower, upper (nv,) the box on
    each velocity dof's generalized force ([0, 0] where nothing acts). target "rigidise" stops the arm's
    rates (`arm_v`, and every non-base dof such as wheels), "rest" every rate. The horizon starts at the
    joint-momentum estimate (`momentum_estimate`), is bracketed, then bisected until the bracket is
    `time_tolerance` of it wide; each horizon has ceil(T / node_dt) RK4 nodes. weights: the target's rates
    per unit time over the horizon, at the end, and the controls' regularisation (per unit of each box).
    Raises OptimalControlError when even `horizon_cap` does not reach the target.
    """
    if target not in _TARGETS:
        raise ValueError(f"target must be one of {_TARGETS}, got {target!r}")
    if grasp_moment_limit is not None or grasp_force_limit is not None:
        raise NotImplementedError("the grasp wrench bound is not built yet")
    t_start = time.perf_counter()
    cmodel = _crocoddyl_model(model)
    nv = cmodel.nv
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    x0 = np.concatenate([np.asarray(q0, float), np.asarray(v0, float)])
    rows = _target_rows(cmodel, target, arm_v)
    prob = _Problem(cmodel, x0, lower, upper, rows, node_dt, weights)
    estimate = momentum_estimate(cmodel, q0, v0, lower, upper, rows)
    if not np.isfinite(estimate):
        raise OptimalControlError("a dof the target stops has no actuation (box [0, 0]) and is moving",
                                  float(np.max(np.abs(x0[cmodel.nq:][rows]))), 0.0)
    solves, iterations = 0, 0

    def feasible(s: _Solve) -> bool:
        return s.in_box and s.residual <= tolerance

    def attempt(horizon: float, guess) -> _Solve:
        nonlocal solves, iterations
        n = max(1, int(np.ceil(horizon / node_dt - 1e-9)))
        s = _solve(prob, horizon, n, _resample(guess, n), max_iterations, tolerance)
        solves, iterations = solves + 1, iterations + s.iterations
        return s

    # bracket [t_lo (not reached), t_hi (reached)] from the estimate: it is within tens of per cent
    t_hi = min(horizon_cap, max(estimate, 4 * node_dt))
    best = attempt(t_hi, np.zeros((1, nv)))
    t_lo = 0.0
    while not feasible(best):
        if t_hi >= horizon_cap:
            raise OptimalControlError(f"the target is not reached within the horizon cap ({horizon_cap:g} s)",
                                      best.residual, best.horizon)
        t_lo, t_hi = t_hi, min(horizon_cap, 1.25 * t_hi)
        best = attempt(t_hi, best.us)
    if t_lo == 0.0:
        while True:
            trial = 0.85 * t_hi
            s = attempt(trial, best.us)
            if not feasible(s):
                t_lo = trial
                break
            t_hi, best = trial, s
    while t_hi - t_lo > time_tolerance * t_hi:
        mid = 0.5 * (t_lo + t_hi)
        s = attempt(mid, best.us)
        if feasible(s):
            t_hi, best = mid, s
        else:
            t_lo = mid
    solve_s = time.perf_counter() - t_start
    n = len(best.us)
    times = np.linspace(0.0, best.horizon, n + 1)
    resim, applied = resimulate(cmodel, best.xs, best.us, best.K, times, lower, upper)
    gap = resimulation_gap(cmodel, best.xs, resim)
    return OptimalPlan(times=times, xs=best.xs, us=best.us, K=best.K, converged=best.converged,
                       iterations=iterations, residual=best.residual, solve_s=solve_s, resimulated=resim,
                       applied=applied, resimulation_gap=gap, target=target, tolerance=tolerance, solves=solves,
                       lower=lower, upper=upper, target_v=rows, estimate=estimate)


def resimulate(model: pin.Model, xs, us, K, times, lower, upper, rtol: float = 1e-11, atol: float = 1e-13):
    """The plan's law replayed by vmscap's DOP853 with Pinocchio's ABA: over node k the control
    u = clip(us_k - K_k (x_k^ (-) xs_k), lower, upper) is held (a sampled feedback, as a computer applies it),
    x_k^ the re-simulated state at the node.

    The configuration stays on its manifold: each node is integrated in the chart q = q_k^ (+) delta
    (Pinocchio's `integrate`), delta' = (d integrate / d delta)^-1 v, so a quaternion never leaves the unit
    sphere and the plane's coordinates stay plain. Returns the states at the nodes and the applied controls.
    """
    data = model.createData()
    nq, nv = model.nq, model.nv
    xs = np.asarray(xs, float)
    out = np.empty_like(xs)
    out[0] = xs[0]
    applied = np.empty((len(us), nv))
    for k in range(len(us)):
        q_k, v_k = out[k, :nq], out[k, nq:]
        dx = np.concatenate([pin.difference(model, xs[k, :nq], q_k), v_k - xs[k, nq:]])
        u = np.clip(us[k] - K[k] @ dx, lower, upper)
        applied[k] = u

        def rhs(_t, y, q_k=q_k, u=u):
            delta, v = y[:nv], y[nv:]
            q = pin.integrate(model, q_k, delta)
            J = pin.dIntegrate(model, q_k, delta, pin.ARG1)
            return np.concatenate([np.linalg.solve(J, v), pin.aba(model, data, q, v, u)])

        y = dop853(rhs, np.concatenate([np.zeros(nv), v_k]), np.array([times[k], times[k + 1]]), rtol, atol)[-1]
        out[k + 1] = np.concatenate([pin.integrate(model, q_k, y[:nv]), y[nv:]])
    return out, applied


def resimulation_gap(model: pin.Model, xs, resim) -> float:
    """max over nodes of the plan-re-simulation difference, positions over max(1, |q|), velocities over
    the largest planned speed (so a plan that ends at rest is still judged by its own scale)."""
    nq = model.nq
    xs, resim = np.asarray(xs), np.asarray(resim)
    dq = np.array([pin.difference(model, a[:nq], b[:nq]) for a, b in zip(xs, resim)])
    dv = resim[:, nq:] - xs[:, nq:]
    q_scale = max(1.0, float(np.max(np.abs(xs[:, :nq]))))
    v_scale = max(float(np.max(np.abs(xs[:, nq:]))), 1e-12)
    return float(max(np.max(np.abs(dq)) / q_scale, np.max(np.abs(dv)) / v_scale))
