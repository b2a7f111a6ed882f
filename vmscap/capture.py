"""Post-capture dynamics, one class per capture model: M(q) q-ddot + C(q, q-dot) = tau.

After the impact the arm and the satellite move as one system. Each model here says what its
coordinates q are, gives M and C in them, and maps (q, q-dot) back to the VMS's (p, p-dot) and the
satellite's (psi, psi-dot) for output.

- `PinvCapture` (the thesis, eqs. 4.14-4.19, 4.21): q = p. The satellite's pose is tied to the
  end-effector, theta_O = theta_EE + pi - gamma (4.21), and its velocity is psi-dot = J_O^+ J p-dot
  (4.14). M' and C' follow (4.19).
- `TreeCapture` for ``weld`` (q = p) and ``hinge`` (q = (p, phi)): the satellite is a body of one
  Pinocchio tree (see `models.captured_tree`), whose M is the constrained system's.
"""

from __future__ import annotations

import numpy as np

from .control import reduced_dynamics
from .engine import PlanarVMS, Satellite, yaw
from .impact import ImpactResult
from .reduced import captured_multibody


def _pinv_rate(A: np.ndarray, A_dot: np.ndarray) -> np.ndarray:
    """d/dt of A^+ = A^T (A A^T)^-1 for A of full row rank."""
    AAt_inv = np.linalg.inv(A @ A.T)
    A_pinv = A.T @ AAt_inv
    return -A_pinv @ A_dot @ A_pinv + (np.eye(A.shape[1]) - A_pinv @ A) @ A_dot.T @ AAt_inv


class PinvCapture:
    """The thesis's post-capture model, eq. (4.19): M' = M + P^T M_O P, P = J_O^+ J, with the
    satellite's orientation tied to the end-effector by eq. (4.21)."""

    capture = "pinv"

    def __init__(self, vms: PlanarVMS, satellite: Satellite, p0, psi0):
        self.vms, self.satellite = vms, satellite
        self.coordinate_names = vms.coordinate_names
        self.nv = vms.nv
        # The satellite's contact frame keeps the orientation it had relative to the end-effector
        # at capture (the identity when theta_O comes from eq. 4.20).
        _, ee_rot = vms.frame_placement(vms.ee_frame, p0)
        _, c_rot = satellite.frame_placement(satellite.contact_frame, psi0)
        self._offset = ee_rot.T @ c_rot

    def initial_state(self, hit: ImpactResult) -> tuple[np.ndarray, np.ndarray]:
        return hit.vms_position.copy(), hit.vms_velocity.copy()

    def satellite_pose(self, p) -> np.ndarray:
        """psi(p): the contact point on the end-effector, theta_O by eq. (4.21)."""
        pos, rot = self.vms.frame_placement(self.vms.ee_frame, p)
        return self.satellite.pose_at(pos, rot @ self._offset)

    def _projection(self, p):
        """psi(p), J, J_O, J_O^+ and P = J_O^+ J of eq. (4.9) at a configuration."""
        psi = self.satellite_pose(p)
        J = self.vms.ee_jacobian(p)
        J_O = self.satellite.contact_jacobian(psi)
        J_O_pinv = J_O.T @ np.linalg.inv(J_O @ J_O.T)  # J_O has full row rank: its rows are [I | s]
        return psi, J, J_O, J_O_pinv, J_O_pinv @ J

    def dynamics(self, p, pdot) -> tuple[np.ndarray, np.ndarray]:
        """M' and C' of eq. (4.19) together:
        M' = M + P^T M_O P,  C' = C + P^T M_O (d/dt(J_O^+) J p-dot + J_O^+ J-dot p-dot) + J^T J_O^+T C_O."""
        p, pdot = np.asarray(p, float), np.asarray(pdot, float)
        psi, J, J_O, J_O_pinv, P = self._projection(p)
        M_O = self.satellite.mass_matrix(psi)
        psidot = self._tied_satellite_velocity(p, pdot, psi)
        J_O_dot = self.satellite.frame_jacobian_rate(self.satellite.contact_frame, psi, psidot, rows=(0, 1))
        drift = _pinv_rate(J_O, J_O_dot) @ J @ pdot + J_O_pinv @ self.vms.ee_drift(p, pdot)
        M = self.vms.mass_matrix(p) + P.T @ M_O @ P
        C = self.vms.bias(p, pdot) + P.T @ (M_O @ drift + self.satellite.bias(psi, psidot))
        return M, C

    def mass_matrix(self, p) -> np.ndarray:
        psi, *_, P = self._projection(p)
        return self.vms.mass_matrix(p) + P.T @ self.satellite.mass_matrix(psi) @ P

    def bias(self, p, pdot) -> np.ndarray:
        return self.dynamics(p, pdot)[1]

    def forward_dynamics(self, p, pdot, tau) -> np.ndarray:
        M, C = self.dynamics(p, pdot)
        return np.linalg.solve(M, tau - C)

    def actuated_inverse_dynamics(self, p, pdot, actuated, qdd_r) -> np.ndarray:
        """u = M~ qdd_r + C~ on the actuated coordinates, the others force-free (4.24)-(4.25)."""
        M_r, C_r = reduced_dynamics(*self.dynamics(p, pdot), actuated)
        return M_r @ qdd_r + C_r

    def _tied_satellite_velocity(self, p, pdot, psi) -> np.ndarray:
        """Time derivative of psi(p) under the tie (4.21): the satellite moves rigidly with the
        end-effector frame. This is what J_O's time derivative needs; it differs from (4.14)."""
        twist = self.vms.frame_velocity(self.vms.ee_frame, p, pdot)
        ee = self.vms.ee_pose(p)
        omega = twist[5]
        rel = psi[:2] - ee[:2]
        return np.array([twist[0] - omega * rel[1], twist[1] + omega * rel[0], omega])

    def vms_state(self, q, v):
        return np.asarray(q, float), np.asarray(v, float)

    def state_from(self, p, pdot, psi, psidot):
        """This model's (q, v) for a state of VMS and satellite (the satellite follows from p)."""
        return np.asarray(p, float), np.asarray(pdot, float)

    def satellite_state(self, q, v):
        """psi(p) and the thesis's psi-dot = J_O^+ J p-dot, eq. (4.14)."""
        psi, *_, P = self._projection(q)
        return psi, P @ np.asarray(v, float)


