"""Detumbling laws on the stack: each gives the generalized force (nv,) at a state.

- `HoldLaw`: the thesis's computed torque (4.30) holding the arm at its capture angles (continuous,
  evaluated inside the integrator's right-hand side), `control.ComputedTorque` on the stack.
- `QPLaw` (``qp``): a small QP per control step (proxsuite), the force held over the step: the
  target velocities y = S v (the arm's joint rates to rigidise; with base actuators also the base's
  angular velocity, to rest) driven dead-beat, y + dt S q-ddot = 0, in the metric
  W = (S M^-1 S^T)^-1 of their generalized momenta. With the base free and S the arm's joints, W is
  the Schur complement M~ of (4.25), the arm's free-floating inertia H*, and W S q-ddot = u - C~
  (4.24): the objective decouples per joint, each saturating at its limit until its momentum
  (H* q-dot)_j is spent: the joint-momentum estimate max_j |(H* q-dot_0)_j| / tau_j.
- ``aghili``: Aghili 2009's law: the moment on the target opposes its angular momentum about its
  centre of mass at the bound's magnitude (`aghili_moment`): each step first the torques in the box
  whose grasp moment (linear in them at the state) comes nearest, |moment| <= tau_b a hard
  constraint (the power row below yielding if it leaves no such torque); then, the moment held
  within MOMENT_SLACK tau_b of that one, the rates are led, in the torques that leave the moment
  unchanged, to the least-energy motion carrying the satellite's spin
  (`Stack.least_energy_velocity`). Without that, and without the power bound below, the space
  robot's arm whirled up to 3 rad/s and the velocity terms of the grasp moment outgrew what its
  +-5 N m joints can cancel (the bound lost by 25x). On a planar hinge the moment is r x F, the
  hinge's force through the lever r from the satellite's centre: the same law, the force along r
  left free (it decelerates the satellite's translation).

Every QP has the box of the actuators (`Stack.force_box`), the wheels' capacity over the step, and
the grasp's force and moment bounds as norm balls, imposed by cutting planes (each violated
direction added as a half-space and the QP solved again): the norm bound holds to 1e-6 at the step's
start (for aghili at its end too, as predicted to second order in dt by `Stack.step_end`, a second
solve: between steps up to the sampling); and the arm joints' power <= 0. A QP that has no
solution (HiGHS's LP, not proxsuite's verdict, decides) is an infeasible bound (a user error naming
it) at the start, later a drift over the held step (the least wrench taken, counted).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np

from ..control import ComputedTorque, Gains, hold
from ..errors import UserError

#: Cutting planes per norm bound and step, at most, and the excess over a bound they leave (a
#: tighter one stacks near-parallel cuts that the QP solver reads as infeasible).
MAX_CUTS = 12
#: The target rates are aimed at zero over this many control steps (1: dead-beat).
SPREAD = 1.0
CUT_TOLERANCE = 1e-6
#: Aghili's law: the weight of the rates' objective (in the moment's null space) beside the moment's
#: tracking (0.1 held a 3, 5 and 10 N m bound on the space robot to 0.03 %; 1 and 0.01 did less well)
ARM_WEIGHT = 0.1
#: Aghili's objective: its first rows track the moment (x, y, z), the rest the rates
MOMENT_ROWS = 3
#: Aghili's law: how far (x tau_b, per axis) the rates' stage may move the moment from the best one
#: the first stage found. 0.1: Simulation 1's hinge at 0.1 N m in 1.98 s (bound 2.03 s), Vyas's in
#: 2.58 s (bound 2.50 s); 1e-6 (strict priority) left Vyas's arm where the moment's map vanished
#: (4.48 s), 0.5 slowed Simulation 1's (2.63 s)
MOMENT_SLACK = 0.1
LAWS = ("hold", "qp", "aghili", "optimal")


@dataclass(frozen=True)
class Bounds:
    """The detumbling's limits: joint torques (per arm joint, N m), the grasp's force (N) and moment
    (N m) norms (None: unbounded)."""

    joint_torque: np.ndarray
    grasp_force: float | None = None
    grasp_moment: float | None = None


def aghili_moment(h, bound: float, norm: str = "2", dt: float | None = None) -> np.ndarray:
    """The moment that stops a body's angular momentum h about its centre of mass in least time
    when the moment is bounded (Aghili, ICRA 2009): n = -tau h / |h| for a norm bound |n| <= tau,
    reached in |h_0| / tau; n_i = -tau sign(h_i) for a per-axis box, in ||h_0||_inf / tau. With dt,
    the last step is dead-beat (|h| / dt below the bound): the body lands at rest, no chatter."""
    h = np.asarray(h, float)
    if norm == "inf":
        step = np.abs(h) / dt if dt else np.full_like(h, np.inf)
        return -np.sign(h) * np.minimum(bound, step)
    size = float(np.linalg.norm(h))
    if size == 0.0:
        return np.zeros_like(h)
    magnitude = bound if not dt else min(bound, size / dt)
    return -magnitude * h / size


def _feasible_point(C, lower, upper, n: int) -> np.ndarray | None:
    """A u within box and cuts, by HiGHS's LP (None: there is none): the check behind every
    "infeasible" verdict. proxsuite's infeasibility test misfires on near-parallel cuts (a grasp
    bound at a step's start and at its end): on Simulation 1's hinge (0.1 N m) it called every step
    from 0.12 s on infeasible, each of which this LP solves, and the law, taking the verdict, applied
    the least moment (none) instead of Aghili's."""
    from scipy.optimize import linprog

    rows = C[n:]
    result = linprog(np.zeros(n), A_ub=np.vstack([rows, -rows]), b_ub=np.concatenate([upper[n:], -lower[n:]]),
                     bounds=list(zip(lower[:n], upper[:n])), method="highs")
    return np.asarray(result.x, float) if result.status == 0 else None


