"""`plan_capture`: predict, search, approach, simulate; the `CapturePlan` it returns.

The scenario states the case at t = 0 (its own capture instant: the arm in its configuration, the
satellite touching the end-effector); the plan chooses a later instant in the window and a
configuration, flies the arm there (the base reacting), and compares. Times are seconds from the
scenario's t = 0. The target's prediction is the scenario's satellite propagated torque-free
(exact), or an estimate from pose measurements; the impact map always uses the scenario's
satellite model (poses show its inertia only up to scale, not its mass).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field, replace
from typing import Any, NamedTuple

import numpy as np

from ..config.spec import plan_window
from ..errors import NoFeasibleCapture, UserError
from ..impact import ImpactResult, impact
from ..results import frozen_arrays
from .approach import Approach, check_limits, fly, plan_approach, pose_miss
from .estimate import TargetEstimate, estimate
from .grasp import Grasp, GraspSearch, Landscape, Objective, candidate_impact, metrics, summary
from .inputs import check_plan_options
from .measure import PoseMeasurements
from .tumble import TargetState, propagate


class StateAt(NamedTuple):
    """The combined model's configuration and velocity (Pinocchio's) at an instant."""

    q: np.ndarray
    v: np.ndarray


class Samples(NamedTuple):
    """The combined model's configurations q (N, nq) at times t (N,)."""

    t: np.ndarray
    q: np.ndarray


#: The prediction is valid while the grasp point's 3-sigma position error stays below this (m).
VALIDITY = 0.01
#: Other grid instants whose approach is flown too.
ALTERNATIVES = 2
#: Rounds of re-planning the self-motion at the base pose the approach reached.
REPLAN_ROUNDS = 3


@dataclass(frozen=True, eq=False)
class CapturePlan:
    """A planned capture: the grasp instant `grasp_time` (s from the scenario's t = 0), the VMS
    configuration there `vms_position` (after the approach: the base where its reaction took it),
    the arm's `approach`, the impact the plan `predicted`, the one vmscap's simulation of approach
    and target gave (`simulated`, None when not simulated), the scenario's own capture (`shipped`),
    the objective's `landscape`, the target `estimate` (None: the scenario's state, exact)."""

    objective: str
    capture: str
    restitution: float
    grasp_time: float
    vms_position: np.ndarray
    self_motion: float
    approach: Approach
    predicted: ImpactResult
    simulated: ImpactResult | None
    shipped: ImpactResult
    landscape: Landscape
    grid_best: Grasp
    estimate: TargetEstimate | None
    solve_s: float
    reached: tuple[float, float] | None
    simulated_state: StateAt | None = None
    approach_motion: Samples | None = None
    _scenario: Any = field(default=None, repr=False)

    def __post_init__(self):
        frozen_arrays(self)

    @property
    def arm_position(self) -> np.ndarray:
        return self.vms_position[self._scenario.vms.base_q.stop:]

    def _summary(self, hit: ImpactResult) -> dict:
        sc = self._scenario
        return summary(hit, sc.vms.base_v, sc.kinematics.planar)

    def scenario(self):
        """The Scenario at the planned instant: the VMS and the satellite as the simulation (or, not
        simulated, the prediction) has them just before the impact: for `simulate` and `detumble`."""
        sc = self._scenario
        if self.simulated_state is not None:
            q, v = self.simulated_state
        else:
            q = np.concatenate([self.predicted.vms_position, self.predicted.satellite_position])
            v = self.predicted.velocity_before
        return sc.at_state(q, v, tolerance=1e-3)

    def to_dict(self) -> dict:
        out = {
            "objective": self.objective, "capture": self.capture, "restitution": self.restitution,
            "grasp_time": self.grasp_time, "arm_position": self.arm_position.tolist(),
            "vms_position": self.vms_position.tolist(), "self_motion": self.self_motion,
            "predicted": self._summary(self.predicted),
            "simulated": None if self.simulated is None else self._summary(self.simulated),
            "shipped": self._summary(self.shipped),
            "landscape": self.landscape.to_dict(), "approach": self.approach.to_dict(),
            "solve_s": self.solve_s,
        }
        if self.simulated is not None:
            p, s = np.asarray(self.predicted.impulse), np.asarray(self.simulated.impulse)
            out["impulse_prediction_error"] = float(np.linalg.norm(s - p) / max(float(np.linalg.norm(s)), 1e-300))
        if self.reached is not None:
            out["reached"] = {"position_miss": self.reached[0], "rotation_miss": self.reached[1]}
        out["estimate"] = None if self.estimate is None else self.estimate.to_dict()
        if self.estimate is not None:
            # how well the grasp point is known along the window: the fit's covariance propagated
            sat = self._scenario.satellite
            grapple = sat.frame_placement(sat.contact_frame, _identity(self._scenario))[0]
            times = self.landscape.times
            cov = self.estimate.point_covariance(grapple, times)
            out["estimate"]["grasp_point_std"] = {"times": times.tolist(),
                                                  "std": np.sqrt(np.trace(cov, axis1=1, axis2=2)).tolist()}
        return out

    def plot(self, path=None):
        """The landscape: the objective's best over the self-motion against the grasp instant, and
        along the self-motion at the planned instant. Returns the matplotlib Figure."""
        from ..figures import plot_landscape

        return plot_landscape(self, path)

    def replay(self, path, duration: float = 10.0):
        """Approach, impact and post-capture motion in one browser animation (meshcat)."""
        from ..replay import Motion, write_html

        sc = self._scenario
        traj = self.scenario().simulate(duration=duration, control=False)
        post = np.hstack([traj.vms_position, traj.satellite_position])
        t_a, q_a = self.approach_motion if self.approach_motion is not None else (np.zeros(0), np.zeros((0, post.shape[1])))
        motion = Motion(np.concatenate([t_a, self.grasp_time + traj.t[1:]]), np.vstack([q_a, post[1:]]),
                        sc.kinematics.planar)
        return write_html(motion, sc.system, path, "vmscap capture plan")


