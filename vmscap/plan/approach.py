"""The approach: the arm's joint motion from the current configuration to the planned grasp
configuration at the planned instant, the free-floating base reacting.

The joints follow a quintic from rest, q(tau) = q_0 + a_3 tau^3 + a_4 tau^4 + a_5 tau^5 with
tau = t / T, a_3 = 10 D - 4 V, a_4 = 15 (-D) + 7 V, a_5 = 6 D - 3 V (D = q_f - q_0, V = T q-dot_f):
zero acceleration at both ends, rest at the start, the rate q-dot_f at T (zero, or for a soft
capture the rates whose end-effector twist matches the grasp frame's). The base is free: the
joints' accelerations are prescribed and the base's follow from the free-floating dynamics
(`Multibody.actuated_forward_dynamics`, eqs. (4.24)-(4.25)), integrated by vmscap's DOP853. Since
the base moves, the end-effector does not end where the planned configuration put it with the base
held; the end configuration is corrected by Newton steps through Umetani and Yoshida's
generalized Jacobian J* (the end-effector's twist per joint rate with the momentum kept), and the
soft capture's end rates are q-dot_f = J*^+ (the grasp frame's twist): the arm's motion, base
reaction included, meets the target's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from ..errors import UserError
from ..results import frozen_arrays, readonly
from ..simulate import integrate
from . import so3

#: The pose error (m, rad) at which the end configuration's correction stops, and its iterations
#: (1e-9: six orders inside a millimetre; a correction divides the miss by ~30, and at 1e-10 the
#: space robot's 60 s plan flew 4 more of its 15 exact flights, which moved the plan by ~1e-10).
REACH_TOLERANCE, REACH_ITERATIONS = 1e-9, 25
#: The approach's integration tolerances, and samples per second kept for its record.
RTOL, ATOL, SAMPLES_PER_SECOND = 1e-12, 1e-12, 20
#: The correction's flights far from the grasp: the tolerance LEAD times the last pose error (the
#: end pose's integration error is ~20 tolerances, and a Newton step through J* amplifies it: at
#: 1e-4 the correction needs more flights), at most LOOSE, and with no samples between the ends
#: (dense output costs a fifth of a flight). The last flight is at RTOL: the plan moves by ~1e-9.
LEAD, LOOSE = 1e-6, 1e-8


def quintic_coefficients(q0, qf, vf, T: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(a_3, a_4, a_5) of the module's quintic."""
    q0, qf, vf = (np.asarray(x, float) for x in (q0, qf, vf))
    D, V = qf - q0, vf * T
    return 10 * D - 4 * V, 7 * V - 15 * D, 6 * D - 3 * V


def quintic(q0, qf, vf, T: float, t):
    """Positions, rates and accelerations of the module's quintic at times t (N,) -> 3 x (N, n)."""
    a3, a4, a5 = quintic_coefficients(q0, qf, vf, T)
    tau = np.clip(np.atleast_1d(np.asarray(t, float)) / T, 0.0, 1.0)[:, None]
    q = q0 + a3 * tau**3 + a4 * tau**4 + a5 * tau**5
    qd = (3 * a3 * tau**2 + 4 * a4 * tau**3 + 5 * a5 * tau**4) / T
    qdd = (6 * a3 * tau + 12 * a4 * tau**2 + 20 * a5 * tau**3) / T**2
    return q, qd, qdd


class PrescribedJoints:
    """A torque law for `simulate.integrate`: the arm's joints (v indices `actuated`) follow the
    quintic exactly, the other coordinates (the base, a satellite) move force-free."""

    def __init__(self, body, actuated, q0, qf, vf, T):
        self.body, self.actuated = body, tuple(int(i) for i in actuated)
        self.q0, self.qf, self.vf, self.T = q0, qf, vf, T
        a3, a4, a5 = quintic_coefficients(q0, qf, vf, T)
        # q-ddot(tau) = (6 a3 tau + 12 a4 tau^2 + 20 a5 tau^3) / T^2 once per right-hand side: one
        # product with the powers of tau (a third of the time of Horner's five array operations)
        self._acc = np.column_stack([6 * a3 / T**2, 12 * a4 / T**2, 20 * a5 / T**2])

    def _qdd(self, t):
        tau = min(max(t / self.T, 0.0), 1.0)
        return self._acc @ np.array([tau, tau * tau, tau * tau * tau])

    def accelerations(self, t, q, v):
        return self.body.actuated_forward_dynamics(q, v, self.actuated, self._qdd(t))

    def __call__(self, t, q, v):
        u = np.zeros(self.body.nv)
        u[list(self.actuated)] = self.body.actuated_inverse_dynamics(q, v, self.actuated, self._qdd(t))
        return u


