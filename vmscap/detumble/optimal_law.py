"""`law = "optimal"`: crocoddyl's minimum-time plan (`vmscap.detumble.optimal.plan_min_time`), then
re-simulated in vmscap's integrator: each node's control held over the node plus the solver's
feedback, u = u_k - K_k (x (-) x_k) (crocoddyl's convention: the state's difference on its manifold,
Pinocchio's `difference` for q), clipped to the actuators' box. The gap between plan and
re-simulation is reported in units of the state's scale."""

from __future__ import annotations

import time

import numpy as np

from ..errors import NotConverged, UserError
from .run import run_law


class _Replayed:
    """The plan's controls with its feedback, held per node (a sampled law)."""

    sampled = True
    name = "optimal"

    def __init__(self, stack, plan, lower, upper):
        self.stack, self.plan, self.lower, self.upper = stack, plan, lower, upper
        self.times = np.asarray(plan.times, float)
        self.solve_s = float(plan.solve_s)

    def __call__(self, t: float, q, v) -> np.ndarray:
        k = min(int(np.searchsorted(self.times, t + 1e-12, side="right")) - 1, len(self.plan.us) - 1)
        xk = np.asarray(self.plan.xs[k], float)
        dx = np.concatenate([self.stack.difference(xk[: self.stack.nq], q), v - xk[self.stack.nq:]])
        u = np.asarray(self.plan.us[k], float) - np.asarray(self.plan.K[k], float) @ dx
        return np.clip(u, self.lower, self.upper)


def run_optimal(sc, stack, capture, q0, v0, bounds, spec, target, target_v, tolerance, horizon, started, estimate,
                bound):
    try:
        from .optimal import plan_min_time
    except ImportError:
        raise UserError("--law optimal: crocoddyl's minimum-time law (vmscap.detumble.optimal) is not available in "
                        "this build; use --law qp, aghili or hold") from None
    from .result import build_result
    from .run import Samples

    lower, upper = stack.force_box(bounds.joint_torque)
    try:
        plan = plan_min_time(stack.pinocchio_model, q0, v0, lower, upper, target=target, arm_v=stack.arm_v,
                             tolerance=tolerance, horizon_cap=horizon, node_dt=0.05, grasp_frame=stack.satellite_frame,
                             grasp_inertia=stack.satellite_body, grasp_moment_limit=bounds.grasp_moment,
                             grasp_force_limit=bounds.grasp_force, coupled=stack.hinge_v)
    except Exception as error:
        if type(error) is not Exception:  # crocoddyl's C++ errors reach Python as bare Exceptions
            raise
        reason = str(error).strip().splitlines()[-1]
        raise NotConverged(f"law optimal: the minimum-time solver failed ({reason}: crocoddyl's DDP)") from None
    if not plan.converged:
        raise NotConverged(f"law optimal: the minimum-time solver did not converge after {plan.iterations} iterations "
                           f"(best plan's residual {plan.residual:.3g})")
    times = np.asarray(plan.times, float)
    law = _Replayed(stack, plan, lower, upper)
    dt = float(times[1] - times[0])
    sim = sc.spec.simulation
    samples = run_law(stack, law, q0, v0, dt, float(times[-1]), lambda q, v: False, np.inf, sim.rtol, sim.atol,
                      thrusters=spec.kind == "thrusters")
    rates = np.abs(samples.V[:, target_v]).max(axis=1)
    inside = rates <= tolerance
    reached = None
    if inside[-1]:
        first = len(inside) - int(np.argmin(inside[::-1])) if not inside.all() else 0
        reached = float(samples.t[first])
    xs = np.asarray(plan.xs, float)[: len(samples.t)]
    scale = max(1.0, float(np.abs(xs).max()))
    gap = float(max(np.abs(np.concatenate([stack.difference(x[: stack.nq], q), v - x[stack.nq:]])).max()
                    for x, q, v in zip(xs, samples.Q, samples.V)) / scale)
    samples = Samples(samples.t, samples.Q, samples.V, samples.U, samples.thrust, reached, samples.wall_s)
    return build_result(sc, stack, capture, "optimal", spec, target, tolerance, reached, bound, estimate, samples, bounds,
                        target_v, law.solve_s, time.perf_counter() - started, gap=gap)