@dataclass(frozen=True, eq=False)
class _Flight:
    """One grasp the planner flies to: its target at the instant, the best approach so far and its
    objective (the predicted impact's)."""

    grasp: Grasp
    psi: np.ndarray
    twist: np.ndarray
    frame: tuple
    frame_twist: np.ndarray
    approach: Approach
    cost: float = math.inf


def _replan_at_reacted_base(scenario, search: GraspSearch, flights: list[_Flight], capture: str,
                            soft: bool) -> list[_Flight]:
    """The grid held the base at its start pose; the approach moved it (its reaction), so the arm
    ended elsewhere on the self-motion than planned. Walk the self-motion again with the base where
    the approach left it, take the best point, fly there; keep the approach whose predicted impact
    is best (REPLAN_ROUNDS rounds: the base's end pose depends on the path, a fixed point). The
    flights' rounds go together: their self-motions walked in one batch (`GraspKinematics.manifolds`)."""
    def cost(f: _Flight, a: Approach) -> float:
        hit = candidate_impact(scenario, a.q[-1], f.psi, f.twist, capture, search.restitution, v_vms=a.v[-1])
        return search.objective(metrics(hit, scenario.vms.base_v, scenario.kinematics.planar))

    flights = [replace(f, cost=cost(f, f.approach)) for f in flights]
    if soft or not search.self_motion or search.ik.redundancy < 1:
        return flights
    live = list(range(len(flights)))
    for _ in range(REPLAN_ROUNDS):
        walked = search.ik.manifolds([flights[i].approach.q[-1] for i in live], [flights[i].frame for i in live])
        still = []
        for i, points in zip(live, walked):
            f = flights[i]
            scored = [(g.objective, g) for _, q, _ in points
                      if (g := search.evaluate(f.grasp.t, q, 0.0, f.psi, f.twist)) is not None]
            if not scored:
                continue
            _, g = min(scored, key=lambda x: x[0])
            if np.array_equal(g.vms_position, f.approach.q[-1]):
                continue  # the best point is where the approach ends (s = 0): flying there again repeats it
            start_base = np.asarray(scenario.p0)[scenario.vms.base_q]
            grasp_q = np.concatenate([start_base, g.vms_position[scenario.vms.base_q.stop:]])
            trial = plan_approach(scenario, grasp_q, f.grasp.t, lambda: (f.frame, f.frame_twist), capture, soft)
            c = cost(f, trial)
            if not c < f.cost * (1 - 1e-9):
                continue
            flights[i] = replace(f, approach=trial, cost=c)
            still.append(i)
        live = still
        if not live:
            break
    return flights


def _alternatives(grid, best: Grasp, window) -> list[Grasp]:
    """The best grasps of the ALTERNATIVES best other grid instants, each more than one step from
    the optimum's and from each other."""
    rows = [min(row, key=lambda g: g.objective) for row in grid if row]
    if len(rows) < 2:
        return []
    step = (window[1] - window[0]) / max(1, len(grid) - 1)
    chosen: list[Grasp] = []
    for g in sorted(rows, key=lambda g: g.objective):
        if all(abs(g.t - o.t) > 1.5 * step for o in [best, *chosen]):
            chosen.append(g)
        if len(chosen) == ALTERNATIVES:
            break
    return chosen


def check_window(window) -> tuple[float, float]:
    return plan_window(None, "--window", window)


def _prediction(scenario, measurements: PoseMeasurements | None, noise, window):
    """The target's state to propagate, and its estimate (None: the scenario's, exact)."""
    if measurements is None:
        return TargetState.from_scenario(scenario), None
    est = estimate(measurements, noise)
    if window[0] < est.state.t:
        raise UserError(f"--window starts at {window[0]:g} s, before the first measurement at {est.state.t:g} s")
    grapple = scenario.satellite.frame_placement(scenario.satellite.contact_frame, _identity(scenario))[0]
    ends = np.array([window[1]])
    sigma = 3 * math.sqrt(float(np.trace(est.point_covariance(grapple, ends)[0])))
    if sigma > VALIDITY:
        raise UserError(f"--window {window[0]:g},{window[1]:g}: beyond the prediction's validity: the grasp point's "
                        f"3-sigma error at {window[1]:g} s is {sigma:.3g} m (> {VALIDITY:g} m); measure longer or "
                        "plan a nearer window")
    return est.state, est


