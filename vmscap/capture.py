"""Post-capture dynamics, one class per capture model: M(q) q-ddot + C(q, q-dot) = tau.

After the impact the arm and the satellite move as one system. Each model says what its
coordinates q are, gives M and C in them, and maps (q, q-dot) back to the VMS's state and the
satellite's (its pose and generalized velocity) for output: the `PostCapture` protocol.

- `TreeCapture` for ``weld`` (q = q_vms) and ``hinge`` (q = (q_vms, the hinge's)), plane and space
  alike: the satellite is a body of one Pinocchio tree (`model.captured_tree`), whose M is the
  constrained system's.
- `PinvCapture` (the thesis, eqs. 4.14-4.19, 4.21; the plane only): q = p. The satellite's pose is
  tied to the end-effector, theta_O = theta_EE + pi - gamma (4.21), and its velocity is
  psi-dot = J_O^+ J p-dot (4.14). M' and C' follow (4.19).
"""

from __future__ import annotations

from typing import NamedTuple, Protocol

import numpy as np

from .engine import VMS, FrameTerms, Partition, Satellite, spd_solve
from .impact import ImpactResult
from .kinematics import quaternion_of
from .reduced import Reduced, captured_multibody


class PostCapture(Protocol):
    """What the simulation, the controller and the identification need of a post-capture model."""

    capture: str
    nq: int
    nv: int

    @property
    def coordinate_names(self) -> tuple[str, ...]: ...

    def joint_index(self, name: str) -> tuple[int, int]: ...

    def initial_state(self, hit: ImpactResult) -> tuple[np.ndarray, np.ndarray]: ...

    def mass_matrix(self, q) -> np.ndarray: ...

    def forward_dynamics(self, q, v, tau) -> np.ndarray: ...

    def actuated_inverse_dynamics(self, q, v, actuated, qdd_r) -> np.ndarray: ...

    def actuated_forward_dynamics(self, q, v, actuated, qdd_r) -> np.ndarray: ...

    def configuration_rate(self, q, v) -> np.ndarray: ...

    def normalize(self, q) -> np.ndarray: ...

    def vms_state(self, q, v) -> tuple[np.ndarray, np.ndarray]: ...

    def satellite_state(self, q, v) -> tuple[np.ndarray, np.ndarray]: ...

    def satellite_states(self, Q, V) -> tuple[np.ndarray, np.ndarray]: ...

    def state_from(self, q_vms, v_vms, q_sat, v_sat) -> tuple[np.ndarray, np.ndarray]: ...