def _proxqp(H, g, C, lower, upper, start=None):
    """proxsuite's dense QP min 1/2 u^T H u + g^T u, lower <= C u <= upper: (met, u). start: a
    feasible point (HiGHS's) to begin from, its infeasibility test then off (it has been refuted).
    Out of iterations on a feasible point (a flat objective) counts as met: the constraints hold."""
    import proxsuite

    n = H.shape[0]
    qp = proxsuite.proxqp.dense.QP(n, 0, C.shape[0])
    qp.settings.eps_abs = 1e-9
    qp.settings.eps_rel = 0.0
    qp.settings.max_iter = 10_000
    if start is not None:
        qp.settings.eps_primal_inf = 0.0
        qp.settings.eps_dual_inf = 0.0
        qp.settings.initial_guess = proxsuite.proxqp.InitialGuess.WARM_START
    qp.init(H, g, None, None, C, lower, upper)
    if start is None:
        qp.solve()
    else:
        qp.solve(start, None, np.zeros(C.shape[0]))
    info = qp.results.info
    output = proxsuite.proxqp.QPSolverOutput
    met = info.status == output.PROXQP_SOLVED or (
        info.status == output.PROXQP_MAX_ITER_REACHED and info.pri_res <= 1e-9 * (1 + float(np.abs(upper).max())))
    return met, qp.results.x.copy(), info


class HoldLaw:
    """(4.30) on the stack's arm joints, holding their capture angles (K_d = 2 xi sqrt(K_p), 4.34)."""

    sampled = False
    name = "hold"

    def __init__(self, stack, q0, kp: float = 1.0, damping_ratio: float = 1.0):
        self.stack = stack
        gains = Gains.from_damping(kp, damping_ratio, len(stack.arm_v))
        self.law = ComputedTorque(stack, stack.arm_v, gains, hold(np.asarray(q0)[stack.arm_q]),
                                  configuration=stack.arm_q)
        self.solve_s = 0.0

    def __call__(self, t: float, q, v) -> np.ndarray:
        u = np.zeros(self.stack.nv)
        u[self.stack.arm_v] = self.law(t, q, v)
        return u


