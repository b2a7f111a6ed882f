"""`law = "optimal"`: crocoddyl's minimum-time plan (`vmscap.detumble.optimal.plan_min_time`), then
re-simulated in vmscap's integrator: each node's control held over the node plus the solver's
feedback, u = u_k - K_k (x (-) x_k) (crocoddyl's convention: the state's difference on its manifold,
Pinocchio's `difference` for q), clipped to the actuators' box. The gap between plan and
re-simulation is reported in units of the state's scale.

The plan is made on the law's model of the stack, which holds a guessed satellite mass when one is
given (the identified one, chapter 5); the plant keeps the true one. A minimum-time plan saturates
the box, so its feedback has no authority left to absorb a wrong mass: the plant then ends the
horizon short of rest, and the `qp` law, on the same model and limits and at its own control step,
finishes the job from there (`plan_horizon` says where the plan ended; a time to rest past it is
the qp law's share).
"""

from __future__ import annotations

import time

import numpy as np

from ..errors import NotConverged, UserError
from .laws import QPLaw
from .run import rates_within, run_law, then

#: the plan-re-simulation gap a plan owes (of the state's scale; issue #21)
GAP_LIMIT = 1e-4


class _Replayed:
    """The plan's controls with its feedback, held per node (a sampled law)."""

    sampled = True
    name = "optimal"

    def __init__(self, stack, plan, lower, upper):
        self.stack, self.plan, self.lower, self.upper = stack, plan, lower, upper
        self.times = np.asarray(plan.times, float)
        self.solve_s = float(plan.solve_s)

    def __call__(self, t: float, q, v) -> np.ndarray:
        if t >= self.times[-1] - 1e-9:
            # past the plan there is nothing to hold (its last node's feedback, about a state one node
            # back, would push the rigidised stack for no reason): the actuators rest
            return np.zeros_like(np.asarray(self.plan.us[-1], float))
        k = min(int(np.searchsorted(self.times, t + 1e-12, side="right")) - 1, len(self.plan.us) - 1)
        xk = np.asarray(self.plan.xs[k], float)
        dx = np.concatenate([self.stack.difference(xk[: self.stack.nq], q), v - xk[self.stack.nq:]])
        u = np.asarray(self.plan.us[k], float) - np.asarray(self.plan.K[k], float) @ dx
        return np.clip(u, self.lower, self.upper)


def qp_seed(model, bounds, control_step: float, target_v, tolerance: float, q0, v0, horizon: float, rtol: float,
            atol: float):
    """The qp law's run on the law's model up to the first sample within `tolerance`, as the minimum-time
    search's seed (`optimal.Seed`): a control that reaches the target in that time, so the minimum is no
    longer. None when the qp law does not reach it within `horizon`. With wheels bringing the stack to rest
    the search needs it: the base's rotation has no actuator of its own, only the wheels' torques and the
    arm's reaction stop it, and from the joint-momentum estimate (2.9 s on the space robot at +-5 N m, wheels
    2 N m, against qp's 18.0 s) BoxFDDP's solves from rest stalled at 4e-3 to 1e-2 rad/s on every horizon
    up to 60 s."""
    from .optimal import Seed

    run = run_law(model, QPLaw(model, bounds, control_step, target_v, "qp"), q0, v0, control_step, horizon,
                  rates_within(target_v, tolerance), 1e-9, rtol, atol)
    if run.reached is None:
        return None
    k = int(np.argmin(np.abs(run.t - run.reached)))
    return Seed(run.t[: k + 1], np.hstack([run.Q, run.V])[: k + 1], run.U[:k])