class TreeCapture:
    """``weld`` or ``hinge``: the captured satellite as a body of one Pinocchio tree."""

    def __init__(self, vms: VMS, satellite: Satellite, q_vms0, q_sat0, capture: str):
        # the tree in the VMS's coordinates: reduced ones if it has them (flexible links, `vmscap.reduced`)
        self.tree, frame = captured_multibody(vms, satellite, q_vms0, q_sat0, capture)
        self.capture = capture
        self.vms, self.satellite = vms, satellite
        self.kinematics = vms.kinematics
        self._frame = frame
        self._nq, self._nv = vms.nq, vms.nv
        self.nq, self.nv = self.tree.nq, self.tree.nv
        # the satellite body's rotation relative to the end-effector frame at capture: the hinge's
        # rotation is R_ee^T R_sat offset^T afterwards (state_from)
        ee_rot = vms.frame_placement(vms.ee_frame, q_vms0)[1]
        self._offset = ee_rot.T @ self.kinematics.rotation(np.asarray(q_sat0, float))

    def _neutral(self, q_vms) -> np.ndarray:
        """q_vms with the hinge at its identity (phi = 0, or the unit quaternion)."""
        extra = np.zeros(self.nq - self._nq)
        if extra.size == 4:
            extra[3] = 1.0
        return np.concatenate([q_vms, extra])

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return self.tree.coordinate_names

    @property
    def velocity_names(self) -> tuple[str, ...]:
        return self.tree.velocity_names

    @property
    def satellite_frame(self) -> int:
        """The tree's frame at the satellite body (its placement on the joint that carries it)."""
        return self._frame

    def joint_index(self, name: str) -> tuple[int, int]:
        return self.tree.joint_index(name)

    def initial_state(self, hit: ImpactResult) -> tuple[np.ndarray, np.ndarray]:
        q_vms, q_sat = hit.vms_position, hit.satellite_position
        n = self._nv
        return self.state_from(q_vms, hit.velocity[:n], q_sat, hit.velocity[n:])

    def state_from(self, q_vms, v_vms, q_sat, v_sat) -> tuple[np.ndarray, np.ndarray]:
        """This model's (q, v) for a state of VMS and satellite: q_vms, v_vms, and for the hinge
        the satellite's rotation and angular velocity relative to the end-effector."""
        q_vms, v_vms = np.asarray(q_vms, float), np.asarray(v_vms, float)
        if self.capture != "hinge":
            return q_vms.copy(), v_vms.copy()
        ee_rot = self.vms.frame_placement(self.vms.ee_frame, q_vms)[1]
        sat_rot = self.kinematics.rotation(np.asarray(q_sat, float))
        relative = ee_rot.T @ sat_rot @ self._offset.T  # the hinge's rotation
        if self.kinematics.planar:
            hinge = np.array([np.arctan2(relative[1, 0], relative[0, 0])])
        else:
            hinge = quaternion_of(relative)
        q = np.concatenate([q_vms, hinge])
        # the hinge's rate: the satellite frame's twist in the tree equals the satellite's own
        rows = list(self.kinematics.twist_rows)
        J = self.tree.frame_jacobian(self._frame, q, rows)
        twist = self.satellite.world_velocity(np.asarray(q_sat, float), np.asarray(v_sat, float))
        w, *_ = np.linalg.lstsq(J[:, self._nv:], twist - J[:, :self._nv] @ v_vms, rcond=None)
        return q, np.concatenate([v_vms, w])

    def mass_matrix(self, q) -> np.ndarray:
        return self.tree.mass_matrix(q)

    def bias(self, q, v) -> np.ndarray:
        return self.tree.bias(q, v)

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        return self.tree.mass_matrix(q), self.tree.bias(q, v)

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        return self.tree.forward_dynamics(q, v, tau)

    def actuated_inverse_dynamics(self, q, v, actuated, qdd_r) -> np.ndarray:
        return self.tree.actuated_inverse_dynamics(q, v, actuated, qdd_r)

    def actuated_forward_dynamics(self, q, v, actuated, qdd_r) -> np.ndarray:
        return self.tree.actuated_forward_dynamics(q, v, actuated, qdd_r)

    def actuated_inverse_dynamics_many(self, Q, V, actuated, QDD_r) -> np.ndarray:
        return self.tree.actuated_inverse_dynamics_many(Q, V, actuated, QDD_r)

    def configuration_rate(self, q, v) -> np.ndarray:
        return self.tree.configuration_rate(q, v)

    def normalize(self, q) -> np.ndarray:
        return self.tree.normalize(q)

    def vms_state(self, q, v):
        return np.asarray(q, float)[..., : self._nq], np.asarray(v, float)[..., : self._nv]

    def satellite_state(self, q, v):
        """The satellite's configuration and generalized velocity (the plane's psi, psi-dot; a
        free-flyer's pose and LOCAL velocity)."""
        psi, psidot = self.satellite_states(np.asarray(q, float)[None], np.asarray(v, float)[None])
        return psi[0], psidot[0]

    def satellite_states(self, Q, V) -> tuple[np.ndarray, np.ndarray]:
        """`satellite_state` of each row of (Q, V)."""
        pos, rot, twist = self.tree.frame_motion_many(self._frame, Q, V)
        psi = self.kinematics.poses(pos, rot)
        return psi, self.satellite.local_velocity(psi, twist[:, list(self.kinematics.twist_rows)])


    @property
    def has_grasp_wrench(self) -> bool:
        """Whether `grasp_wrench_many` can answer: the satellite body's Newton-Euler needs the tree's own
        accelerations, which a reduced flexible chain (`vmscap.reduced`) does not give."""
        return not isinstance(self.tree, Reduced)

    def grasp_wrench_many(self, Q, V, TAU) -> np.ndarray:
        """The wrench the end-effector applies to the satellite at each row of (Q, V, TAU): (N, 6),
        force then moment about the satellite's centre of mass, world axes. The grasp is the only
        load on the satellite, so it is the satellite body's Newton-Euler wrench (m a_c and the rate
        of its angular momentum about its centre of mass) from the tree's accelerations."""
        if not self.has_grasp_wrench:
            raise ValueError("the grasp wrench needs the tree in its own coordinates (not a reduced flexible chain)")
        Q, V = np.asarray(Q, float), np.asarray(V, float)
        A = np.array([self.tree.forward_dynamics(q, v, tau) for q, v, tau in zip(Q, V, np.asarray(TAU, float))])
        return self.tree.body_wrench_many(self._frame, self.satellite.inertia, Q, V, A)


