"""Minimum-time detumbling by optimal control over the whole post-capture stack.

The stack (the spacecraft base, the arm, the satellite welded into its last link, wheels if any) is one
Pinocchio tree. For a horizon T the problem is a discrete optimal control problem on RK4 nodes
(crocoddyl's `IntegratedActionModelRK` over its free forward dynamics, every velocity dof driven by its own
generalized force, `ActuationModelFull`), the controls boxed per dof ([0, 0] where nothing acts): one code
path for a free-floating base, wheels, thrusters and the plane (a free-flyer base that nothing drives takes
no controls at all, crocoddyl's `ActuationModelFloatingBase`: the same problem, smaller). It is solved by
crocoddyl's box-constrained feasibility-driven DDP (`SolverBoxFDDP`; Mastalli et al., "Crocoddyl: an efficient and versatile
framework for multi-contact optimal control", ICRA 2020; Mastalli et al., "A feasibility-driven approach
to control-limited DDP", Autonomous Robots 2022). A bound on the grasp wrench enters as an exact-penalty
barrier on the satellite's Newton-Euler wrench (`GraspWrench`, analytic derivatives from Pinocchio), and a
plan counts only if the bound holds at every node. (mim-solvers' constrained SQP, `SolverCSQP`, Jordana et
al., "Stagewise implementations of sequential quadratic programming for model-predictive control", 2023,
takes the bound as a constraint, but in version 0.3.0 its ADMM did not converge on the norm bound with the
control box: its QP stalled at the iteration cap with the bound violated; the barrier with a verified
plan is the equivalent kept.)

Minimum time is found by a search on T (bracketed, then regula falsi on the residual a solve leaves, its
Illinois variant, with bisection steps as a safeguard: `_regula_falsi`; on nodes twice as long when there
are enough of them, its minimum then solved once more on the fine nodes: COARSE): a horizon is feasible when the
solver reaches the target (the arm's rates, or every rate, within the tolerance) with its controls inside
the box. Feasible is proven (the plan is there, and re-simulated); infeasible is only "not reached": a solve
that stalls short of the target says nothing certain about that horizon, so the minimum found is an upper
bound on the true one, and the closed forms in the tests say how close it comes. A minimum-time control
is bang-bang (Aghili, "Optimal control for robotic capturing and passivation of a tumbling satellite with
unknown dynamics", ICRA 2009 / AIAA GNC 2008: a body whose moment is bounded by tau stops its angular
momentum h in |h| / tau at the earliest), so the cost does not ask for one: it only asks for the target, and
the horizon makes the plan minimum-time.

When the estimate misjudges the target (with wheels, the base's rotation has no actuator of its own), the
search is seeded by another law's run that reaches it (`Seed`, the qp law's): its time to rest bounds the
minimum from above, the search goes down from there, and each horizon starts from the last reached plan's
states as well as its controls (FDDP's infeasible start: a closed-loop run's controls held open loop leave
its path).

An optimum is proven, not trusted: every plan is re-simulated by vmscap's own integrator (`vmscap.rk.dop853`
with Pinocchio's ABA) under the controls held over each node plus the solver's feedback gains, on the
configuration manifold, and the plan reports how far the two are apart.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import crocoddyl
import numpy as np
import pinocchio as pin

from ..engine import BodyWrench
from ..errors import NotConverged, UserError
from ..inertia import BodyInertia
from ..rk import dop853

_TARGETS = ("rigidise", "rest")
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
FEEDBACK_REGULARISATION = 1e-2  # Levenberg-Marquardt terms of the gains' backward pass (see `_solve`)
# crocoddyl's OpenMP over the nodes: one thread. The PyPI build starts with one per core, and a node's work
# (~30 us per RK4 calc here) is smaller than the threads' hand-over: on two loaded shared cores
# problem.calc of the space robot's 29 nodes took 5-12 ms with two threads and 0.75-1.8 ms with one
SOLVER_THREADS = 1
# the horizon's first step down from a reached estimate, squared at each step still reached (the estimate
# is within tens of per cent on the space robot, twice the minimum on Vyas et al.'s chaser)
SHRINK = 0.9
# where BoxFDDP's Levenberg-Marquardt regularisation of Quu and Vxx starts each solve (Mastalli et al.
# 2022, section 4). crocoddyl's default, 1e-9, is for a good guess; here the controls' own weight is 1e-6,
# Quu nearly singular, and from 1e-9 the space robot's solves spent their first ~7 iterations on failed
# line searches (ten rollouts each) raising it by decades to 1e-2. From 0.1 it falls by a decade at each
# accepted step, as crocoddyl's rule has it, to its floor (crocoddyl's, 1e-9: a floor above it holds Quu
# on a system of 400 t and 4000 N m, the thesis's, where Quu itself is ~1e-14, and stalls it)
REGULARISATION = 1e-1
# near the target (within this many tolerances) a solve's residual is a few tolerance-widths from its
# verdict, and one that has gained less than 1 % of it over NEAR_WINDOW iterations has settled on its cost's
# optimum (on the space robot it then stayed flat to three digits for the 40 iterations of the long
# window). Far from the target the long window stays: there BoxFDDP plateaus for tens of iterations before
# a large drop
NEAR, NEAR_WINDOW = 4.0, 6
# the horizon search runs on nodes COARSE times node_dt long, and the minimum it finds is solved once more
# on nodes of node_dt (COARSE per coarse node, from the coarse plan's controls: the same controls, so the
# fine rollout starts on the coarse plan, within its RK4 error). A node's derivatives (four ABA
# derivatives and the RK4 chain) cost the same on either grid, and half as many nodes keep their data
# nearer the cache: on the space robot (loaded) problem.calcDiff took 130-190 us a node at 2-10 nodes and
# 410 at 29. The coarse grid's minimum is within the search's tolerance of the fine one's there (1.42368 s
# on 15 nodes, 1.42348 on 29; three times as long nodes, 1.4248), and only the fine grid's plan is kept
# (the re-simulation gap is the fine RK4's: 1.5e-4 on the coarse nodes). A search whose coarse horizons would
# have fewer than COARSE_MIN_NODES nodes stays on the fine grid (a short horizon: few nodes, cheap already)
COARSE, COARSE_MIN_NODES = 2, 8
# node counts whose problems a search keeps built (`_Problem.shooting`)
BUILT_KEPT = 4


class OptimalControlError(NotConverged):
    """The optimal-control search found no plan: the reason and the best plan's residual (the largest
    target rate left at the end of the horizon, in rad/s or m/s). Exit 3, like any result vmscap cannot
    vouch for (`NotConverged`'s code)."""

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
    max(1, |q|), velocities over the largest planned speed). converged: the kept solve reached the target
    (always, for a plan returned); iterations and solves over the whole search, solve_s its wall time
    (re-simulation excluded); residual the largest target rate the plan leaves at its end.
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
    target_v: np.ndarray
    estimate: float
    grasp_peaks: dict
    trials: np.ndarray

    @property
    def horizon(self) -> float:
        """The minimum time found (s)."""
        return float(self.times[-1])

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
    """The base's velocity dofs: a free-flyer's six, or the planar chain's x, y, theta (two prismatic
    joints then a revolute one); none for a fixed base."""
    kinds = [model.joints[j].shortname() for j in range(1, min(model.njoints, 4))]
    if kinds[:1] == ["JointModelFreeFlyer"]:
        return np.arange(6)
    if kinds[:1] == ["JointModelPlanar"]:
        return np.arange(3)
    if len(kinds) == 3 and all(k in _PRISMATIC for k in kinds[:2]) and kinds[2] in _REVOLUTE:
        return np.arange(3)
    return np.arange(0)