@dataclass(frozen=True, eq=False)
class Approach:
    """The planned approach: the arm from `arm_start` (rest) to `arm_end` with rates `arm_rate_end`
    at `duration` s; the VMS's motion `t`, `q`, `v` as the planner integrated it (v Pinocchio's:
    the base LOCAL); `peak_rate` and `peak_torque` per joint, the pose miss at the end."""

    duration: float
    arm_start: np.ndarray
    arm_end: np.ndarray
    arm_rate_end: np.ndarray
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    peak_rate: np.ndarray
    position_miss: float
    rotation_miss: float
    soft: bool
    _law: PrescribedJoints | None = field(default=None, repr=False)

    def __post_init__(self):
        frozen_arrays(self)

    @cached_property
    def peak_torque(self) -> np.ndarray:
        """The largest |torque| of each joint over the record, by inverse dynamics along it: on
        first use (the planner flies approaches it drops, which never need theirs)."""
        law = self._law
        if law is None:
            raise ValueError("an Approach without its torque law has no torques")
        torques = np.array([law(ti, qi, vi)[list(law.actuated)] for ti, qi, vi in zip(self.t, self.q, self.v)])
        return readonly(np.max(np.abs(torques), axis=0))

    def to_dict(self) -> dict:
        return {"duration": self.duration, "arm_start": self.arm_start.tolist(), "arm_end": self.arm_end.tolist(),
                "arm_rate_end": self.arm_rate_end.tolist(), "peak_joint_rate": self.peak_rate.tolist(),
                "peak_joint_torque": self.peak_torque.tolist(), "position_miss": self.position_miss,
                "rotation_miss": self.rotation_miss, "soft": self.soft}


def pose_miss(vms, q_vms, target) -> tuple[float, float]:
    """(|p_target - p_ee| m, |log(R_target R_ee^T)| rad) of the end-effector against a frame."""
    p, R = vms.frame_placement(vms.ee_frame, q_vms)
    return float(np.linalg.norm(target[0] - p)), float(np.linalg.norm(so3.log(target[1] @ R.T)))


def fly(body, q0, v0, arm_v, arm_q, qf, vf, T, samples: int, tolerance: float = RTOL):
    """Integrate the free-floating `body` (the VMS, or VMS and satellite together) with the arm on
    the quintic: (t, Q, V) at `samples` instants over [0, T] (relative tolerance `tolerance`,
    absolute ATOL scaled alike)."""
    law = PrescribedJoints(body, range(arm_v.start, arm_v.stop), q0[arm_q], qf, vf, T)
    return integrate(body, q0, v0, np.linspace(0.0, T, samples), tolerance, ATOL * tolerance / RTOL, torque=law)


def plan_approach(scenario, grasp_q, T: float, target_at, capture: str, soft: bool = False) -> Approach:
    """The approach to the grasp configuration `grasp_q` (the base held at its start pose) at T.

    target_at() -> (grasp frame (position, rotation), grasp frame twist (6,), world axes) at T."""
    vms, kin = scenario.vms, scenario.kinematics
    rows = list(kin.constrained[capture])
    arm_q, arm_v = slice(vms.base_q.stop, vms.nq), slice(vms.base_v.stop, vms.nv)
    q0, v0 = np.asarray(scenario.p0, float), np.asarray(scenario.pdot0, float)
    target, frame_twist = target_at()
    qf = np.asarray(grasp_q, float)[arm_q].copy()
    vf = np.zeros(len(qf))
    samples = max(2, int(np.ceil(T * SAMPLES_PER_SECOND)) + 1)
    miss = np.inf
    for _ in range(REACH_ITERATIONS):
        # far from the grasp the flight need not be exact (nor recorded); the last is both
        tolerance = min(LOOSE, max(RTOL, LEAD * miss))
        t, Q, V = fly(vms, q0, v0, arm_v, arm_q, qf, vf, T, samples if tolerance == RTOL else 2, tolerance)
        qT = Q[-1]
        p, R = vms.frame_placement(vms.ee_frame, qT)
        e = np.concatenate([target[0] - p, so3.log(target[1] @ R.T)])[rows]
        Jg = vms.generalized_jacobian(qT, vms.ee_frame, vms.base_v, tuple(kin.twist_rows))
        Jg = Jg[[kin.twist_rows.index(r) for r in rows]]
        new_vf = np.linalg.lstsq(Jg, np.asarray(frame_twist)[rows], rcond=None)[0] if soft else vf
        miss = float(np.linalg.norm(e))
        if tolerance == RTOL and miss <= REACH_TOLERANCE and np.linalg.norm(new_vf - vf) <= 1e-10 * (1 + np.linalg.norm(vf)):
            break
        qf = qf + np.linalg.lstsq(Jg, e, rcond=None)[0]
        vf = new_vf
    else:
        raise UserError(f"the approach to the grasp at t = {T:g} s does not converge: the end-effector misses the "
                        f"grasp frame by {np.linalg.norm(e):.3g} (m, rad) after {REACH_ITERATIONS} corrections")
    law = PrescribedJoints(vms, range(arm_v.start, arm_v.stop), q0[arm_q], qf, vf, T)
    reached = pose_miss(vms, Q[-1], target)
    return Approach(T, q0[arm_q], qf, vf, t, Q, V, np.max(np.abs(V[:, arm_v]), axis=0), reached[0], reached[1], soft,
                    law)


def check_limits(approach: Approach, limits) -> str | None:
    """The first joint limit the approach breaks (rate, torque, position), said in words; None if none."""
    for what, peak, bound in (("rate", approach.peak_rate, limits.velocity), ("torque", approach.peak_torque, limits.effort)):
        over = np.flatnonzero(peak > bound * (1 + 1e-9))
        if len(over):
            j = int(over[0])
            return f"joint {limits.names[j]} {what} {peak[j]:.4g} exceeds its limit {bound[j]:.4g}"
    arm = approach.q[:, -len(limits.names):]
    out = np.flatnonzero(np.any((arm < limits.lower - 1e-9) | (arm > limits.upper + 1e-9), axis=0))
    if len(out):
        return f"joint {limits.names[int(out[0])]} leaves its position limits during the approach"
    return None