def _pinv(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A^+ = A^T G^-1 and G^-1, G = A A^T, for A (2, n) of full row rank: the 2 x 2 inverse
    written out (no general inverse on the hot path)."""
    G = A @ A.T
    det = G[0, 0] * G[1, 1] - G[0, 1] * G[1, 0]
    G_inv = np.array([[G[1, 1], -G[0, 1]], [-G[1, 0], G[0, 0]]]) / det
    return A.T @ G_inv, G_inv


def _projection_and_drift(A, A_dot, J, w, d) -> tuple[np.ndarray, np.ndarray]:
    """P = A^+ J and d/dt(A^+) w + A^+ d for A = J_O (2, n) of full row rank, w = J p-dot and d the
    end-effector's drift, by matrix-vector products only: with G = A A^T and A A^+ = 1,
    d/dt(A^+) = -A^+ A-dot A^+ + (1 - A^+ A) A-dot^T G^-1, so for y = G^-1 w and s = A-dot^T y,
    d/dt(A^+) w + A^+ d = s + A^T G^-1 (d - A-dot A^T y - A s)."""
    A_pinv, G_inv = _pinv(A)
    y = G_inv @ w
    s = A_dot.T @ y
    return A_pinv @ J, s + A_pinv @ (d - A_dot @ (A.T @ y) - A @ s)


class _Ties(NamedTuple):
    """(4.19)'s terms of one state that do not depend on the satellite's inertia: the VMS's frame
    terms, the satellite's (its geometry at the tied pose psi, psi-dot), P = J_O^+ J, and the drift
    d/dt(J_O^+) J p-dot + J_O^+ J-dot p-dot."""

    vms: FrameTerms
    sat: FrameTerms
    psi: np.ndarray
    psidot: np.ndarray
    P: np.ndarray
    drift: np.ndarray


class PinvCapture:
    """The thesis's post-capture model, eq. (4.19): M' = M + P^T M_O P, P = J_O^+ J, with the
    satellite's orientation tied to the end-effector by eq. (4.21). The plane only."""

    capture = "pinv"

    def __init__(self, vms: VMS, satellite: Satellite, p0, psi0):
        self.vms, self.satellite = vms, satellite
        self.kinematics = vms.kinematics
        self.nq = self.nv = vms.nv
        # The satellite's contact frame keeps the orientation it had relative to the end-effector
        # at capture (the identity when theta_O comes from eq. 4.20).
        _, ee_rot = vms.frame_placement(vms.ee_frame, p0)
        _, c_rot = satellite.frame_placement(satellite.contact_frame, psi0)
        self._offset = ee_rot.T @ c_rot
        self._partitions: dict = {}  # actuated set -> Partition (4.22)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return self.vms.coordinate_names

    velocity_names = coordinate_names

    def joint_index(self, name: str) -> tuple[int, int]:
        return self.vms.joint_index(name)

    def initial_state(self, hit: ImpactResult) -> tuple[np.ndarray, np.ndarray]:
        return np.array(hit.vms_position), np.array(hit.velocity[: self.nv])

    def satellite_pose(self, p) -> np.ndarray:
        """psi(p): the contact point on the end-effector, theta_O by eq. (4.21)."""
        pos, rot = self.vms.frame_placement(self.vms.ee_frame, p)
        return self.satellite.pose_at(pos, rot @ self._offset)

    def _projection(self, p):
        """psi(p), J, J_O, J_O^+ and P = J_O^+ J of eq. (4.9) at a configuration."""
        psi = self.satellite_pose(p)
        J = self.vms.ee_jacobian(p)
        J_O = self.satellite.contact_jacobian(psi)
        J_O_pinv = _pinv(J_O)[0]  # J_O has full row rank: its rows are [I | s]
        return psi, J, J_O, J_O_pinv, J_O_pinv @ J

    def dynamics(self, p, pdot) -> tuple[np.ndarray, np.ndarray]:
        """M' and C' of eq. (4.19) together:
        M' = M + P^T M_O P,  C' = C + P^T M_O (d/dt(J_O^+) J p-dot + J_O^+ J-dot p-dot) + J^T J_O^+T C_O.

        One pass of Pinocchio per body (`Multibody.frame_terms`), and 2 x 2 inverses written out:
        the terms of (4.19) are a dozen small products."""
        ties = self._ties(p, pdot)
        return self._with_satellite(ties, ties.sat.M, ties.sat.C)

    def _ties(self, p, pdot) -> "_Ties":
        """What (4.19) takes of the VMS and of the satellite's geometry at a state."""
        p, pdot = np.asarray(p, float), np.asarray(pdot, float)
        vms = self.vms.frame_terms(self.vms.ee_frame, p, pdot)
        psi = self.satellite.pose_at(vms.position, vms.rotation @ self._offset)
        # the satellite moves rigidly with the end-effector frame (the tie 4.21): what J_O's time
        # derivative needs (it differs from 4.14's psi-dot)
        (vx, vy, _, _, _, omega), (x, y, _) = vms.twist.tolist(), vms.position.tolist()  # floats: cheaper here
        psidot = np.array([vx - omega * (float(psi[1]) - y), vy + omega * (float(psi[0]) - x), omega])
        sat = self.satellite.frame_terms(self.satellite.contact_frame, psi, psidot)
        J = vms.jacobian[:2]
        P, drift = _projection_and_drift(sat.jacobian[:2], sat.jacobian_rate[:2], J, vms.twist[:2], vms.drift[:2])
        return _Ties(vms, sat, psi, psidot, P, drift)

    @staticmethod
    def _with_satellite(ties: "_Ties", M_O, C_O) -> tuple[np.ndarray, np.ndarray]:
        """M' and C' of (4.19) for a satellite whose M_O, C_O are given (the plant's or a guess)."""
        P = ties.P
        return ties.vms.M + P.T @ M_O @ P, ties.vms.C + P.T @ (M_O @ ties.drift + C_O)

    def pairs_with(self, other) -> bool:
        """Whether `other` is this model with another satellite inertia (a controller's guess):
        then one pass of (4.19)'s geometry serves both (`accelerations_under`)."""
        return (isinstance(other, PinvCapture) and other.vms is self.vms and np.array_equal(other._offset, self._offset)
                and self.satellite.same_shape(other.satellite))

    def accelerations_under(self, controller: "PinvCapture", p, pdot, actuated, qdd_r) -> np.ndarray:
        """q-ddot of this model under the forces u that `controller` (a model it `pairs_with`)
        computes for the actuated accelerations qdd_r (4.24): the ties computed once, each
        satellite's inertia on them."""
        ties = self._ties(p, pdot)
        guess = controller.satellite
        M_c, C_c = self._with_satellite(ties, guess.mass_matrix(ties.psi), guess.bias(ties.psi, ties.psidot))
        partition = self._partition(actuated)
        u = partition.accelerations(M_c, C_c, qdd_r)[1]
        M, C = self._with_satellite(ties, ties.sat.M, ties.sat.C)
        tau = -C
        tau[partition.r] += u
        return spd_solve(M, tau)

    def mass_matrix(self, p) -> np.ndarray:
        psi, *_, P = self._projection(p)
        return self.vms.mass_matrix(p) + P.T @ self.satellite.mass_matrix(psi) @ P

    def bias(self, p, pdot) -> np.ndarray:
        return self.dynamics(p, pdot)[1]

    def forward_dynamics(self, p, pdot, tau) -> np.ndarray:
        M, C = self.dynamics(p, pdot)
        return spd_solve(M, tau - C)

    def actuated_inverse_dynamics(self, p, pdot, actuated, qdd_r) -> np.ndarray:
        """u = M~ qdd_r + C~ on the actuated coordinates, the others force-free (4.24)-(4.25)."""
        return self._partition(actuated).accelerations(*self.dynamics(p, pdot), qdd_r)[1]

    def actuated_forward_dynamics(self, p, pdot, actuated, qdd_r) -> np.ndarray:
        """q-ddot when the actuated coordinates get qdd_r and the others stay force-free (4.23)."""
        return self._partition(actuated).accelerations(*self.dynamics(p, pdot), qdd_r)[0]

    def _partition(self, actuated) -> Partition:
        partition = self._partitions.get(actuated)
        if partition is None:
            partition = self._partitions[actuated] = Partition(self.nv, actuated)
        return partition

    def configuration_rate(self, q, v) -> np.ndarray:
        return v

    def normalize(self, q) -> np.ndarray:
        return np.array(q, float)

    def vms_state(self, q, v):
        return np.asarray(q, float), np.asarray(v, float)

    def state_from(self, q_vms, v_vms, q_sat, v_sat):
        """This model's (q, v) for a state of VMS and satellite (the satellite follows from p)."""
        return np.array(q_vms, float), np.array(v_vms, float)

    def satellite_state(self, q, v):
        """psi(p) and the thesis's psi-dot = J_O^+ J p-dot, eq. (4.14)."""
        psi, *_, P = self._projection(q)
        return psi, P @ np.asarray(v, float)

    def satellite_states(self, Q, V) -> tuple[np.ndarray, np.ndarray]:
        """`satellite_state` of each row of (Q, V)."""
        rows = [self.satellite_state(q, v) for q, v in zip(Q, V)]
        return np.array([r[0] for r in rows]), np.array([r[1] for r in rows])


def captured_dynamics(vms: VMS, satellite: Satellite, q_vms0, q_sat0, capture: str) -> PostCapture:
    """The post-capture model of a capture model, built at the capture configuration."""
    if capture == "pinv":
        if not vms.kinematics.planar:
            raise ValueError("the thesis's pinv model is planar only")
        return PinvCapture(vms, satellite, q_vms0, q_sat0)
    return TreeCapture(vms, satellite, q_vms0, q_sat0, capture)