class TreeCapture:
    """``weld`` or ``hinge``: the captured satellite as a body of one Pinocchio tree."""

    def __init__(self, vms: PlanarVMS, satellite: Satellite, p0, psi0, capture: str):
        # the tree in the VMS's coordinates: reduced ones if it has them (flexible links, `vmscap.reduced`)
        self.tree, frame = captured_multibody(vms, satellite, p0, psi0, capture)
        self.capture = capture
        self.vms = vms
        self._frame = frame
        self._n = vms.nv
        self.coordinate_names = self.tree.coordinate_names
        self.nv = self.tree.nv
        # phi = (theta_O - theta_EE) - (its value at capture), for the hinge's coordinate
        self._spin_offset = float(psi0[2]) - vms.ee_pose(p0)[2]

    def initial_state(self, hit: ImpactResult) -> tuple[np.ndarray, np.ndarray]:
        q, v = hit.vms_position.copy(), hit.vms_velocity.copy()
        if self.capture == "hinge":
            spin = hit.satellite_velocity[2] - self.vms.frame_velocity(self.vms.ee_frame, q, v)[5]
            q, v = np.append(q, 0.0), np.append(v, spin)
        return q, v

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

    def vms_state(self, q, v):
        return np.asarray(q, float)[: self._n], np.asarray(v, float)[: self._n]

    def state_from(self, p, pdot, psi, psidot):
        """This model's (q, v) for a state of VMS and satellite: p, and for the hinge phi."""
        q, v = np.asarray(p, float), np.asarray(pdot, float)
        if self.capture != "hinge":
            return q, v
        ee_angle = self.vms.ee_pose(q)[2]
        phi = (psi[2] - ee_angle - self._spin_offset + np.pi) % (2 * np.pi) - np.pi
        spin = psidot[2] - self.vms.frame_velocity(self.vms.ee_frame, q, v)[5]
        return np.append(q, phi), np.append(v, spin)

    def satellite_state(self, q, v):
        pos, rot = self.tree.frame_placement(self._frame, q)
        twist = self.tree.frame_velocity(self._frame, q, v)
        return np.array([pos[0], pos[1], yaw(rot)]), twist[[0, 1, 5]]


def captured_dynamics(vms: PlanarVMS, satellite: Satellite, p0, psi0, capture: str):
    """The post-capture model of a capture model, built at the capture configuration (p0, psi0)."""
    if capture == "pinv":
        return PinvCapture(vms, satellite, p0, psi0)
    return TreeCapture(vms, satellite, p0, psi0, capture)