def run_optimal(sc, stack, model, capture, q0, v0, bounds, spec, target, target_v, tolerance, horizon, started,
                estimate, bound, control_step: float, settle: float):
    """Plan on `model` (the law's stack), re-simulate on `stack` (the plant) until the target rates have
    stayed within `tolerance` for `settle` s, or `horizon` (the qp law at `control_step` finishing, if
    the plan ends short). The caller's control step and settling time are passed in, not imported from
    `core`, which imports this module (no cycle)."""
    try:
        from .optimal import OptimalControlError, plan_min_time, resimulation_gap
    except ImportError:
        raise UserError("--law optimal: crocoddyl's minimum-time law (vmscap.detumble.optimal) is not available in "
                        "this build; use --law qp, aghili or hold") from None
    from .result import build_result

    lower, upper = stack.force_box(bounds.joint_torque)
    sim = sc.spec.simulation
    thrusters = spec.kind == "thrusters"
    seed, seed_s = None, 0.0
    if spec.kind == "wheels" and target == "rest":
        seed_started = time.perf_counter()
        seed = qp_seed(model, bounds, control_step, target_v, tolerance, q0, v0, horizon, sim.rtol, sim.atol)
        seed_s = time.perf_counter() - seed_started
    try:
        plan = plan_min_time(model.pinocchio_model, q0, v0, lower, upper, target=target, arm_v=stack.arm_v,
                             target_v=target_v, tolerance=tolerance, horizon_cap=horizon, node_dt=0.05,
                             grasp_frame=model.satellite_frame, grasp_inertia=model.satellite_body,
                             grasp_moment_limit=bounds.grasp_moment, grasp_force_limit=bounds.grasp_force,
                             coupled=stack.hinge_v, resimulate_plan=False, seed=seed)
    except Exception as error:
        if isinstance(error, OptimalControlError) and stack.hinge_v.size > 1:
            # not physics: a 6 s plan of the space robot's ball hinge at +-5 N m exists (found on 0.01 s nodes
            # under a running cost of 1/100, re-simulated within 5.4e-5), but a search over horizons on such
            # nodes ran past 20 min; on 0.05 s nodes the lighter cost's plans reached the target only by
            # whipping the wrist and the hinge at 5-14 rad/s between the nodes (re-simulation gap 0.35-8.7)
            raise OptimalControlError(
                f"{error.reason}: a ball hinge passes no moment, so the arm turns the satellite only through the "
                "lever of the hinge's force (about the two axes across it at any instant, the third through the "
                "gyroscopic coupling), a swing of seconds that the search's 0.05 s nodes do not resolve; use --law qp "
                "(the arm stopped, the satellite swinging on) or capture = \"weld\"", error.residual, error.horizon) from None
        if type(error) is not Exception:  # crocoddyl's C++ errors reach Python as bare Exceptions
            raise
        reason = str(error).strip().splitlines()[-1]
        raise NotConverged(f"law optimal: the minimum-time solver failed ({reason}: crocoddyl's DDP)") from None
    if not plan.converged:
        raise NotConverged(f"law optimal: the minimum-time solver did not converge after {plan.iterations} iterations "
                           f"(best plan's residual {plan.residual:.3g})")
    times = np.asarray(plan.times, float)
    law = _Replayed(model, plan, lower, upper)
    law.solve_s += seed_s
    within = rates_within(target_v, tolerance)

    # over the whole plan (no settling stops it early): reached is when the target rates last came within
    samples = run_law(stack, law, q0, v0, float(times[1] - times[0]), float(times[-1]), within, np.inf, sim.rtol,
                      sim.atol, thrusters=thrusters)
    n = min(len(plan.xs), len(samples.t))
    gap = resimulation_gap(stack.difference, stack.nq, np.asarray(plan.xs, float)[:n],
                           np.hstack([samples.Q[:n], samples.V[:n]]))
    reached = samples.reached
    if reached is None:  # the plant is not the plan's model (a guessed mass): the qp law finishes from the plan's end
        qp = QPLaw(model, bounds, control_step, target_v, "qp")
        tail = run_law(stack, qp, samples.Q[-1], samples.V[-1], control_step, horizon - float(times[-1]), within,
                       settle, sim.rtol, sim.atol, thrusters=thrusters)
        law.solve_s += qp.solve_s
        samples = then(samples, tail)
        if samples.reached is None:
            # with the plan's model the plant itself, a replay off the plan is the plan's fault, not a mass's
            why = (f"; the plan does not hold in vmscap's integrator (gap {gap:.3g} of the state's scale, the plan's "
                   "RK4 nodes are too coarse for its motion)" if model is stack and gap > GAP_LIMIT else "")
            raise NotConverged(f"law optimal: the plant did not come within tolerance {tolerance:g} in the horizon "
                               f"{horizon:g} s (the plan of {times[-1]:.4g} s, then the qp law): residual max |rate| "
                               f"= {np.abs(samples.V[-1, target_v]).max():.3g}{why}")
        reached = samples.reached
    if spec.kind == "wheels":
        # the plan boxes the wheels' torques, not their momentum: a plan they cannot hold is no plan
        peak = np.max([np.abs(stack.wheel_momentum(q, v)) for q, v in zip(samples.Q, samples.V)], axis=0)
        cap = np.asarray(spec.wheel_capacity, float)
        if np.any(peak > cap * (1 + 1e-2)):
            raise NotConverged(f"law optimal: the plan needs {float(np.max(peak)):.4g} N m s of wheel momentum, more than "
                               f"base.wheel_capacity {float(np.max(cap)):.4g} N m s allows; use --law qp (it keeps the "
                               "capacity)")
    return build_result(sc, stack, capture, "optimal", spec, target, tolerance, reached, bound, estimate,
                        samples, bounds, target_v, law.solve_s, time.perf_counter() - started, gap=gap,
                        plan_horizon=float(times[-1]))