class QPLaw:
    """``qp`` or ``aghili``: a QP per control step of `dt` seconds (the module's docstring)."""

    sampled = True

    def __init__(self, stack, bounds: Bounds, dt: float, target: np.ndarray, name: str = "qp"):
        self.stack, self.bounds, self.dt, self.name = stack, bounds, dt, name
        self.target = np.asarray(target, int)
        # the relative rates (the arm's joints and a hinge's) in one metric: the hinge is driven only
        # through the arm, so its momentum must be weighed with the arm's
        parts = (np.concatenate([stack.arm_v, stack.hinge_v]).astype(int), stack.base_angular, stack.base_linear)
        self.groups = [np.intersect1d(self.target, p) for p in parts if np.intersect1d(self.target, p).size]
        self.lower, self.upper = stack.force_box(bounds.joint_torque)
        self.act = stack.actuated(bounds.joint_torque)
        self.solve_s = 0.0
        self.solves = 0
        self.violations = 0  # steps where no force met the grasp's bounds (the least wrench taken)
        # the arm's joints among the actuated: the power held <= 0 is theirs (wheels stopping the
        # base spin up, their energy grows; thrusters' work is external)
        self._arm = np.isin(self.act, stack.arm_v).astype(float)
        if name == "aghili" and bounds.grasp_moment is None:
            raise UserError("--law aghili: the law applies the grasp-moment bound: give --grasp-moment-limit")

    def _objective(self, q, v, B, a0, G, wc) -> tuple[np.ndarray, np.ndarray]:
        """(A, b) of the least-squares objective |A u - b|^2."""
        dt = self.dt
        aghili = self.name == "aghili"
        # aghili: the rates are led to the least-energy motion that carries the satellite's spin
        # (`Stack.least_energy_velocity`), not to zero: the arm must move while the spin is taken
        reference = self.stack.least_energy_velocity(q, v, self._Minv) if aghili else np.zeros_like(v)
        # one block per group of targets (the arm's joints; the base's rotation; its translation),
        # each in its own momentum metric (S M^-1 S^T)^-1: one coupled metric lets the arm whirl to
        # turn the base faster than the wheels or thrusters would
        rows, rhs = [], []
        for S in self.groups:
            W = np.linalg.inv(self._Minv[np.ix_(S, S)])
            rows.append(W @ B[S])
            rhs.append(-W @ (a0[S] + (v[S] - reference[S]) / (SPREAD * dt)))
        A, b = np.vstack(rows), np.concatenate(rhs)
        if not aghili:
            return A, b
        assert self.bounds.grasp_moment is not None  # aghili's, checked in __init__
        tau_b = self.bounds.grasp_moment
        h = self.stack.satellite_angular_momentum(q, v)
        n_d = aghili_moment(h, tau_b * (1 - 10 * CUT_TOLERANCE), dt=dt)  # inside the ball the cuts keep
        # the moment first; the rates only in the torques that leave it unchanged (the null space
        # of its map): a weighted sum let them take the moment's torques, and the arm, its rates
        # undamped where the moment did not need them, whirled (3 rad/s on the space robot) until
        # the velocity terms of the grasp moment outgrew what the joints' box can cancel
        Gm = G[3:]
        P = np.eye(Gm.shape[1]) - np.linalg.pinv(Gm) @ Gm
        k = ARM_WEIGHT / max(float(np.abs(A).max()), 1e-300)
        return np.vstack([Gm / tau_b, k * A @ P]), np.concatenate([(n_d - wc[3:]) / tau_b, k * b])

    def __call__(self, t: float, q, v) -> np.ndarray:
        started = time.perf_counter()
        stack, act = self.stack, self.act
        self._Minv = Minv = stack.mass_matrix_inverse(q)
        a0 = stack.free_accelerations(q, v)
        B = Minv[:, act]
        W_g, w0 = stack.grasp_map(q, v)
        G, wc = W_g @ B, W_g @ a0 + w0  # the grasp wrench, affine in u
        A, b = self._objective(q, v, B, a0, G, wc)
        lo, hi = self.lower[act].copy(), self.upper[act].copy()
        if stack.wheel_axes:  # each wheel's momentum stays within its capacity over the step
            h_w = stack.wheel_momentum(q, v)
            cap = np.asarray(stack.actuation.wheel_capacity)
            at = np.searchsorted(act, stack.wheel_v)
            lo[at] = np.maximum(lo[at], np.minimum(0.0, (-cap - h_w) / self.dt))
            hi[at] = np.minimum(hi[at], np.maximum(0.0, (cap - h_w) / self.dt))
        rates = self._arm * np.asarray(v, float)[act]
        if self.name != "aghili":
            # onto the box: the QP solver meets it to its tolerance (1e-9), the actuators exactly
            u = np.clip(self._solve(A, b, lo, hi, [(G, wc)], t, rates), lo, hi)
        else:
            # Aghili's moment first (its rows alone), then the whole objective with the moment held
            # within MOMENT_SLACK of the first's: one weighted sum let the rates' block, 1e4 times
            # the moment's on Simulation 1's hinge (its metric the arm's inertia), trade the moment
            # through the power and box rows for rates: it sat at +tau_b instead of -tau_b, the
            # spin grew to 0.85 rad/s
            m = MOMENT_ROWS
            start = self.violations
            first, before = self._aghili_step(A[:m], b[:m], lo, hi, G, wc, t, rates, q, v, a0, B, ())
            if before > start:  # the arm's power <= 0 yields to the bounded moment: on Simulation 1's
                # hinge, joint 1's rate crossing zero left joint 2's work, which the moment needs,
                # nowhere to go, and the law lost the bound and its sign while the spin was half taken
                self.violations = start  # (zero rates: no power row)
                first, before = self._aghili_step(A[:m], b[:m], lo, hi, G, wc, t, 0 * rates, q, v, a0, B, ())
            moment = G[3:] @ first + wc[3:]
            band = MOMENT_SLACK * self.bounds.grasp_moment  # type: ignore[operator]
            held = []
            for row, n_i, w_i in zip(G[3:], moment, wc[3:]):
                scale = float(np.linalg.norm(row))
                if scale > 1e-12 * max(float(np.abs(G[3:]).max()), 1e-300):  # the plane's x, y rows are zero
                    held += [(row / scale, (n_i + band - w_i) / scale), (-row / scale, (band - n_i + w_i) / scale)]
            u, after = self._aghili_step(A, b, lo, hi, G, wc, t, rates, q, v, a0, B, tuple(held))
            if after > before:  # the rates' step found no force within the bounds: the moment's own
                u, self.violations = first, before
        out = np.zeros(stack.nv)
        out[act] = u
        self.solve_s += time.perf_counter() - started
        self.solves += 1
        return out

    def _aghili_step(self, A, b, lo, hi, G, wc, t, rates, q, v, a0, B, held) -> tuple[np.ndarray, int]:
        """(u, violations so far): the QP with the grasp's bounds at the step's start, then again with
        them at the step's end too, at the state that force leads to (to second order in dt):
        aghili rides on its bound (|moment| = tau_b each step), so the state's drift over the held
        step would take it over. (The qp law with the same check on Vyas's system chattered between
        the two ends and did not settle.) held: cuts that stay (the moment of the first stage)."""
        stack, act = self.stack, self.act
        before = self.violations
        # onto the box: the QP solver meets it to its tolerance (1e-9), the actuators exactly
        u = np.clip(self._solve(A, b, lo, hi, [(G, wc)], t, rates, held), lo, hi)
        q_e, v_e = stack.step_end(q, v, a0 + B @ u, self.dt)
        Minv_e = stack.mass_matrix_inverse(q_e)
        W_e, w0_e = stack.grasp_map(q_e, v_e)
        end = (W_e @ Minv_e[:, act], W_e @ stack.free_accelerations(q_e, v_e) + w0_e)
        self.violations = before  # the step counts by its final solve
        u = np.clip(self._solve(A, b, lo, hi, [(G, wc), end], t, rates, held), lo, hi)
        return u, self.violations

    def _solve(self, A, b, lo, hi, maps, t, rates, held=()) -> np.ndarray:
        """min |A u - b|^2 + eps |u|^2 in the box, the grasp's norm bounds by cutting planes, and the
        arm joints' power rates . u <= 0: with the base free the stack's kinetic energy changes by
        exactly that power, so it never grows. Without it a saturated joint lets the others'
        dead-beat pump the arm (the Panda's light links under 87 N m run away). maps: the grasp
        wrench's (G, wc), w = G u + wc, at each state where its bounds must hold. held: cuts
        (row, upper) kept throughout, but dropped with the others when no force meets the bounds."""

        n = A.shape[1]
        H = A.T @ A
        H += 1e-8 * max(np.trace(H) / n, 1e-300) * np.eye(n)  # unique where the targets leave u free
        g = -A.T @ b
        # rows of unit norm: the solver's equilibration divides by a row's size (a vanishing one,
        # the arm's rates at rest, turns into noise)
        size = float(np.linalg.norm(rates))
        keep = size > 1e-12
        power = (rates / max(size, 1e-300), 0.0)
        cuts: list[tuple[np.ndarray, float]] = ([power] if keep else []) + list(held)
        parts = [(slice(0, 3), self.bounds.grasp_force, "force"), (slice(3, 6), self.bounds.grasp_moment, "moment")]
        checks = [(G, wc, rows, bound) for G, wc in maps for rows, bound, _ in parts if bound is not None]
        u = np.clip(np.zeros(n), lo, hi)  # no force, if the solver never answers (said below)
        for _ in range(MAX_CUTS):
            C = np.vstack([np.eye(n), *[c for c, _ in cuts]]) if cuts else np.eye(n)
            upper = np.concatenate([hi, [r for _, r in cuts]])
            # a one-sided cut as a wide two-sided row: proxsuite's infeasibility test misreads
            # -1e20 beside rows of order one
            width = 1e3 * (1.0 + float(np.abs(upper).max()))
            lower = np.concatenate([lo, upper[n:] - width])
            met, x, info = _proxqp(H, g, C, lower, upper)
            point = None if met or not cuts else _feasible_point(C, lower, upper, n)
            if point is not None:  # proxsuite's verdict refuted: solved again from HiGHS's point
                met, x, info = _proxqp(H, g, C, lower, upper, start=point)
                if not met:  # still no answer: the feasible point itself (the cuts it meets hold)
                    met, x = True, point
            if not met and cuts and t > 0:
                # the state drifted over the held step to where no force meets the bound: the
                # least wrench the actuators can make instead (the result's peaks show the excess)
                for G, wc, rows, bound in checks:
                    A = np.vstack([A, 1e3 * G[rows] / bound])
                    b = np.concatenate([b, -1e3 * wc[rows] / bound])
                H = A.T @ A + 1e-8 * max(np.trace(A.T @ A) / n, 1e-300) * np.eye(n)
                g = -A.T @ b
                cuts = [power] if keep else []
                self.violations += 1
                continue
            if not met:
                which = " and ".join(k for _, bound, k in parts if bound is not None)
                raise UserError(f"infeasible bound: at t = {t:.4g} s no actuator forces within their limits keep the "
                                f"grasp {which or 'wrench'} within its bound (the QP: {info.status.name}, primal "
                                f"residual {info.pri_res:.3g})")
            u = x
            added = False
            for G, wc, rows, bound in checks:
                w = G[rows] @ u + wc[rows]
                size = float(np.linalg.norm(w))
                if size > bound * (1 + CUT_TOLERANCE):
                    d = w / size  # the half-space d . w <= bound: tangent to the ball where w left it
                    row = d @ G[rows]
                    scale = max(float(np.linalg.norm(row)), 1e-300)
                    cuts.append((row / scale, (bound - d @ wc[rows]) / scale))
                    added = True
            if not added:
                return u
        return u
