"""The result of a detumbling: a frozen `Detumble`, its JSON summary, figures and replay."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..results import frozen_arrays, plain


def _finite_or_none(x) -> float | None:
    return None if x is None or not np.isfinite(x) else float(x)


@dataclass(frozen=True, eq=False)
class Detumble:
    """A detumbling run, re-simulated in vmscap's integrator.

    time_to_rest (s): the first time from which the target velocities stayed within `tolerance` (rad/s;
    the arm's joint rates and a hinge's to rigidise, the arm's alone for target "arm", with the base's
    angular velocity to rest, the satellite's angular velocity for Aghili's law); `bound`: the
    closed-form lower bound on it where one exists (|h_s| / tau_b, the satellite's angular momentum
    about its centre over the grasp-moment bound: Aghili 2009), `estimate`: max_j |(H* q-dot_0)_j| /
    tau_j (H* the arm's free-floating inertia; an estimate, not a bound). Arrays at the control steps: t
    (N,), q, v (the stack's coordinates: the post-capture tree's, then the wheels'), u (the generalized
    force held from each sample), grasp (N, 6) and grasp_end (N, 6): the grasp wrench at each step's
    start and end (world axes, moment about the satellite's centre), angular_momentum (N, 3): the
    stack's, body + wheels, about the world origin; wheel_momentum (N, n_wheels); thrust (N, 8): the
    thrusters' integrals.
    """

    law: str
    actuation: Any  # config.actuation.ActuationSpec
    target: str  # "rigidise", "rest", "satellite"
    tolerance: float
    time_to_rest: float | None
    bound: float | None
    estimate: float
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    u: np.ndarray
    grasp: np.ndarray
    grasp_end: np.ndarray
    angular_momentum: np.ndarray
    wheel_momentum: np.ndarray
    thrust: np.ndarray
    joint_names: tuple[str, ...]
    joint_torque_limit: np.ndarray
    grasp_force_limit: float | None
    grasp_moment_limit: float | None
    arm_v: np.ndarray
    target_v: np.ndarray
    final_satellite_angular_velocity: np.ndarray
    end_momentum: float  # |W y| of the target velocities at the end (N m s): the tolerance in momentum
    base_attitude_excursion: float  # rad: the base's largest rotation from its capture attitude
    stack_mass: float
    solve_s: float
    wall_s: float
    resimulation_gap: float | None = None  # plan vs re-simulation (the optimal law); None: no plan
    bound_violations: int = 0  # control steps where no force met the grasp's bounds (the least wrench taken)
    capture: str = "weld"  # or "hinge": the satellite on an unactuated joint at the grasp
    hinge_v: Any = None  # the hinge's velocity coordinates among v (a hinge capture)
    plan_horizon: float | None = None  # the optimal law's plan's length (s); None: no plan
    source: Any = None  # (post-capture model, system, vms, scenario path): what replay() needs

    def __post_init__(self):
        frozen_arrays(self)

    @property
    def final_joint_rates(self) -> np.ndarray:
        return self.v[-1, self.arm_v]

    @property
    def joint_torque(self) -> np.ndarray:
        """(N, n_arm): the arm's torques held from each sample."""
        return self.u[:, self.arm_v]

    @property
    def peak_joint_torque(self) -> np.ndarray:
        return np.abs(self.joint_torque).max(axis=0)

    @property
    def peak_grasp_force(self) -> float:
        return float(max(np.linalg.norm(w[:, :3], axis=1).max() for w in (self.grasp, self.grasp_end)))

    @property
    def peak_grasp_moment(self) -> float:
        return float(max(np.linalg.norm(w[:, 3:], axis=1).max() for w in (self.grasp, self.grasp_end)))

    @property
    def thruster_impulse(self) -> dict:
        """The thrusters' impulse (N s) and angular impulse about the world origin (N m s), world axes."""
        return {"force": self.thrust[-1, :3], "moment": self.thrust[-1, 3:6]}

    @property
    def propellant_delta_v(self) -> float:
        """Propellant-equivalent delta-v (m/s): the thrust's integral of |F| plus |moment| / arm
        (the couples' thrust), over the stack's mass."""
        arm = self.actuation.thruster_arm
        return float((self.thrust[-1, 6] + self.thrust[-1, 7] / arm) / self.stack_mass)

    def to_dict(self) -> dict:
        h = self.angular_momentum
        out = {
            "law": self.law,
            "capture": self.capture,
            "actuation": self.actuation.kind,
            "target": self.target,
            "tolerance": self.tolerance,
            "time_to_rest": _finite_or_none(self.time_to_rest),
            "bound": _finite_or_none(self.bound),
            "estimate": float(self.estimate),
            "final_joint_rates": dict(zip(self.joint_names, plain(self.final_joint_rates))),
            "final_satellite_angular_velocity": plain(self.final_satellite_angular_velocity),
            "angular_momentum": {"before": plain(h[0]), "after": plain(h[-1])},
            "end_momentum": self.end_momentum,
            "peak_joint_torque": dict(zip(self.joint_names, plain(self.peak_joint_torque))),
            "joint_torque_limit": dict(zip(self.joint_names, plain(self.joint_torque_limit))),
            "peak_grasp_force": self.peak_grasp_force,
            "peak_grasp_moment": self.peak_grasp_moment,
            "grasp_force_limit": self.grasp_force_limit,
            "grasp_moment_limit": self.grasp_moment_limit,
            "base_attitude_excursion": self.base_attitude_excursion,
            "resimulation_gap": self.resimulation_gap,
            "plan_horizon": self.plan_horizon,
            "bound_violations": self.bound_violations,
            "solve_s": self.solve_s,
            "wall_s": self.wall_s,
            "t_final": float(self.t[-1]),
        }
        if self.hinge_v is not None and len(self.hinge_v):
            out["final_hinge_rates"] = plain(self.v[-1, self.hinge_v])  # relative to the end-effector
        if self.actuation.kind == "wheels":
            out["peak_wheel_momentum"] = plain(np.abs(self.wheel_momentum).max(axis=0))
            out["wheel_capacity"] = list(self.actuation.wheel_capacity)
        if self.actuation.kind == "thrusters":
            out["thruster_impulse"] = plain(self.thruster_impulse)
            out["propellant_delta_v"] = self.propellant_delta_v
        return out

    def plot(self, path: str | Path | None = None):
        """Rates, torques against their limits, grasp wrench against its bounds, momentum."""
        from .figures import plot_detumble

        return plot_detumble(self, path)

    def trajectory(self):
        """The run as a `Trajectory` of the post-capture model (the wheels' angles left out), with
        the arm's torques and this run's grasp wrench (at each step's start: the wheels' and
        thrusters' forces in, which the post-capture model alone does not know)."""
        from dataclasses import replace

        from ..simulate import Sampled, sample

        model, system, vms, scenario = self.source
        Q, V = self.q[:, :model.nq], self.v[:, :model.nv]
        grasp = self.grasp

        class _Run(Sampled):
            def grasp(self, torque=None):
                return grasp

        traj = sample(model, system, vms, self.t, Q, V, scenario=scenario, actuated=self.joint_names,
                      torques=lambda: self.joint_torque, torque_index=self.arm_v)
        return replace(traj, source=_Run(model, system, Q, V, None, self.arm_v))

    def replay(self, path: str | Path, title: str = "vmscap detumble") -> Path:
        """A self-contained HTML animation of the run (meshcat)."""
        return self.trajectory().replay(path, title)


def build_result(sc, stack, capture, law, spec, target, tolerance, reached, bound, estimate, samples, bounds,
                 target_v, solve_s, wall_s, gap=None, violations: int = 0, plan_horizon=None) -> Detumble:
    """The Detumble of a run: its grasp wrenches at each step's start and end, momenta, excursions."""
    T, Q, V, U = samples.t, samples.Q, samples.V, samples.U
    grasp, grasp_end = np.empty((len(T), 6)), np.empty((len(T), 6))
    h = np.empty((len(T), 3))
    R0 = stack.base_rotation(Q[0])
    excursion = 0.0
    for i, (q, v, u) in enumerate(zip(Q, V, U)):
        W, w0 = stack.grasp_map(q, v)
        grasp[i] = W @ stack.forward_dynamics(q, v, u) + w0
        # the end of the step before: the force held over it
        u_before = U[i - 1] if i else u
        grasp_end[i] = W @ stack.forward_dynamics(q, v, u_before) + w0
        h[i] = stack.momentum(q, v)[1]
        Rrel = R0.T @ stack.base_rotation(q)
        excursion = max(excursion, float(np.arccos(np.clip((np.trace(Rrel) - 1) / 2, -1, 1))))
    wheel = np.array([stack.wheel_momentum(q, v) for q, v in zip(Q, V)]).reshape(len(T), -1)
    q_T, v_T = Q[-1], V[-1]
    Minv = stack.mass_matrix_inverse(q_T)
    W = np.linalg.inv(Minv[np.ix_(target_v, target_v)])
    return Detumble(
        law=law, actuation=spec, target=target, tolerance=tolerance, time_to_rest=reached, bound=bound,
        estimate=estimate, t=T, q=Q, v=V, u=U, grasp=grasp, grasp_end=grasp_end, angular_momentum=h,
        wheel_momentum=wheel, thrust=samples.thrust, joint_names=stack.arm_joints,
        joint_torque_limit=bounds.joint_torque, grasp_force_limit=bounds.grasp_force,
        grasp_moment_limit=bounds.grasp_moment, arm_v=stack.arm_v, target_v=target_v,
        final_satellite_angular_velocity=stack.satellite_angular_velocity(q_T, v_T),
        end_momentum=float(np.linalg.norm(W @ v_T[target_v])), base_attitude_excursion=excursion,
        stack_mass=stack.mass, solve_s=solve_s, wall_s=wall_s, resimulation_gap=gap, bound_violations=violations,
        capture=capture.capture, hinge_v=stack.hinge_v,
        plan_horizon=plan_horizon,
        source=(capture, sc.system, sc.vms, sc.spec.path))
