"""Where and when to grasp: inverse kinematics at the predicted grasp pose, the arm's self-motion,
the impact of each candidate, and the search over grasp instants x self-motion.

A candidate is a grasp instant t in the window and a VMS configuration whose end-effector holds the
capture's constraint with the target's grasp frame at t (the weld: the whole pose; the hinge: the
point), the base at its pose before the approach, the VMS at rest (the approach ends at rest; see
`approach` for the base's reaction, which moves the base, and the correction it makes). Its cost
is the impact vmscap's own map gives on the free-floating system (`impact.impact`: the plastic
weld P = (G_r + G_t)^-1 (v_t - v_r) of Yoshida's extended inversed inertia tensor
G = J H^-1 J^T, Nenchev & Yoshida 1999), measured by a named objective.

Redundancy r = (arm joints) - (constrained rows). r >= 1: the self-motion manifold at the grasp
pose is walked along the Jacobian's null space (a predictor step in the null direction, a
minimum-norm Newton corrector back onto the pose), parametrised by its arc length s in joint space
(rad) from the first solution; with r > 1 the walk follows one curve of the r-dimensional manifold.
r = 0 (a 6-DoF arm's weld, the planar 2R's hinge): the discrete branches (elbow up and down) from
several Newton starts. Joint position limits bound every candidate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..config.spec import plan_objective
from ..engine import lu_solve
from ..errors import UserError
from ..impact import constrained_map, impact
from ..results import frozen_arrays
from . import so3

#: The objectives and what each measures of an impact (the names `config.PLAN_OBJECTIVES` checks).
OBJECTIVES = {
    "impulse": "the impulse's norm |(F, M / 1 m)| (N s)",
    "base-rate": "the base's angular velocity after the impact (rad/s)",
    "joint-rate": "the largest arm joint rate after the impact (rad/s)",
    "energy": "the kinetic energy lost (J)",
}
#: Inverse kinematics: the pose error that counts as reached, iterations, the largest joint step,
#: and the iterations without the error halving after which Newton has stalled (a target out of
#: reach: the error wanders about its floor; a converging Newton halves it every step or two,
#: by clipped steps far out and quadratically near).
IK_TOLERANCE, IK_ITERATIONS, IK_STEP, IK_STALL = 1e-12, 60, 0.5, 10
#: Self-motion walk: the predictor step (rad of joint-space arc) and the longest arc each way.
WALK_STEP, WALK_ARC = 0.2, 4 * math.pi
#: Coarse to fine over the grasp instants: the self-motion walked every COARSE_STRIDE-th grid
#: instant, then between the coarse neighbours of the REFINED_MINIMA best minima over t (the
#: planner flies the optimum and two alternatives: `planner.ALTERNATIVES`).
COARSE_STRIDE, REFINED_MINIMA = 2, 3
#: r = 0: Newton starts for the discrete branches, and how close two solutions are the same one.
BRANCH_STARTS, SAME_BRANCH = 24, 1e-6


@dataclass(frozen=True)
class Objective:
    """A weighted sum of `OBJECTIVES` (a single name has weight 1)."""

    weights: tuple[tuple[str, float], ...]

    @classmethod
    def parse(cls, text: str) -> "Objective":
        """`impulse`, or `impulse=1,base-rate=100`: names from OBJECTIVES, each once, weights >= 0, not all
        zero (`config.plan_objective`, which checks a scenario's [plan] objective too)."""
        return cls(plan_objective(None, "--objective", text))

    @property
    def name(self) -> str:
        if len(self.weights) == 1 and self.weights[0][1] == 1.0:
            return self.weights[0][0]
        return ",".join(f"{n}={w:g}" for n, w in self.weights)

    def __call__(self, metrics: dict) -> float:
        return float(sum(w * metrics[n] for n, w in self.weights))


def metrics(hit, base_v: slice, planar: bool) -> dict:
    """The objectives' values of an impact (`OBJECTIVES`)."""
    return _metrics(hit.vms_velocity, hit.impulse, hit.energy_loss, base_v, planar)


def _metrics(vms_velocity, impulse, energy_loss: float, base_v: slice, planar: bool) -> dict:
    base = vms_velocity[base_v]
    omega = base[2:3] if planar else base[3:6]
    arm = vms_velocity[base_v.stop:]
    P = np.asarray(impulse)
    linear = P[:2] if planar else P[:3]
    moment = P[2:] if planar else P[3:]  # empty for a hinge (and pinv): no moment is transmitted
    # scalars by math, not numpy's reductions (the search's inner loop: the same numbers, a fifth of the time)
    return {"impulse": math.sqrt(float(linear @ linear + moment @ moment)),
            "base-rate": math.sqrt(float(omega @ omega)),
            "joint-rate": max(map(abs, arm.tolist()), default=0.0),
            "energy": float(energy_loss)}


def summary(hit, base_v: slice, planar: bool) -> dict:
    """The JSON's block of an impact: impulse (vector), base_angular_velocity_after, max_joint_rate_after, energy_loss."""
    m = metrics(hit, base_v, planar)
    base = hit.vms_velocity[base_v]
    return {"impulse": np.asarray(hit.impulse).tolist(), "impulse_norm": m["impulse"],
            "base_angular_velocity_after": (base[2:3] if planar else base[3:6]).tolist(),
            "base_rate_after": m["base-rate"], "max_joint_rate_after": m["joint-rate"],
            "energy_loss": m["energy"]}


def minimum_norm_step(J: np.ndarray, e: np.ndarray) -> np.ndarray:
    """J^+ e for a wide Jacobian: J^T (J J^T)^-1 e, one small solve, when J has full row rank
    (a third of `lstsq`'s SVD in the IK's inner loop; Newton's next step corrects the round-off
    the normal matrix adds), the SVD's minimum-norm solution when it has not."""
    try:
        return J.T @ lu_solve(J @ J.T, e)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(J, e, rcond=None)[0]


def minimum_norm_steps(J: list[np.ndarray], e: list[np.ndarray]) -> np.ndarray:
    """`minimum_norm_step` of each pair (J[i], e[i]), (L, n): one batched solve (one pair: the 2-D
    solve, less overhead); a batch with a rank-deficient J falls back to the pairs one by one."""
    if len(J) == 1:
        return minimum_norm_step(J[0], e[0])[None]
    A = np.array(J)
    At = A.transpose(0, 2, 1)
    try:  # the normal matrices by one batched product, solved one by one (numpy's batched solve's numbers)
        return (At @ np.array([lu_solve(G, x) for G, x in zip(A @ At, e)])[:, :, None])[:, :, 0]
    except np.linalg.LinAlgError:
        return np.array([minimum_norm_step(j, x) for j, x in zip(J, e)])


class GraspKinematics:
    """The VMS's end-effector against a grasp frame: errors, inverse kinematics, self-motion.

    q is the whole VMS configuration; only the arm's coordinates move (the base stays at its pose)."""

    def __init__(self, scenario, capture: str):
        self.vms = scenario.vms
        self.kin = scenario.kinematics
        self.rows = list(self.kin.constrained[capture])
        self.arm_q = slice(self.vms.base_q.stop, self.vms.nq)
        self.arm_v = slice(self.vms.base_v.stop, self.vms.nv)
        self.n_arm = self.vms.nv - self.vms.base_v.stop
        if self.vms.nq - self.vms.base_q.stop != self.n_arm:
            raise UserError("capture planning takes arms of one-degree-of-freedom joints (no continuous joints)")
        self.redundancy = self.n_arm - len(self.rows)
        if self.redundancy < 0:
            hint = "; try --capture hinge" if capture == "weld" else ""
            raise UserError(f"the arm has {self.n_arm} joints for the {capture}'s {len(self.rows)} constraints: with the "
                            f"base held it cannot hold the grasp frame at an instant of its choice{hint}")
        limits = self.vms.joint_limits()
        self.lower, self.upper, self.rate_limit = limits.lower, limits.upper, limits.velocity
        # the hot path's constants: the bounds with their 1e-12 slack, the joints without limits
        # (as floats: the comparisons of 7 numbers cost numpy's calls more than they do Python's)
        self._low, self._high = (self.lower - 1e-12).tolist(), (self.upper + 1e-12).tolist()
        self._free = ~(np.isfinite(self.lower) & np.isfinite(self.upper))
        self._all_rows = self.rows == list(range(6))  # a weld: every row, no copy by fancy indexing

    def error(self, q, target) -> np.ndarray:
        """The constrained rows of (p_target - p_ee, log(R_target R_ee^T)) (world axes)."""
        p, R = self.vms.frame_placement(self.vms.ee_frame, q)
        return self._error(p, R, target)

    def _error(self, p, R, target) -> np.ndarray:
        # one array from floats (the same differences; a concatenation costs more than them)
        (tx, ty, tz), (px, py, pz) = np.asarray(target[0], float).tolist(), p.tolist()
        e = np.array([tx - px, ty - py, tz - pz, *so3.log_floats(target[1] @ R.T)])
        return e if self._all_rows else e[self.rows]

    def jacobian(self, q) -> np.ndarray:
        return self.vms.frame_jacobian(self.vms.ee_frame, q, rows=self.rows)[:, self.arm_v]

    def error_and_jacobian(self, q, target) -> tuple[np.ndarray, np.ndarray]:
        """`error` and `jacobian` at q from one pass of the kinematics."""
        p, R, J = self.vms.frame_placement_and_jacobian(self.vms.ee_frame, q, rows=self.rows)
        return self._error(p, R, target), J[:, self.arm_v]

    def within_limits(self, q) -> bool:
        return all(lo <= x <= hi for lo, x, hi in zip(self._low, q[self.arm_q].tolist(), self._high))

    def solve(self, q, target, tolerance: float = IK_TOLERANCE) -> tuple[np.ndarray, float]:
        """Newton from q with minimum-norm steps J^+ e (the corrector: no motion along the null
        space to first order); (q, |error|) at the end, converged or not."""
        q, err, _ = self._solve(q, target, tolerance)
        return q, err

    def _solve(self, q, target, tolerance: float = IK_TOLERANCE) -> tuple[np.ndarray, float, np.ndarray]:
        """`solve`, and the arm Jacobian at its end (the walk's next null direction)."""
        Q, err, J = self._solve_many([q], [target], tolerance)
        return Q[0], err[0], J[0]

    def _solve_many(self, Q, targets, tolerance: float = IK_TOLERANCE) -> tuple[list, list, list]:
        """`_solve` from each of the configurations Q to its target, the Newton steps of all in one
        batch of small solves (numpy's per-call overhead, several times a 6 x 6 solve, once per
        iteration instead of once per configuration): the configurations, errors and arm Jacobians."""
        qs = [np.array(q, float) for q in Q]
        es, Js = [], []
        for q, target in zip(qs, targets):
            e, J = self.error_and_jacobian(q, target)
            es.append(e)
            Js.append(J)
        err = [math.sqrt(e @ e) for e in es]
        floor, since = list(err), [0] * len(qs)
        for _ in range(IK_ITERATIONS):
            live = [i for i, x in enumerate(err) if x > tolerance and since[i] < IK_STALL]
            if not live:
                break
            for i, dq in zip(live, minimum_norm_steps([Js[i] for i in live], [es[i] for i in live])):
                big = max(map(abs, dq.tolist()))  # floats: cheaper than numpy's reductions on 7 entries
                qs[i][self.arm_q] += dq * (IK_STEP / big) if big > IK_STEP else dq
                es[i], Js[i] = self.error_and_jacobian(qs[i], targets[i])
                err[i] = math.sqrt(es[i] @ es[i])
                floor[i], since[i] = (err[i], 0) if err[i] < 0.5 * floor[i] else (floor[i], since[i] + 1)
        return qs, err, Js

    def null_direction(self, q, previous=None, jacobian=None) -> np.ndarray:
        """A unit vector of the arm Jacobian's null space (the last right singular vector), turned
        to continue `previous` (or with its largest entry positive); `jacobian`: the arm Jacobian
        at q, when known."""
        J = self.jacobian(q) if jacobian is None else jacobian
        return self._null_directions([J], None if previous is None else [previous])[0]

    @staticmethod
    def _null_directions(J, previous=None) -> list[np.ndarray]:
        """`null_direction` of each arm Jacobian of J (a list or an (L, m, n) array), one batched
        SVD; `previous`: the directions to continue, one per Jacobian."""
        N = [np.linalg.svd(J[0])[2][-1]] if len(J) == 1 else np.linalg.svd(np.asarray(J))[2][:, -1]  # 2-D: less overhead
        refs = previous if previous is not None else [np.eye(len(n))[int(np.argmax(np.abs(n)))] for n in N]
        return [n if n @ ref >= 0 else -n for n, ref in zip(N, refs)]

    def walk(self, q, target, direction, arc: float, step: float = WALK_STEP):
        """Points of the self-motion curve from q: (s, q) every `step` of arc along `direction`
        up to `arc`, stopping at a joint limit, a failed corrector, or the loop's closing."""
        return self.walks([q], [target], [direction], arc, step)[0]

    def walks(self, starts, targets, directions, arc: float, step: float = WALK_STEP):
        """`walk` of several curves at once, their correctors batched (`_solve_many`): a list of
        (points, closed) per start."""
        L = len(starts)
        if not L:
            return []
        Q = [np.array(q, float) for q in starts]
        D = [np.asarray(d, float) for d in directions]
        s = [0.0] * L
        out: list[list[tuple[float, np.ndarray, np.ndarray]]] = [[] for _ in range(L)]
        closed = [False] * L
        live = list(range(L))
        while True:
            live = [i for i in live if s[i] < arc - 1e-12]
            if not live:
                break
            trial = [Q[i].copy() for i in live]
            for x, i in zip(trial, live):
                x[self.arm_q] += min(step, arc - s[i]) * D[i]
            trial, err, J = self._solve_many(trial, [targets[i] for i in live])
            ok = [k for k in range(len(live)) if err[k] <= 1e-10 and self.within_limits(trial[k])]
            turned = self._null_directions([J[k] for k in ok], [D[live[k]] for k in ok]) if ok else []
            for k, d in zip(ok, turned):
                i = live[k]
                s[i] += float(np.linalg.norm(trial[k][self.arm_q] - Q[i][self.arm_q]))
                D[i], Q[i] = d, trial[k]
                if s[i] > 3 * step and np.linalg.norm(self._turns(Q[i][self.arm_q] - starts[i][self.arm_q])) < step:
                    closed[i] = True  # back where it began (a joint without limits a whole turn on): a loop
                else:
                    out[i].append((s[i], Q[i].copy(), d.copy()))
            live = [live[k] for k in ok if not closed[live[k]]]
        return list(zip(out, closed))

    def _turns(self, dq) -> np.ndarray:
        """dq with whole turns taken off the joints that have no position limits."""
        if not self._free.any():
            return dq
        return np.where(self._free, np.angle(np.exp(1j * dq)), dq)

    def manifold(self, q, target, step: float = WALK_STEP, arc: float = WALK_ARC) -> list[tuple[float, np.ndarray, np.ndarray]]:
        """The self-motion manifold through q (on the pose): (s, q, null direction) sorted by s."""
        return self.manifolds([q], [target], step, arc)[0]

    def manifolds(self, starts, targets, step: float = WALK_STEP, arc: float = WALK_ARC):
        """`manifold` through each of several configurations on their targets, walked together."""
        starts = [np.asarray(q, float) for q in starts]
        if not starts:
            return []
        d = self._null_directions([self.jacobian(q) for q in starts])
        ahead = self.walks(starts, targets, d, arc, step)
        open_ = [i for i, (_, closed) in enumerate(ahead) if not closed]
        back = dict(zip(open_, self.walks([starts[i] for i in open_], [targets[i] for i in open_],
                                          [-d[i] for i in open_], arc, step)))
        manifolds = []
        for i, q in enumerate(starts):
            points = [(0.0, q.copy(), d[i])] + ahead[i][0]
            if i in back:
                points = [(-s, p, -n) for s, p, n in reversed(back[i][0])] + points
            manifolds.append(points)
        return manifolds

    def branches(self, q, target, seed: int = 0) -> list[np.ndarray]:
        """r = 0: the distinct solutions from q and BRANCH_STARTS starts spread over the limits."""
        rng = np.random.default_rng(seed)
        lo = np.where(np.isfinite(self.lower), self.lower, -math.pi)
        hi = np.where(np.isfinite(self.upper), self.upper, math.pi)
        starts = [q] + [np.concatenate([q[: self.arm_q.start], rng.uniform(lo, hi)]) for _ in range(BRANCH_STARTS)]
        found: list[np.ndarray] = []
        for start in starts:
            sol, err = self.solve(start, target)
            if err > 1e-10 or not self.within_limits(sol):
                continue
            arm = sol[self.arm_q]
            wrapped = np.where(np.isfinite(self.lower), arm, np.angle(np.exp(1j * arm)))  # no limit: one turn
            sol[self.arm_q] = wrapped
            if all(np.linalg.norm(wrapped - f[self.arm_q]) > SAME_BRANCH for f in found):
                found.append(sol)
        return found


def candidate_impact(scenario, q_vms, psi, twist, capture: str, restitution: float, v_vms=None):
    """vmscap's impact map at the VMS configuration q_vms (velocity v_vms, default at rest) and the
    satellite at configuration psi with world-axis twist `twist`."""
    sat = scenario.satellite
    v = np.zeros(scenario.vms.nv) if v_vms is None else np.asarray(v_vms, float)
    q = np.concatenate([q_vms, psi])
    return impact(scenario.system, q, np.concatenate([v, sat.local_velocity(psi, twist)]), capture, restitution)


def candidate_metrics(scenario, q_vms, psi, twist, capture: str, restitution: float, before=None) -> dict:
    """`metrics` of `candidate_impact` (the VMS at rest) by the same map, `impact.constrained_map`,
    without the rest of an ImpactResult (momenta, the singularity check): the search's inner loop.
    `before`: `at_rest(scenario, psi, twist)`, when known (an instant's candidates share it)."""
    system = scenario.system
    v, energy = at_rest(scenario, psi, twist) if before is None else before
    q = np.concatenate([q_vms, psi])
    v_after, impulse = constrained_map(system, q, v, capture, restitution)
    loss = energy - system.kinetic_energy(q, v_after)
    # Pinocchio's v, not the world-axis twist: the metrics take the base's angular speed (a norm,
    # the same in body and world axes) and the joint rates (the same in both)
    return _metrics(system.split(v_after)[0], impulse, loss, scenario.vms.base_v, scenario.kinematics.planar)


def at_rest(scenario, psi, twist) -> tuple[np.ndarray, float]:
    """The combined velocity with the VMS at rest and the satellite at (psi, twist), and its kinetic
    energy: the satellite's, whatever the arm's configuration (the VMS's bodies are still: their
    terms of Pinocchio's sum are exact zeros), so one per instant."""
    v = np.concatenate([np.zeros(scenario.vms.nv), scenario.satellite.local_velocity(psi, twist)])
    return v, scenario.system.kinetic_energy(np.concatenate([scenario.p0, psi]), v)


@dataclass(frozen=True, eq=False)
class Landscape:
    """The objective sampled: `times` (n,), the grid's instants searched, with
    `best_over_self_motion` (n,) (inf where no feasible grasp), and at the planned instant
    `self_motion` (m,) (the parameter: arc length, rad, or the branch index) with
    `objective_over_self_motion` (m,)."""

    times: np.ndarray
    best_over_self_motion: np.ndarray
    self_motion: np.ndarray
    objective_over_self_motion: np.ndarray
    parameter: str

    def __post_init__(self):
        frozen_arrays(self)

    def to_dict(self) -> dict:
        fin = lambda x: [float(v) if np.isfinite(v) else None for v in x]  # noqa: E731
        return {"times": self.times.tolist(), "best_over_self_motion": fin(self.best_over_self_motion),
                "self_motion_parameter": self.parameter, "self_motion": self.self_motion.tolist(),
                "objective_over_self_motion": fin(self.objective_over_self_motion)}


@dataclass(frozen=True, eq=False)
class Grasp:
    """One candidate: grasp instant `t` (s), VMS configuration `vms_position` (the base at its
    pose before the approach), self-motion parameter `self_motion`, the satellite's predicted
    configuration and world-axis twist there, the objective's value and the impact's `metrics`."""

    t: float
    vms_position: np.ndarray
    self_motion: float
    satellite_position: np.ndarray
    satellite_twist: np.ndarray
    objective: float
    metrics: dict

    def __post_init__(self):
        frozen_arrays(self)


class GraspSearch:
    """Candidates along a predicted tumble: the grasp frame at t, the configurations holding it,
    their impacts and the objective (see the module's docstring)."""

    def __init__(self, scenario, state, objective: Objective, capture: str, restitution: float = 0.0,
                 self_motion: bool | None = None):
        from .tumble import propagate

        self.scenario, self.state, self.objective = scenario, state, objective
        self.capture, self.restitution = capture, restitution
        self.ik = GraspKinematics(scenario, capture)
        if self_motion and self.ik.redundancy < 1:
            raise UserError(f"--self-motion: the arm has {self.ik.n_arm} joints for the {capture}'s "
                            f"{len(self.ik.rows)} constraints: no redundancy, no self-motion (its branches are searched)")
        self.self_motion = self.ik.redundancy >= 1 if self_motion is None else self_motion
        self._propagate = propagate
        self.start = np.asarray(scenario.p0, float)
        self._start_arm, self._rate_limit = self.start[self.ik.arm_q].tolist(), np.asarray(self.ik.rate_limit, float).tolist()
        self._sat = scenario.satellite
        self._rest: tuple = (None, None)  # the last instant's `at_rest`, keyed by its (psi, twist)

    # --- the target at t ---

    def target_at(self, tumble, i: int):
        """(psi, twist, grasp frame (position, rotation)) of sample i of a predicted tumble."""
        psi = tumble.pose(i, self.scenario.kinematics)
        twist = tumble.twist(i, self.scenario.kinematics)
        return psi, twist, self._sat.frame_placement(self._sat.contact_frame, psi)

    def target_at_time(self, tumble, t: float):
        """The same at any t in the tumble's span: a short propagation from the sample before t."""
        j = max(0, int(np.searchsorted(tumble.t, t, side="right")) - 1)
        one = self._propagate(tumble.state_at(j), [t])
        return self.target_at(one, 0)

    # --- one candidate ---

    def reachable_in_time(self, q, t: float) -> bool:
        """A rest-to-rest quintic from the start to q in t seconds peaks at 15/8 |dq| / t: within
        the joints' rate limits (the approach checks the real motion)."""
        if not t > 0:
            return False
        arm = self.ik.arm_q  # floats, as `GraspKinematics.within_limits`: the search's inner loop
        return all(15.0 / 8.0 * abs(x - x0) <= limit * t
                   for x, x0, limit in zip(q[arm].tolist(), self._start_arm, self._rate_limit))

    def evaluate(self, t, q, s, psi, twist) -> Grasp | None:
        if not (self.ik.within_limits(q) and self.reachable_in_time(q, t)):
            return None
        key = (psi.tobytes(), twist.tobytes())
        if self._rest[0] != key:  # a new instant
            self._rest = (key, at_rest(self.scenario, psi, twist))
        m = candidate_metrics(self.scenario, q, psi, twist, self.capture, self.restitution, self._rest[1])
        return Grasp(float(t), q, float(s), psi, twist, self.objective(m), m)

    def solve_at(self, q_seed, target, seeds=()) -> tuple[float, np.ndarray | None]:
        """The IK's smallest miss (m or rad) at a grasp frame from q_seed, then `seeds`, and the
        solution (None when none reaches 1e-10)."""
        best_miss, solution = math.inf, None
        for seed in (q_seed, *seeds):
            q, miss = self.ik.solve(seed, target)
            if miss < best_miss:
                best_miss, solution = miss, q
            if miss <= 1e-10:
                break
        return (best_miss, solution) if best_miss <= 1e-10 else (best_miss, None)

    def along(self, solution, target) -> list[tuple[float, np.ndarray]]:
        """(parameter, q) through an IK solution: the self-motion's points, the branches (r = 0),
        or the solution alone."""
        return self.along_many([solution], [target])[0]

    def along_many(self, solutions, targets) -> list[list[tuple[float, np.ndarray]]]:
        """`along` through several instants' solutions (the self-motions walked together)."""
        if self.ik.redundancy == 0:
            return [[(float(k), q) for k, q in enumerate(self.ik.branches(x, target))]
                    for x, target in zip(solutions, targets)]
        if self.self_motion:
            return [[(s, q) for s, q, _ in points] for points in self.ik.manifolds(solutions, targets)]
        return [[(0.0, x)] for x in solutions]

    def candidates(self, t, solution, psi, twist, target) -> list[Grasp]:
        """The feasible candidates at t through the IK's solution there."""
        return self._feasible(t, self.along(solution, target), psi, twist)

    def _feasible(self, t, along, psi, twist) -> list[Grasp]:
        return [g for s, q in along if (g := self.evaluate(t, q, s, psi, twist)) is not None]

    # --- the search ---

    def run(self, window: tuple[float, float], samples: int | None = None, panel: bool = True):
        """Grid over the window's instants x the self-motion, coarse to fine, then a local
        refinement of the best. Returns (best Grasp, Landscape over the instants searched, nearest
        miss (m/rad) over the window, candidates per grid instant ([] where none or not searched)).

        The IK is solved at every instant, each seeded by the previous instant's solution (the
        grasp frame moves continuously: a continuation), so a row's self-motion starts where the
        full grid's would; the self-motion, the costly part, is walked every COARSE_STRIDE-th
        instant, then at the instants between the coarse neighbours of its REFINED_MINIMA best
        local minima over t (the landscape is smooth between samples): the fine grid's rows where
        its minima can be. `panel`: the landscape's self-motion panel at the best (the planner,
        which may plan another instant, draws it once at the one it plans)."""
        t0, t1 = window
        n = samples or int(min(61, max(11, math.ceil(t1 - t0) + 1)))
        times = np.linspace(t0, t1, n)
        tumble = self._propagate(self.state, times)
        targets = [self.target_at(tumble, i) for i in range(n)]
        misses, solutions = self._continuation(targets)
        grid: list[list[Grasp]] = [[] for _ in range(n)]
        best_t = np.full(n, math.inf)
        searched: set[int] = set()

        def search(rows):
            searched.update(rows)
            rows = [i for i in rows if solutions[i] is not None]
            walked = self.along_many([solutions[i] for i in rows], [targets[i][2] for i in rows])
            for i, along in zip(rows, walked):
                grid[i] = self._feasible(times[i], along, *targets[i][:2])
                best_t[i] = min((g.objective for g in grid[i]), default=math.inf)

        coarse = sorted(set(range(0, n, COARSE_STRIDE)) | {n - 1})
        search(coarse)
        search(_between_minima(coarse, best_t, REFINED_MINIMA))
        rows = sorted(searched)
        over_t = Landscape(times[rows], best_t[rows], np.zeros(0), np.zeros(0), self.parameter)  # no panel
        flat = [g for row in grid for g in row]
        nearest = min(misses)
        if not flat:
            return None, over_t, nearest, grid
        first = min(flat, key=lambda g: g.objective)
        best = self.refine(first, tumble, window, times[1] - times[0] if n > 1 else 0.0)
        return best, self.landscape(tumble, best, over_t.times, over_t.best_over_self_motion) if panel else over_t, nearest, grid

    def _continuation(self, targets) -> tuple[list[float], list[np.ndarray | None]]:
        """The IK at each instant's grasp frame from the last solution found (the start first), the
        start as a fallback: each instant's miss and solution (None: not reached)."""
        misses: list[float] = []
        solutions: list[np.ndarray | None] = []
        seed = self.start
        for _, _, target in targets:
            miss, solution = self.solve_at(seed, target, seeds=(self.start,))
            misses.append(miss)
            solutions.append(solution)
            if solution is not None:
                seed = solution
        return misses, solutions

    def landscape(self, tumble, best: Grasp, times, best_t) -> Landscape:
        """The landscape: `best_t` over the grid's instants, and the objective along the self-motion
        (or over the branches) at the grasp `best`, from its configuration."""
        psi, twist, target = self.target_at_time(tumble, best.t)
        along = self.along(best.vms_position, target)
        values = []
        for s, q in along:
            g = self.evaluate(best.t, q, s, psi, twist)
            values.append(math.inf if g is None else g.objective)
        return Landscape(np.asarray(times), np.asarray(best_t), np.array([s for s, _ in along]), np.array(values),
                         self.parameter)

    @property
    def parameter(self) -> str:
        if self.ik.redundancy == 0:
            return "branch"
        return "arc length (rad)" if self.self_motion else "none"

    def chart(self, tumble, anchor: Grasp, direction, t: float, s: float):
        """The candidate at (t, s) near an anchor: the IK at t from the anchor's configuration (a
        minimum-norm step: no self-motion to first order), then s of arc along the self-motion."""
        psi, twist, target = self.target_at_time(tumble, t)
        q, miss = self.ik.solve(anchor.vms_position, target)
        if miss > 1e-10:
            return None
        if s != 0.0 and direction is not None:
            d = self.ik.null_direction(q, direction) * (1.0 if s > 0 else -1.0)
            path, _ = self.ik.walk(q, target, d, abs(s), step=min(WALK_STEP, abs(s)))
            if not path:
                return None
            q = path[-1][1]
        return self.evaluate(t, q, anchor.self_motion + s, psi, twist)

    def refine(self, coarse: Grasp, tumble, window, dt: float) -> Grasp:
        """Nelder-Mead on (t, s) around the grid's best (t alone without self-motion); never worse
        than the grid's best."""
        from scipy.optimize import minimize

        if dt <= 0:
            return coarse
        direction = self.ik.null_direction(coarse.vms_position) if (self.self_motion and self.ik.redundancy >= 1) else None
        cache: dict = {}

        def at(x):
            t, s = float(x[0]), float(x[1]) if direction is not None else 0.0
            if not window[0] <= t <= window[1]:
                return None
            key = (round(t, 12), round(s, 12))
            if key not in cache:
                cache[key] = self.chart(tumble, coarse, direction, t, s)
            return cache[key]

        def f(x):
            g = at(x)
            return math.inf if g is None else g.objective

        if direction is not None:
            simplex = [[coarse.t, 0.0], [coarse.t + 0.5 * dt, 0.0], [coarse.t, 0.5 * WALK_STEP]]
        else:
            simplex = [[coarse.t], [coarse.t + 0.5 * dt]]
        res = minimize(f, simplex[0], method="Nelder-Mead",
                       options={"initial_simplex": simplex, "xatol": 1e-5, "fatol": 1e-12 + 1e-9 * abs(coarse.objective),
                                "maxfev": 200})
        g = at(res.x)
        return g if g is not None and g.objective <= coarse.objective else coarse


def _between_minima(coarse: list[int], values: np.ndarray, count: int) -> list[int]:
    """The fine grid's indices strictly between the coarse neighbours of the `count` best local
    minima of `values` over the coarse indices (a minimum at an end: on its one side), not coarse."""
    finite = [k for k, i in enumerate(coarse) if np.isfinite(values[i])]
    minima = [k for k in finite
              if all(not values[coarse[j]] < values[coarse[k]] for j in (k - 1, k + 1) if 0 <= j < len(coarse))]
    minima.sort(key=lambda k: values[coarse[k]])
    out: set[int] = set()
    for k in minima[:count]:
        lo, hi = coarse[max(k - 1, 0)], coarse[min(k + 1, len(coarse) - 1)]
        out.update(range(lo + 1, hi))
    return sorted(out - set(coarse))