def _identity(scenario) -> np.ndarray:
    return np.array([0.0, 0.0, 0.0]) if scenario.kinematics.planar else np.array([0, 0, 0, 0, 0, 0, 1.0])


def plan_capture(scenario, objective: str | Objective = "impulse", window=(1.0, 20.0), capture: str | None = None,
                 restitution: float | None = None, measurements: PoseMeasurements | None = None, noise=None,
                 self_motion: bool | None = None, soft: bool = False, samples: int | None = None,
                 simulate: bool = True) -> CapturePlan:
    """Plan the capture of the scenario's satellite over `window` (s): see the module's docstring."""
    started = time.perf_counter()
    noise = check_plan_options(scenario, measurements, noise, self_motion, soft, samples, simulate)
    sim = scenario.spec.with_simulation(capture=capture, restitution=restitution).simulation
    capture, restitution = sim.capture, sim.restitution
    if capture == "pinv":
        raise UserError("capture planning takes the physical capture models (weld, hinge), not the thesis's pinv map")
    obj = objective if isinstance(objective, Objective) else Objective.parse(objective)
    window = check_window(window)
    if np.any(np.asarray(scenario.pdot0) != 0):
        raise UserError("capture planning starts from a VMS at rest (the scenario's base twist and arm rates are not zero)")
    state, est = _prediction(scenario, measurements, noise, window)
    search = GraspSearch(scenario, state, obj, capture, restitution, self_motion)
    best, landscape, nearest, grid = search.run(window, samples, panel=False)
    if best is None:
        raise NoFeasibleCapture(f"no feasible capture in the window {window[0]:g},{window[1]:g} s: the end-effector "
                                f"cannot reach the grasp frame (nearest miss {nearest:.3g} m/rad) within the joints' "
                                "position and rate limits")
    sat = scenario.satellite
    # the grid held the base still; the approach moves it: fly to the search's optimum and to the
    # best grasps at other instants (ALTERNATIVES), and keep the one whose predicted impact is best
    flights, limits = [], scenario.vms.joint_limits()
    for grasp in [best, *_alternatives(grid, best, window)]:
        tumble = propagate(state, [grasp.t])
        psi, twist = tumble.pose(0, scenario.kinematics), tumble.twist(0, scenario.kinematics)
        frame = sat.frame_placement(sat.contact_frame, psi)
        frame_twist = sat.frame_velocity(sat.contact_frame, psi, sat.local_velocity(psi, twist))
        try:
            appr = plan_approach(scenario, grasp.vms_position, grasp.t, lambda: (frame, frame_twist), capture, soft)
        except UserError:
            continue
        flights.append(_Flight(grasp, psi, twist, frame, frame_twist, appr))
    flights = _replan_at_reacted_base(scenario, search, flights, capture, soft)
    tried, refused = [], []
    for f in flights:
        broken = check_limits(f.approach, limits)
        if broken:
            refused.append(f"t = {f.grasp.t:.4g} s: {broken}")
            continue
        tried.append((f.cost, f.grasp, f.approach, f.psi, f.twist))
    if not tried:
        why = "; ".join(refused) or f"no approach converges to the best grasps (t = {best.t:.4g} s)"
        raise NoFeasibleCapture(f"no feasible capture in the window {window[0]:g},{window[1]:g} s: {why}")
    _, chosen, appr, psi, twist = min(tried, key=lambda x: x[0])
    # the self-motion panel at the instant planned
    landscape = search.landscape(propagate(state, [landscape.times[0]]), chosen, landscape.times,
                                 landscape.best_over_self_motion)
    best = chosen
    predicted = candidate_impact(scenario, appr.q[-1], psi, twist, capture, restitution, v_vms=appr.v[-1])
    shipped = scenario.impact(capture, restitution)
    simulated = reached = sim_state = motion = None
    if simulate:
        system = scenario.system
        arm_q = slice(scenario.vms.base_q.stop, scenario.vms.nq)
        arm_v = slice(scenario.vms.base_v.stop, scenario.vms.nv)
        t, Q, V = fly(system, scenario.q0, scenario.v0, arm_v, arm_q, appr.arm_end, appr.arm_rate_end, best.t, len(appr.t))
        q_vms, q_sat = system.split_configuration(Q[-1])
        reached = pose_miss(scenario.vms, q_vms, sat.frame_placement(sat.contact_frame, q_sat))
        simulated = impact(system, Q[-1], V[-1], capture, restitution)
        sim_state, motion = StateAt(Q[-1], V[-1]), Samples(t, Q)
    return CapturePlan(obj.name, capture, restitution, best.t, appr.q[-1], best.self_motion, appr, predicted,
                       simulated, shipped, landscape, best, est, time.perf_counter() - started, reached, sim_state,
                       motion, scenario)