class GraspWrench(crocoddyl.ResidualModelAbstract):
    """The norms of the grasp's moment and force over their scales: what the end-effector exerts on the
    satellite.

    The satellite's Newton-Euler equation at its frame (Featherstone, Rigid Body Dynamics Algorithms, eq. 2.67):
    w_O = I_O a + v x* (I_O v), a and v the frame's spatial acceleration and velocity (LOCAL), I_O its
    inertia there; the moment about the centre of mass c is n_O - c x f. A norm does not depend on the axes,
    so the world-axes bound is the local one. The residual is (|n_c| / s_n, |f| / s_f) (the rows asked for);
    its derivatives are analytic: the acceleration's from Pinocchio's ABA derivatives, the frame's from
    `getFrameAccelerationDerivatives`, chained (no finite difference).

    crocoddyl calls it from C++ at every RK4 stage of every node, each iteration: the derivatives are
    chained as covectors (each residual row's gradient pulled back through the wrench, 6-vectors times the
    Jacobians), never as the 6 x 2nv wrench Jacobian, so a call is a few Pinocchio calls and vector-matrix
    products.
    """

    def __init__(self, state, model: pin.Model, frame: int, inertia: pin.Inertia, rows: tuple[str, ...],
                 scales=None, flat_below: float | None = None, driven=None):
        # driven: the velocity dofs the controls act on, in order (the actuation's tau = S^T u); all by default
        self.driven = np.arange(model.nv) if driven is None else np.asarray(driven, int)
        super().__init__(state, len(rows), len(self.driven), True, True, True)
        # a barrier that is flat where every row is below this (its activation's gradient and Hessian are
        # zero there) multiplies the Jacobian by zero: calcDiff then writes zeros instead of computing it.
        # None (alone, as a residual): always computed
        # each norm over its limit: a residual of order one whatever the units, so that one barrier weight
        # serves a 0.1 N m bound and a 100 N one
        self.scales = np.ones(len(rows)) if scales is None else np.asarray(scales, float)
        self.pmodel, self.frame, self.inertia = model, frame, inertia
        self.body = BodyWrench(inertia)  # the wrench at the centre of mass, as the engine computes it
        # its maps, for the derivatives: I_O and the shift to the centre n_c = n_O - c x f
        self.I, self.to_com = self.body.matrix, self.body.to_centre
        self.rows = rows
        self._slices = tuple(slice(3, 6) if r == "moment" else slice(0, 3) for r in rows)
        self._minv_full = _aba_derivatives_fill_minv(model)
        self.flat_below = flat_below

    def createData(self, collector):
        return _GraspWrenchData(self, collector)

    def wrench(self, d, q, v, tau) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The wrench at the centre of mass (force, moment; frame axes), the frame's velocity and I_O v, with
        the acceleration from ABA under the generalized force tau (nv: every dof's, not the controls)."""
        f, vf = self._com_wrench(d, q, v, tau)
        return f.vector, vf.vector, (self.inertia * vf).vector

    def _tau(self, u) -> np.ndarray:
        """The generalized force of the controls u: S^T u."""
        if len(self.driven) == self.pmodel.nv:
            return u
        tau = np.zeros(self.pmodel.nv)
        tau[self.driven] = u
        return tau

    def _com_wrench(self, d, q, v, u) -> tuple[pin.Force, pin.Motion]:
        """The wrench at the centre of mass and the frame's velocity, in Pinocchio's spatial algebra (the
        fewest calls: crocoddyl asks for it ~1500 times an iteration on the space robot's 79 nodes)."""
        a = pin.aba(self.pmodel, d, q, v, u)
        pin.forwardKinematics(self.pmodel, d, q, v, a)
        vf = pin.getFrameVelocity(self.pmodel, d, self.frame, pin.LOCAL)
        af = pin.getFrameAcceleration(self.pmodel, d, self.frame, pin.LOCAL)
        return self.body.at(vf, af), vf

    def _parts(self, w: np.ndarray) -> list[np.ndarray]:
        return [w[sl] for sl in self._slices]

    def calc(self, data, x, u):
        nq = self.pmodel.nq
        f, _ = self._com_wrench(data.pin, x[:nq], x[nq:], self._tau(u))
        for i, row in enumerate(self.rows):
            data.r[i] = math.hypot(*(f.angular if row == "moment" else f.linear)) / self.scales[i]

    def calcDiff(self, data, x, u):
        # crocoddyl runs calc at the same point first (its contract), so data.r is this point's residual
        if self.flat_below is not None and float(np.max(data.r)) < self.flat_below:
            data.Rx[:], data.Ru[:] = 0.0, 0.0
            return
        m, d = self.pmodel, data.pin
        nq, nv = m.nq, m.nv
        q, v = x[:nq], x[nq:]
        ddq_dq, ddq_dv, Minv = pin.computeABADerivatives(m, d, q, v, self._tau(u))
        if not self._minv_full:
            Minv = np.triu(Minv) + np.triu(Minv, 1).T
        pin.computeForwardKinematicsDerivatives(m, d, q, v, d.ddq)
        v_dq, a_dq, a_dv, a_da = pin.getFrameAccelerationDerivatives(m, d, self.frame, pin.LOCAL)
        vf = pin.getFrameVelocity(m, d, self.frame, pin.LOCAL)
        af = pin.getFrameAcceleration(m, d, self.frame, pin.LOCAL)
        w = self.body.at(vf, af).vector
        h = (self.inertia * vf).vector
        v_dual_I = vf.dualAction @ self.I
        # views of the C++ matrices (one row comes back one-dimensional)
        Rx, Ru = np.atleast_2d(data.Rx), np.atleast_2d(data.Ru)
        for i, sl in enumerate(self._slices):
            size = math.hypot(*w[sl])
            if size == 0:  # the norm has no gradient there, and the bound is far from active
                Rx[i, :], Ru[i, :] = 0.0, 0.0
                continue
            # d|w| = w^T dw / |w|, pulled back to the wrench at the frame: c . dw_O
            c = (w[sl] / (size * self.scales[i])) @ self.to_com[sl]
            c_acc = c @ self.I  # on the frame's acceleration (I_O a)
            # on its velocity, d(v x* I v) = dv x* (I v) + v x* (I dv), and c . (dv x* h) = h . (c x dv)
            c_vel = h @ pin.Motion(c).action + c @ v_dual_I
            c_ddq = c_acc @ a_da  # on the joint accelerations, which ABA's derivatives carry to x and u
            Rx[i, :nv] = c_acc @ a_dq + c_ddq @ ddq_dq + c_vel @ v_dq
            # the frame velocity's Jacobian in v is the frame Jacobian, a_da
            Rx[i, nv:] = c_acc @ a_dv + c_ddq @ ddq_dv + c_vel @ a_da
            Ru[i, :] = (c_ddq @ Minv)[self.driven]  # d tau / d u = S^T


def _aba_derivatives_fill_minv(model: pin.Model) -> bool:
    """Whether `computeABADerivatives` returns M^-1 whole (Pinocchio 4.1's Python binding) or its upper
    triangle only (as earlier versions' data did): probed once at the neutral configuration."""
    d = model.createData()
    Minv = pin.computeABADerivatives(model, d, pin.neutral(model), np.zeros(model.nv), np.zeros(model.nv))[2]
    return model.nv < 2 or bool(np.allclose(Minv, Minv.T))


class _GraspWrenchData(crocoddyl.ResidualDataAbstract):
    """A Pinocchio workspace of its own per node: the action model's is in use around the residual."""

    def __init__(self, model: GraspWrench, collector):
        super().__init__(model, collector)
        self.pin = model.pmodel.createData()


class _Problem:
    """One horizon's optimal-control problem, built on crocoddyl's action models."""

    def __init__(self, model, x0, lower, upper, rows, node_dt, weights, every_dof: bool = False,
                 near_stop: bool = True):
        self.model = model
        self.state = crocoddyl.StateMultibody(model)
        self.x0, self.lower, self.upper = x0, lower, upper
        self.driven = np.arange(model.nv) if every_dof else _driven_dofs(model, lower, upper)
        # a free-floating base that nothing drives (a box [0, 0] on its six dofs) takes no controls:
        # crocoddyl's floating-base actuation, tau = (0, u), the same problem with 7 controls instead of 13
        # on the space robot (the six others were held at zero by the box). The backward pass works on
        # nu x nu and ndx x nu blocks: on the space robot at 29 nodes it took 2.1 ms instead of 5.5 (loaded),
        # problem.calcDiff 13.5 instead of 15.6. every_dof keeps a control on each (the grasp-bounded search:
        # there the Python residual's calls take each iteration, the smaller problem saved nothing, and its
        # rounding moved the search to 555 iterations from 537, 5 % more CPU, for the same 3.851 s)
        self.actuation = crocoddyl.ActuationModelFloatingBase(self.state) if len(self.driven) < model.nv \
            else crocoddyl.ActuationModelFull(self.state)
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
        self.u_weights = ((2.0 / span) ** 2)[self.driven]
        self.grasp: GraspWrench | None = None
        self.grasp_limits: np.ndarray | None = None
        self.margin = 2e-3  # the barrier starts this far inside the bound: what a penalty overshoots stays in
        self.w_grasp = 1e4
        self._built: dict[int, tuple] = {}  # node count -> (problem, its running model), see `shooting`
        # whether a solve near the target may end on the short window (NEAR_WINDOW); a seeded search waits
        # the long one (see `plan_min_time`)
        self.near_stop = near_stop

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
        if self.grasp is not None and not terminal:
            # the grasp's bound as an exact-penalty barrier, zero inside: BoxFDDP keeps its control box,
            # and the plan is kept only if the bound holds at every node (`_grasp_peaks`)
            bounds = crocoddyl.ActivationBounds(np.zeros(self.grasp.nr), np.full(self.grasp.nr, 1.0 - self.margin))
            barrier = crocoddyl.CostModelResidual(self.state, crocoddyl.ActivationModelQuadraticBarrier(bounds),
                                                  self.grasp)
            costs.addCost("grasp", barrier, self.w_grasp)
        return crocoddyl.DifferentialActionModelFreeFwdDynamics(self.state, self.actuation, costs)

    def controls(self, us) -> list:
        """crocoddyl's controls from generalized forces (N, nv): the driven dofs' (u = S tau)."""
        return [np.asarray(u, float)[self.driven].copy() for u in us]

    def forces(self, us) -> np.ndarray:
        """The generalized forces (N, nv) of crocoddyl's controls: tau = S^T u, zero on the undriven dofs."""
        us = np.asarray(us, float).reshape(len(us), len(self.driven))
        tau = np.zeros((len(us), self.model.nv))
        tau[:, self.driven] = us
        return tau

    def shooting(self, horizon: float, n: int):
        """The problem on n nodes of horizon / n. One running model serves every node (crocoddyl gives each
        its own data), and a problem of n nodes is built once and kept: the search's horizons mostly share
        their node count, and building one (the nodes' data) took 65 ms on the space robot (loaded), a solve's
        worth of iterations. Another horizon on it is one model's dt. Only the last BUILT_KEPT node counts are
        kept: a search whose horizons each have their own count kept them all (the space robot with 20 N m
        wheels peaked at 645 MB over 11 solves, 428 MB keeping four; a ball hinge's search on 0.01 s nodes
        grew to 24 GB and was killed)."""
        if n in self._built:
            self._built[n] = self._built.pop(n)  # the most recent last
        else:
            while len(self._built) >= BUILT_KEPT:
                self._built.pop(next(iter(self._built)))
            iam = crocoddyl.IntegratedActionModelRK(self._dam(False), crocoddyl.RKType.four, horizon / n)
            iam.u_lb, iam.u_ub = self.lower[self.driven], self.upper[self.driven]
            terminal = crocoddyl.IntegratedActionModelRK(self._dam(True), crocoddyl.RKType.four, 0.0)
            problem = crocoddyl.ShootingProblem(self.x0.copy(), [iam] * n, terminal)
            if problem.nthreads != SOLVER_THREADS:  # a Python residual (the grasp's) has it at one already
                problem.nthreads = SOLVER_THREADS
            self._built[n] = (problem, iam)
        problem, iam = self._built[n]
        iam.dt = horizon / n
        return problem


def _driven_dofs(model: pin.Model, lower, upper) -> np.ndarray:
    """The velocity dofs crocoddyl's controls act on: all but a free-flyer's six when its box holds them
    at zero (crocoddyl's floating-base actuation finds that base by the joint name `root_joint`)."""
    base = slice(0, 6)
    if model.njoints > 1 and model.names[1] == "root_joint" and model.joints[1].shortname() == "JointModelFreeFlyer" \
            and not np.any(lower[base]) and not np.any(upper[base]):
        return np.arange(6, model.nv)
    return np.arange(model.nv)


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
    the horizon search asks; polishing a feasible horizon is wasted), or once the residual has fallen by less
    than `stall` over `window` iterations (the horizon is too short: near the minimum time DDP creeps), or
    over `near_window` once it is within `near` times `tolerance` (settled there: see NEAR_WINDOW)."""

    def __init__(self, nq: int, rows: np.ndarray, tolerance: float, window: int = 40, stall: float = 0.01,
                 holds=None, near: float = NEAR, near_window: int = NEAR_WINDOW):
        super().__init__()
        self.nq, self.rows, self.tolerance = nq, rows, tolerance
        self.holds = holds  # (xs, us) -> whether the plan keeps the bounds the box does not state
        self.window, self.stall = window, stall
        self.near, self.near_window = near, min(near_window, window)
        self.residuals: list[float] = []
        self.moved: list[float] = []  # the residuals after the steps taken (a failed line search moves nothing)
        self.reached = False

    def __call__(self, solver):
        r = float(np.max(np.abs(np.asarray(solver.xs[-1])[self.nq:][self.rows])))
        if not self.residuals or r != self.residuals[-1]:
            self.moved.append(r)
        self.residuals.append(r)
        if solver.isFeasible and r <= self.tolerance and (
                self.holds is None or self.holds(np.array(solver.xs), np.array(solver.us))):
            self.reached = True
            raise _Enough
        windows = [(self.residuals, self.window)]
        if r <= self.near * self.tolerance:
            windows.append((self.moved, self.near_window))
        for seen, window in windows:
            past = seen[-window - 1] if len(seen) > window else None
            if past is not None and r > (1.0 - self.stall) * past:
                raise _Enough


def _solve(prob: _Problem, horizon: float, n: int, us_guess, max_iterations: int, tolerance: float,
           stall_window: int = 40, reach: float = 0.5, gains: bool = True, xs_guess=None) -> _Solve:
    """Solve one horizon by BoxFDDP from a guess of the controls (rolled out: a dynamically feasible start),
    or of the states too (`xs_guess`, n + 1 of them: FDDP's infeasible start, the gaps between a node's
    rollout and the next state closed by its steps; see `_seeded`), until the target is within `reach`
    tolerances (or the solve stalls: `_Watch`). gains=False: no feedback gains (NaN), for a plan that is
    never kept (the coarse search's: its minimum is solved again)."""
    problem = prob.shooting(horizon, n)
    solver = crocoddyl.SolverBoxFDDP(problem)
    solver.th_stop = 1e-12  # the callback decides when to stop
    holds = None
    if prob.grasp is not None:
        def holds(xs, us):
            return bool(np.all(_grasp_peaks(prob, xs, prob.forces(us)) <= prob.grasp_limits))
    # `near` in the watch's own tolerance (half the target's in the search): NEAR target tolerances. Under the grasp's
    # barrier neither the near window nor the regularisation's start (REGULARISATION) is used: there the
    # residual falls in bursts after flat runs of five steps and more (the space robot under 3 N m: 1.60e-3
    # for five steps, then 1.13e-3), and started at 0.1 its search took 729 iterations instead of 537
    # for a minimum 0.8 % longer. crocoddyl's own start there, 1e-9
    barrier = prob.grasp is not None
    watch = _Watch(prob.model.nq, prob.rows, reach * tolerance, window=stall_window, holds=holds, near=NEAR / reach,
                   near_window=stall_window if barrier or not prob.near_stop else NEAR_WINDOW)
    solver.setCallbacks([watch])
    us0 = prob.controls(np.clip(us_guess, prob.lower, prob.upper))
    rolled = xs_guess is None
    xs0 = problem.rollout(us0) if rolled else [prob.x0.copy()] + [np.array(x, float) for x in xs_guess[1:]]
    if not np.all(np.isfinite(np.array(xs0))):
        # a guess stretched from a shorter horizon can run the free motion away (held torques, longer): start
        # from doing nothing instead, which is always a finite rollout
        us0 = [np.zeros_like(u) for u in us0]
        xs0, rolled = problem.rollout(us0), True
    try:
        # a rollout start is dynamically feasible: said so (told otherwise, FDDP spent the space robot's
        # first ~20 iterations as infeasible ones, on steps of 2e-3 to 0.1); a seeded one is not
        solver.solve(xs0, us0, max_iterations, rolled, 1e-9 if barrier else REGULARISATION)
    except _Enough:
        pass
    xs = np.array(solver.xs)
    us = prob.forces(np.array(solver.us))
    # the gains of a backward pass about the plan itself: the last iteration's were linearised about the
    # trajectory before its step, and a stopped solve's step is not small. Regularised (Quu + 1e-2, Vxx +
    # 1e-2): the bare gains of a minimum-time plan reach 1e4 near its end, where a sampled feedback that
    # strong turns the 1e-5 between RK4 nodes and the true motion into 1e-3 (seen on the space robot); the
    # regularised ones stay near 1e2 and the re-simulation on the plan. Only for a plan that reaches the
    # target: no other is kept, and the backward pass costs a few iterations' worth (NaN gains otherwise)
    residual = float(np.max(np.abs(xs[-1, prob.model.nq:][prob.rows])))
    K = np.full((len(us), prob.model.nv, prob.state.ndx), np.nan)
    if gains and residual <= tolerance:  # the gains of the generalized forces: zero rows on the undriven dofs
        K[:] = 0.0
        K[:, prob.driven] = _feedback_gains(solver, prob.state.ndx)
    slack = 1e-9 * np.maximum(1.0, np.abs(prob.upper - prob.lower))
    in_box = bool(np.all(us >= prob.lower - slack) and np.all(us <= prob.upper + slack)) and solver.isFeasible \
        and (not gains or bool(np.all(np.isfinite(K))))
    if holds is not None:
        in_box = in_box and holds(xs, np.array(solver.us))
    # converged: the target reached by a dynamically feasible plan (the callback stops at half the
    # tolerance; a solve that stalls between half and all of it has reached it too)
    converged = watch.reached or (solver.isFeasible and residual <= tolerance)
    return _Solve(horizon, xs, us, K, residual, in_box, bool(converged), int(solver.iter) + 1)


def _feedback_gains(solver, ndx: int) -> np.ndarray:
    """The gains of a regularised backward pass about the solver's plan (crocoddyl's primal regularisation,
    on Quu and Vxx both, raised by decades while a Quu is not positive definite); NaN gains when none
    holds, which the caller's re-simulation cannot mistake for a plan (a solve that ran away: its horizon
    is then not feasible either)."""
    solver.calcDiff()
    for preg in FEEDBACK_REGULARISATION * 10.0 ** np.arange(5):
        solver.preg = float(preg)
        try:
            solver.backwardPass()
        except Exception:  # crocoddyl's "backward_error": a Quu not positive definite
            continue
        return np.array(solver.K)
    return np.full((len(solver.us), len(solver.us[0]), ndx), np.nan)


def _grasp_peaks(prob: _Problem, xs, us) -> np.ndarray:
    """The largest grasp moment and force norms over the nodes of a plan (in the rows asked for)."""
    g = prob.grasp
    assert g is not None
    d = g.pmodel.createData()
    nq = g.pmodel.nq
    peaks = np.zeros(len(g.rows))
    # a solve on too short a horizon can run away: its peaks are then inf or nan, and fail the bound
    with np.errstate(over="ignore", invalid="ignore"):
        for x, u in zip(xs[:-1], us):
            w, _, _ = g.wrench(d, x[:nq], x[nq:], u)
            peaks = np.maximum(peaks, [np.linalg.norm(p) for p in g._parts(w)])
    return np.where(np.isfinite(peaks), peaks, np.inf)


def _satellite_momentum_change(g: GraspWrench, x, target: str) -> float:
    """|dh| the grasp must give the satellite about its centre of mass (a norm: the same in any axes): all of
    its momentum for "rest"; for "rigidise", what takes it to the stack's spin I_sys^-1 h_tot, both taken at
    the initial configuration (an estimate: the configuration moves)."""
    m = g.pmodel
    d = m.createData()
    q, v = x[: m.nq], x[m.nq:]
    pin.forwardKinematics(m, d, q, v)
    R = pin.updateFramePlacement(m, d, g.frame).rotation
    vf = pin.getFrameVelocity(m, d, g.frame, pin.LOCAL).vector
    h_local = (g.to_com @ (g.I @ vf))[3:]  # about the centre of mass, frame axes
    if target == "rest":
        return float(np.linalg.norm(h_local))
    hg = pin.computeCentroidalMomentum(m, d, q, v).angular
    pin.ccrba(m, d, q, v)
    spin = R.T @ np.linalg.solve(d.Ig.inertia, hg)  # the rigid stack's angular velocity, frame axes
    return float(np.linalg.norm(g.inertia.inertia @ spin - h_local))


def _regula_falsi(lo: _Solve, hi: _Solve, tolerance: float, step: float, damp=(1.0, 1.0)) -> float:
    """The next horizon to try between one not reached (lo) and one reached (hi): where the line through
    their residuals crosses the tolerance (regula falsi), kept `step` inside the bracket so that either
    answer shrinks it by at least that much.

    Below the minimum time the residual a solve stalls at falls smoothly, nearly linearly, with T (on the
    space robot: 3.5e-3 at 1.297 s, 1.19e-3 at 1.412 s, 1.02e-3 at 1.419 s, the minimum 1.421 s), so the
    crossing lands next to the minimum where bisection would halve the bracket six times. Both residuals
    err high (a stalled solve stops above its optimum, a reached one at half the tolerance), which puts the
    crossing nearer hi: on the reached side. When lo failed for the grasp's bound and not the residual, the
    line says nothing: the midpoint.

    damp scales lo's and hi's residual over the tolerance: the Illinois variant (Dowell & Jarratt, "A
    modified regula falsi method for computing the root of an equation", BIT 11, 1971) halves the end that
    has stayed while the other moved twice, so that the crossing leaves it (`_illinois`)."""
    a, b = lo.horizon, hi.horizon
    fa, fb = damp[0] * (lo.residual - tolerance), damp[1] * (hi.residual - tolerance)
    if b - a <= 2 * step or not (np.isfinite(fa) and fa > 0 >= fb):
        return 0.5 * (a + b)  # no room for the margins (they would cross), or no line to follow
    trial = b - fb * (b - a) / (fb - fa)
    return float(min(max(trial, a + step), b - step))


def _illinois(sides: list[bool]) -> tuple[float, float]:
    """Regula falsi's damping of (lo, hi) after the ends each probe moved (True: hi, the reached one): the
    end that has stayed through the last k >= 2 moves of the other counts 2^-(k-1) of its residual. Plain
    regula falsi keeps one end when the function is convex there, and near the minimum time the reached
    side's residuals sit just under the tolerance: each crossing then lands a step from hi."""
    k = next((i for i, side in enumerate(reversed(sides)) if side != sides[-1]), len(sides))
    scale = 0.5 ** max(0, k - 1)
    return (scale, 1.0) if sides and sides[-1] else (1.0, scale)


@dataclass(frozen=True)
class Seed:
    """A control known to bring the target within tolerance: another law's run on the same model (the qp
    law's), times (M+1,) from 0 to the time it reached the target, xs (M+1, nq+nv) its states there, us (M,
    nv) the force held from each sample over the next. Its end time proves the minimum no longer (a feasible
    control of that length exists), so the search starts there and only goes down (`plan_min_time`)."""

    times: np.ndarray
    xs: np.ndarray
    us: np.ndarray

    @property
    def horizon(self) -> float:
        return float(self.times[-1])


def _seeded(model: pin.Model, seed: Seed, n: int) -> tuple[list, list]:
    """A seed's states and controls on n equal nodes of its own normalised time (s = t / T): the states at
    the nodes (the configuration interpolated on its manifold, Pinocchio's `interpolate`; the velocity
    linearly), each node's control the mean of the seed's held force over the node (its exact integral:
    the force is piecewise constant). A seed is a closed-loop law's run, or a plan on other nodes: its
    controls alone, held open loop, leave its path (the qp law's on the space robot with wheels ended
    1.7 rad/s off), so FDDP starts from its states too and closes the gaps between them."""
    times = np.asarray(seed.times, float) / seed.horizon
    xs, us = np.asarray(seed.xs, float), np.asarray(seed.us, float)
    nq = model.nq
    nodes = np.linspace(0.0, 1.0, n + 1)
    states = []
    for s in nodes:
        i = int(min(max(np.searchsorted(times, s, side="right") - 1, 0), len(times) - 2))
        w = float(np.clip((s - times[i]) / (times[i + 1] - times[i]), 0.0, 1.0))
        q = pin.interpolate(model, xs[i, :nq], xs[i + 1, :nq], w)
        states.append(np.concatenate([q, (1 - w) * xs[i, nq:] + w * xs[i + 1, nq:]]))
    # the held force's integral at the samples, then its mean over each node
    integral = np.vstack([np.zeros(us.shape[1]), np.cumsum(us * np.diff(times)[:, None], axis=0)])
    at = np.column_stack([np.interp(nodes, times, integral[:, j]) for j in range(us.shape[1])])
    controls = list(np.diff(at, axis=0) / np.diff(nodes)[:, None])
    return states, controls


def _resample(us: np.ndarray, n: int) -> list:
    """Controls held over n equal nodes, from a plan on another grid of the same normalised time."""
    m = len(us)
    idx = np.minimum((np.arange(n) + 0.5) * m / n, m - 1).astype(int)
    return [us[i].copy() for i in idx]


def momentum_estimate(model: pin.Model, q0, v0, lower, upper, rows, coupled=()) -> float:
    """The joint-momentum estimate of the time to stop the target dofs: max_j |(H* v)_j| / tau_j over them,
    H* the inertia of the driven dofs with the undriven ones (box [0, 0]: a free-floating base) eliminated,
    H* = H_dd - H_fd^T H_ff^-1 H_fd (Nenchev & Yoshida 1999's generalized inertia; Aghili 2009's |h| / tau for
    a lone body). An estimate, not a bound: the velocity terms move each dof's momentum too. A moving target
    dof without actuation of its own counts its generalized momentum over the largest reach of the driven
    dofs that are not targets (a base's rotation stopped by its wheels); inf when there are none,
    unless it is `coupled` (driven through the others alone, as a hinge at the grasp is: the estimate then
    speaks for the driven dofs only)."""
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
    stuck = [j for j in rows if j in set(free.tolist()) - set(np.asarray(coupled, int).tolist())]
    # a target dof nothing drives (a base turned by wheels) is stopped through the dofs that are driven
    # but are not targets (the wheels, which take its momentum): its generalized momentum over their reach
    carriers = [i for i, j in enumerate(driven) if j not in set(rows.tolist())]
    if stuck and any(abs(v0[j]) > 0 for j in stuck):
        if not carriers:
            return float("inf")
        p_stuck = (M @ v0)[stuck]
        times.append(float(np.max(np.abs(p_stuck))) / float(np.max(reach[carriers])))
    return max(times, default=0.0)


def _check_inputs(model: pin.Model, q0, v0, lower, upper, **positive) -> None:
    """Shapes and values, said in one line each: the caller (the command line) reports them as user errors."""
    for name, value, size in (("q0", q0, model.nq), ("v0", v0, model.nv), ("lower", lower, model.nv),
                              ("upper", upper, model.nv)):
        arr = np.asarray(value, float)
        if arr.shape != (size,) or not np.all(np.isfinite(arr)):
            raise UserError(f"{name} must be {size} finite numbers, got {np.asarray(value).tolist()!r}")
    if np.any(np.asarray(lower, float) > 0) or np.any(np.asarray(upper, float) < 0):
        raise UserError("the box must hold zero on every dof (lower <= 0 <= upper): zero is doing nothing")
    for name, value in positive.items():
        if not (np.isfinite(value) and value > 0):
            raise UserError(f"{name} must be a finite number > 0, got {value!r}")


def plan_min_time(model: pin.Model, q0, v0, lower, upper, *, target: str = "rigidise", arm_v=(),
                  tolerance: float = 1e-3, horizon_cap: float = 60.0, node_dt: float = 0.05,
                  grasp_frame: int | None = None, grasp_moment_limit: float | None = None,
                  grasp_force_limit: float | None = None, grasp_inertia: pin.Inertia | BodyInertia | None = None,
                  time_tolerance: float = 2e-3, stall_window: int = 40,
                  max_iterations: int = 300, weights: tuple[float, float, float] = (1.0, 1e4, 1e-6),
                  target_v=None, coupled=(), resimulate_plan: bool = True, seed: Seed | None = None) -> OptimalPlan:
    """The minimum-time plan bringing the target's rates within `tolerance`, controls inside [lower, upper].

    model: the post-capture stack (g = 0); q0, v0 its state after the capture; lower, upper (nv,) the box on
    each velocity dof's generalized force ([0, 0] where nothing acts). target "rigidise" stops the arm's
    rates (`arm_v`, and every non-base dof such as wheels), "rest" every rate. The horizon starts at the
    joint-momentum estimate (`momentum_estimate`), is bracketed, then narrowed by regula falsi on the
    residuals (`_regula_falsi`) until the bracket is `time_tolerance` of it wide; each horizon has
    ceil(T / node_dt) RK4 nodes, or, when the estimate's horizon spans COARSE_MIN_NODES nodes of COARSE
    node_dt and no grasp bound is asked, the search runs on those and its minimum is solved again on COARSE times as many (at most
    node_dt long), the plan returned. A solve that gains less than
    1 % of its residual over `stall_window` iterations (over NEAR_WINDOW steps taken once it is within
    NEAR tolerances of the target, when no grasp bound is asked) counts as not reaching the target: a shorter window
    is faster and may call a feasible horizon infeasible (the minimum found is then longer). weights: the target's rates
    per unit time over the horizon, at the end, and the controls' regularisation (per unit of each box).

    A bound on the grasp's moment (about the satellite's centre of mass) or force, in norm, at frame
    `grasp_frame` (the satellite's; its inertia there is `grasp_inertia`, or the frame's own) makes each
    horizon's cost carry a barrier on it (`GraspWrench`), starting `margin` inside the bound; a horizon is
    feasible only if the bound holds at every node.
    target_v: the velocity dofs to stop, when the target's own rows are not the ones meant (with wheels,
    "rest" is the base's rotation and the arm's rates: the wheels keep spinning with the momentum, and
    the base's translation, which no wheel changes, keeps its velocity).
    coupled: unactuated dofs the target stops through the coupling alone (a hinge capture's joint at the
    grasp; `momentum_estimate`).
    seed: another law's run that reaches the target (`Seed`): the search starts from its states and controls
    at its time to rest, which bounds the minimum from above, and goes down from there, each horizon
    warm-started from the last reached plan's states and controls (FDDP's infeasible start), not from the
    joint-momentum estimate and a rollout of controls alone. For a target the estimate misjudges: the base's
    rotation stopped through wheels (`optimal_law.run_optimal` seeds that case with the qp law's run).
    resimulate_plan=False leaves the re-simulation to the caller, who replays the plan on its own plant
    (`optimal_law.run_optimal`, which reports that gap): `resimulated` and `applied` are then empty and
    `resimulation_gap` is nan.
    Raises OptimalControlError when even `horizon_cap` does not reach the target.
    """
    if target not in _TARGETS:
        raise UserError(f"target must be one of {_TARGETS}, got {target!r}")
    _check_inputs(model, q0, v0, lower, upper, tolerance=tolerance, horizon_cap=horizon_cap, node_dt=node_dt,
                  time_tolerance=time_tolerance)
    bounded = grasp_moment_limit is not None or grasp_force_limit is not None
    t_start = time.perf_counter()
    cmodel = _crocoddyl_model(model)
    nv = cmodel.nv
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    x0 = np.concatenate([np.asarray(q0, float), np.asarray(v0, float)])
    rows = _target_rows(cmodel, target, arm_v) if target_v is None else np.unique(np.asarray(target_v, int))
    if seed is not None:
        # the running cost per unit of the seed's horizon, a mean over it: the terminal weight keeps the share
        # it has on the ~1 s horizons the weights were set on. At 18 s under the running weight itself its
        # pull along the path held the space robot with wheels 2.5e-3 to 4e-3 rad/s short of the target,
        # rising as a solve went on; at 1 / 18 the same solve reached 5e-4
        weights = (weights[0] / seed.horizon, *weights[1:])
    # near the minimum a seeded search's residual creeps down, linearly, for ~100 iterations (0.5 to 1 % a
    # step on the space robot with wheels at 16.2 s, reached after 60): the short window would call it
    # settled after six
    prob = _Problem(cmodel, x0, lower, upper, rows, node_dt, weights, every_dof=bounded, near_stop=seed is None)
    estimate = momentum_estimate(cmodel, q0, v0, lower, upper, rows, coupled)
    if bounded:
        limits = [(r, lim) for r, lim in (("moment", grasp_moment_limit), ("force", grasp_force_limit))
                  if lim is not None]
        if grasp_frame is None:
            raise UserError("a grasp wrench bound needs grasp_frame, the satellite's frame")
        inertia = grasp_inertia if grasp_inertia is not None else cmodel.frames[grasp_frame].inertia
        if isinstance(inertia, BodyInertia):  # plain data from the layers above: Pinocchio's here
            inertia = pin.Inertia(inertia.mass, np.asarray(inertia.com, float), np.asarray(inertia.rotational, float))
        if not inertia.mass > 0:
            raise UserError("the grasp frame carries no inertia: give grasp_inertia, the satellite's at that frame")
        if any(not lim > 0 for _, lim in limits):
            raise UserError(f"grasp wrench limits must be > 0, got {dict(limits)}")
        prob.grasp_limits = np.array([lim for _, lim in limits], float)
        prob.grasp = GraspWrench(prob.state, cmodel, grasp_frame, inertia, tuple(r for r, _ in limits),
                                 prob.grasp_limits, flat_below=1.0 - prob.margin, driven=prob.driven)
        if grasp_moment_limit is not None:
            # Aghili 2009: the satellite's angular momentum about its centre of mass changes no faster than
            # the bound; to rest it loses all of it, rigidised it ends turning with the stack
            change = _satellite_momentum_change(prob.grasp, x0, target)
            needed = change / grasp_moment_limit
            # an estimate (the configuration moves, and I_sys with it: 3.84 s against the 3.85 s found on the
            # space robot under 3 N m), so refused only when it is twice the cap: no search, no exit 3 later
            if needed > 2 * horizon_cap:
                raise UserError(f"infeasible: under the grasp-moment bound {grasp_moment_limit:g} N m the satellite's "
                                f"momentum change |dh| = {change:.4g} N m s takes about {needed:.4g} s (Euler's law), "
                                f"beyond the horizon cap {horizon_cap:g} s: raise the bound or the horizon")
            estimate = max(estimate, needed)
    if not np.isfinite(estimate):
        raise OptimalControlError("a dof the target stops has no actuation (box [0, 0]) and is moving",
                                  float(np.max(np.abs(x0[cmodel.nq:][rows]))), 0.0)
    solves, iterations = 0, 0
    trials: list[tuple[float, float, float, int]] = []

    def feasible(s: _Solve) -> bool:
        return s.in_box and s.residual <= tolerance

    def nodes(horizon: float, dt: float) -> int:
        return max(1, int(np.ceil(horizon / dt - 1e-9)))

    # the search's grid (COARSE), decided once from the estimate: one grid for the residuals regula falsi
    # compares. Not under a grasp bound: there the minimum moves with the grid (the space robot under 3 N m:
    # 3.8778 s searched on coarse nodes, 3.8511 on the fine ones, 0.7 %, beyond the search's tolerance; the
    # bounded moment is no bang-bang of the joints' box, and half as many controls follow it less closely).
    # Nor from a seed: the space robot with wheels came to rest in 14.37 s searched on coarse nodes, 13.75 s
    # on the fine ones (4.5 %), for 10 % less time
    coarse = not bounded and seed is None and nodes(estimate, COARSE * node_dt) >= COARSE_MIN_NODES

    def attempt(horizon: float, guess, n: int | None = None, reach: float = 0.5) -> _Solve:
        nonlocal solves, iterations
        fine = n is not None or not coarse  # the coarse search's plans are solved again, their gains never used
        n = n or nodes(horizon, COARSE * node_dt if coarse else node_dt)
        xs, us = _seeded(cmodel, guess, n) if isinstance(guess, Seed) else (None, _resample(guess, n))
        s = _solve(prob, horizon, n, us, max_iterations, tolerance, stall_window, reach, gains=fine, xs_guess=xs)
        solves, iterations = solves + 1, iterations + s.iterations
        trials.append((horizon, s.residual, float(feasible(s)), s.iterations))
        return s

    def follow(s: _Solve):
        """What the next horizon starts from: a reached plan's controls, or with a seed its states too."""
        return s.us if seed is None else Seed(np.linspace(0.0, s.horizon, len(s.us) + 1), s.xs, s.us)

    # bracket [lo (not reached), best (reached)] from the seed's time to rest, or from the estimate: it is
    # within tens of per cent
    if seed is None:
        best = attempt(min(horizon_cap, max(estimate, 4 * node_dt)), np.zeros((1, nv)))
    else:
        best = attempt(min(horizon_cap, seed.horizon), seed)
    lo: _Solve | None = None
    while not feasible(best):
        if best.horizon >= horizon_cap:
            raise OptimalControlError(f"the target is not reached within the horizon cap ({horizon_cap:g} s)",
                                      best.residual, best.horizon)
        lo, best = best, attempt(min(horizon_cap, 1.25 * best.horizon), follow(best))
    shrink = SHRINK
    while lo is None:  # down from a reached estimate, by steps that grow while they are reached
        s = attempt(shrink * best.horizon, follow(best))
        best, lo = (s, None) if feasible(s) else (best, s)
        shrink *= shrink
    sides: list[bool] = []  # which end each probe moved (True: the reached one)
    while best.horizon - lo.horizon > time_tolerance * best.horizon:
        step = time_tolerance * best.horizon
        trial = _regula_falsi(lo, best, tolerance, step, _illinois(sides))
        s = attempt(trial, follow(best))
        sides.append(feasible(s))
        best, lo = (s, lo) if sides[-1] else (best, s)
    if coarse:
        # the coarse minimum on the fine grid, COARSE fine nodes to a coarse one (its controls are a plan
        # there), solved until it is feasible by the search's own test (within the tolerance: the search
        # stops a solve at half of it so that regula falsi's line runs through residuals a reached solve
        # has settled; on the space robot the coarse plan's controls reached it at the first iteration and
        # the half took six more). Not reached (the fine RK4 moves the end by the coarse one's error): the
        # horizon grows, by the search's tolerance and then twice as much at each step, until it is (an upper
        # bound like any reached horizon, at most one step above the fine grid's own)
        s = attempt(best.horizon, follow(best), COARSE * len(best.us), reach=1.0)
        growth = time_tolerance
        while not feasible(s):
            if s.horizon >= horizon_cap:
                raise OptimalControlError(f"the target is not reached within the horizon cap ({horizon_cap:g} s)",
                                          s.residual, s.horizon)
            grown = min(horizon_cap, (1 + growth) * best.horizon)
            s = attempt(grown, follow(best), COARSE * nodes(grown, COARSE * node_dt), reach=1.0)
            growth *= 2
        best = s
    solve_s = time.perf_counter() - t_start
    n = len(best.us)
    times = np.linspace(0.0, best.horizon, n + 1)
    if resimulate_plan:
        resim, applied, (_, between, node) = resimulate(cmodel, best.xs, best.us, best.K, times, lower, upper)
        gap = resimulation_gap(lambda a, b: pin.difference(cmodel, a, b), cmodel.nq, best.xs, resim)
        # the grasp's peaks over the re-simulated motion between the nodes too, each sample under its node's control
        peaks = {} if prob.grasp is None else dict(zip(prob.grasp.rows, map(float, _grasp_peaks(
            prob, np.vstack([between, resim[-1:]]), applied[node]))))
    else:  # the caller replays the plan on its own plant (Scenario.detumble does): no second re-simulation
        resim, applied, gap, peaks = np.empty((0, best.xs.shape[1])), np.empty((0, nv)), float("nan"), {}
    return OptimalPlan(times=times, xs=best.xs, us=best.us, K=best.K, converged=best.converged,
                       iterations=iterations, residual=best.residual, solve_s=solve_s, resimulated=resim,
                       applied=applied, resimulation_gap=gap, target=target, tolerance=tolerance, solves=solves,
                       lower=lower, upper=upper, target_v=rows, estimate=estimate,
                       grasp_peaks=peaks, trials=np.array(trials, float))


def resimulate(model: pin.Model, xs, us, K, times, lower, upper, rtol: float = 1e-11, atol: float = 1e-13,
               substeps: int = 4):
    """The plan's law replayed by vmscap's DOP853 with Pinocchio's ABA: over node k the control
    u = clip(us_k - K_k (x_k^ (-) xs_k), lower, upper) is held (a sampled feedback, as a computer applies it),
    x_k^ the re-simulated state at the node.

    The configuration stays on its manifold: each node is integrated in the chart q = q_k^ (+) delta
    (Pinocchio's `integrate`), delta' = (d integrate / d delta)^-1 v, so a quaternion never leaves the unit
    sphere and the plane's coordinates stay plain. Returns the states at the nodes, the applied controls,
    and the motion between the nodes (DOP853's dense output at `substeps` equal steps of each node: times,
    states, and the index of the node whose control acts), where the limits a node does not show are checked.
    """
    data = model.createData()
    nq, nv = model.nq, model.nv
    xs = np.asarray(xs, float)
    out = np.empty_like(xs)
    out[0] = xs[0]
    applied = np.empty((len(us), nv))
    s_times: list[float] = []
    s_states: list[np.ndarray] = []
    s_nodes: list[int] = []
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

        when = np.linspace(times[k], times[k + 1], substeps + 1)
        ys = dop853(rhs, np.concatenate([np.zeros(nv), v_k]), when, rtol, atol)
        states = [np.concatenate([pin.integrate(model, q_k, y[:nv]), y[nv:]]) for y in ys]
        out[k + 1] = states[-1]
        s_times.extend(when[:-1])
        s_states.extend(states[:-1])
        s_nodes.extend([k] * substeps)
    return out, applied, (np.array(s_times), np.array(s_states), np.array(s_nodes, int))


def resimulation_gap(difference, nq: int, xs, resim) -> float:
    """max over nodes of the plan-re-simulation difference, positions over max(1, |q|), velocities over
    the largest planned speed (so a plan that ends at rest is still judged by its own scale). difference:
    q1 (-) q0 on the configuration manifold (Pinocchio's `difference` of the model the states are of);
    xs and resim (N, nq + nv), row for row the same instants. One definition for the plan's own
    re-simulation here and the replay on the plant (`optimal_law`)."""
    xs, resim = np.asarray(xs, float), np.asarray(resim, float)
    dq = np.array([difference(a[:nq], b[:nq]) for a, b in zip(xs, resim)])
    dv = resim[:, nq:] - xs[:, nq:]
    q_scale = max(1.0, float(np.max(np.abs(xs[:, :nq]))))
    v_scale = max(float(np.max(np.abs(xs[:, nq:]))), 1e-12)
    return float(max(np.max(np.abs(dq)) / q_scale, np.max(np.abs(dv)) / v_scale))
