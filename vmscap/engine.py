"""The engine layer: numpy in, numpy out, Pinocchio inside.

Each `Multibody` owns one Pinocchio `Model` (constant) and its `Data` (workspace), and answers
questions about it with plain arrays: mass matrix (CRBA), bias forces (RNEA), frame Jacobians,
kinetic energy, momentum, impulses. Nothing outside this module and `models.py` sees a Pinocchio
object. Hand-derived dynamics have no place here: the closed forms of the thesis's Appendix A are
test oracles only.
"""

from __future__ import annotations

import math
import os

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from .errors import UserError
from .models import SatelliteModel, VmsModel, combined_model

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
#: Threads of Pinocchio's parallel algorithms (the batches of `*_many`).
THREADS = max(1, min(os.cpu_count() or 1, 2))
#: The in-plane rows (v_x, v_y, omega_z) of a 6D twist or Jacobian.
PLANAR_ROWS = (0, 1, 5)


def yaw(rotation: np.ndarray) -> float:
    """Angle of a rotation about z, in (-pi, pi]."""
    return math.atan2(rotation[1, 0], rotation[0, 0])


def compact_index(indices) -> slice | np.ndarray:
    """A slice for contiguous ascending indices (numpy slices without copying), else the array."""
    idx = np.asarray(indices, int)
    if idx.size and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


def _columns(rows: np.ndarray) -> np.ndarray:
    """(N, n) rows as the (n, N) column-major matrix Pinocchio's batches take (a view if C-ordered)."""
    return np.ascontiguousarray(rows).T


class _Block:
    """Index a square block of a matrix by sorted coordinates, so that the upper triangle of M^-1
    (all that Pinocchio fills) stays the block's upper triangle; slices when contiguous (cheaper)."""

    def __init__(self, actuated: tuple[int, ...]):
        order = np.argsort(actuated)
        self.rows = compact_index(np.asarray(actuated, int)[order])
        self.square = (self.rows, self.rows) if isinstance(self.rows, slice) else np.ix_(self.rows, self.rows)
        self._order = None if np.all(order == np.arange(len(order))) else order
        self._back = None if self._order is None else np.argsort(order)

    def sort(self, x: np.ndarray) -> np.ndarray:
        return x if self._order is None else x[self._order]

    def unsort(self, x: np.ndarray) -> np.ndarray:
        return x if self._back is None else x[self._back]


class Multibody:
    """One Pinocchio model and its workspace, answering with numpy arrays."""

    def __init__(self, model: pin.Model, springs: dict | None = None):
        self._model = model
        self._data = model.createData()
        self._zero = np.zeros(model.nv)
        # joint springs (flexible links): generalized force -K q - D v, at rest at q = 0
        self._K, self._D = np.zeros(model.nv), np.zeros(model.nv)
        for name, (k, d) in (springs or {}).items():
            if model.existJointName(name):
                i = model.joints[model.getJointId(name)].idx_v
                self._K[i], self._D[i] = k, d
        self.has_springs = bool(np.any(self._K) or np.any(self._D))
        self._blocks: dict = {}  # actuated set -> _Block
        self._workspaces: dict = {}  # (batch size, actuated set) -> arrays of actuated_inverse_dynamics_many
        self._parallel = None  # a ModelPool, made on the first batch

    @property
    def nq(self) -> int:
        return self._model.nq

    @property
    def nv(self) -> int:
        return self._model.nv

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return tuple(self._model.names[i] for i in range(1, self._model.njoints))

    def frame_id(self, name: str) -> int:
        return self._model.getFrameId(name)

    def mass_matrix(self, q) -> np.ndarray:
        """M(q) by the composite rigid body algorithm."""
        return pin.crba(self._model, self._data, np.asarray(q, float)).copy()

    def bias(self, q, v) -> np.ndarray:
        """C(q, q-dot): Coriolis and centrifugal forces by RNEA (no gravity in space), plus the
        springs' K q + D q-dot of flexible links (eq. 4.65)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        C = pin.nonLinearEffects(self._model, self._data, q, v).copy()
        return C - self.spring_force(q, v) if self.has_springs else C

    def spring_force(self, q, v) -> np.ndarray:
        """-K q - D q-dot: the springs' generalized force (zero for rigid links); q, v one state
        or rows of states."""
        return -(self._K * np.asarray(q, float) + self._D * np.asarray(v, float))

    def elastic_energy(self, q) -> float:
        """1/2 q^T K q of the springs (eq. 4.61 for the assumed modes)."""
        q = np.asarray(q, float)
        return float(0.5 * np.sum(self._K * q * q))

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """q-ddot = M^-1 (tau - C) by the articulated body algorithm."""
        q, v, tau = np.asarray(q, float), np.asarray(v, float), np.asarray(tau, float)
        if self.has_springs:
            tau = tau + self.spring_force(q, v)
        return pin.aba(self._model, self._data, q, v, tau).copy()

    def actuated_inverse_dynamics(self, q, v, actuated: tuple[int, ...], qdd_r) -> np.ndarray:
        """Forces u on the actuated coordinates that give them the accelerations qdd_r while the
        others stay force-free: u = M~ qdd_r + C~ of eqs. (4.24)-(4.25).

        The actuated block of M^-1 is M~^-1, and ABA at u = 0 gives q-ddot_r = -M~^-1 C~; so
        (M^-1)_rr u = qdd_r - q-ddot_r(u = 0), solved by Cholesky. Pinocchio's M^-1 and ABA
        replace the Schur complement's block solves (the same numbers, fewer Python calls).
        """
        block = self._blocks.get(actuated)
        if block is None:
            block = self._blocks[actuated] = _Block(actuated)
        q, v = np.asarray(q, float), np.asarray(v, float)
        Minv = pin.computeMinverse(self._model, self._data, q)
        at_rest_force = self.spring_force(q, v) if self.has_springs else self._zero
        free = pin.aba(self._model, self._data, q, v, at_rest_force)[block.rows]
        _, u, info = dposv(Minv[block.square], block.sort(qdd_r) - free)
        if info != 0:
            raise np.linalg.LinAlgError("the actuated block of M^-1 is not positive definite")
        return block.unsort(u)

    # Many states at once: one call of Pinocchio's parallel ABA for a batch (N, nv), rows = states.

    def _pool(self):
        if self._parallel is None:
            self._parallel = pin.ModelPool(self._model, THREADS)
        return self._parallel

    def forward_dynamics_many(self, Q, V, TAU, out=None, springs: bool = True) -> np.ndarray:
        """q-ddot for each row of (Q, V, TAU), by ABA in parallel: (N, nv). springs=False leaves
        the flexible links' springs out (TAU is then the whole generalized force)."""
        out = np.empty((len(Q), self.nv)) if out is None else out
        if springs and self.has_springs:
            TAU = TAU + self.spring_force(Q, V)
        # C-ordered (N, nv) rows are Fortran-ordered (nv, N) columns for Eigen: no copies
        pin.abaInParallel(THREADS, self._pool(), _columns(Q), _columns(V), _columns(TAU), out.T)
        return out

    def actuated_inverse_dynamics_many(self, Q, V, actuated: tuple[int, ...], QDD_r) -> np.ndarray:
        """`actuated_inverse_dynamics` for each row, (N, k): the actuated block of M^-1 from ABA at
        unit forces and rest (M^-1 e_j, no bias), the free accelerations from ABA at zero force."""
        N, k = len(Q), len(actuated)
        key = (N, actuated)
        work = self._workspaces.get(key)
        if work is None:  # per state: (q, v, 0), then (q, 0, e_j) for each actuated j
            Ts = np.zeros((N, k + 1, self.nv))
            Ts[:, np.arange(1, k + 1), list(actuated)] = 1.0
            work = self._workspaces[key] = (np.empty_like(Ts), np.zeros_like(Ts), Ts.reshape(-1, self.nv),
                                        np.empty((N * (k + 1), self.nv)), list(actuated))
        Qs, Vs, Ts, out, rows = work
        Qs[:] = Q[:, None, :]
        Vs[:, 0] = V
        if self.has_springs:  # the free accelerations feel the springs; the unit columns M^-1 e_j do not
            Ts = Ts.copy()
            Ts.reshape(N, k + 1, self.nv)[:, 0] = self.spring_force(Q, V)
        A = self.forward_dynamics_many(Qs.reshape(-1, self.nv), Vs.reshape(-1, self.nv), Ts, out, springs=False)
        A = A.reshape(N, k + 1, self.nv)[:, :, rows]
        free, G = A[:, 0], A[:, 1:]  # G[i] = the actuated block of M^-1 at state i (symmetric)
        return np.linalg.solve(G, (QDD_r - free)[..., None])[..., 0]

    def generalized_jacobian(self, q, frame: int, base: slice, rows=(0, 1, 2, 3, 4, 5)) -> np.ndarray:
        """Umetani and Yoshida's generalized Jacobian J* of a free-floating system: the frame's twist
        (world axes, at its origin) per unit joint rate when the momentum is zero, the base's motion
        following from momentum conservation: A_b v_b + A_m q-dot_m = 0 with A the centroidal
        momentum matrix, so J* = J_m - J_b A_b^+ A_m. `base` indexes the base's velocity
        coordinates (the free-flyer's 6, or the planar chain's 3: rows of A that vanish there are
        consistent, hence the pseudo-inverse)."""
        q = np.asarray(q, float)
        A = pin.computeCentroidalMap(self._model, self._data, q)
        J = pin.computeFrameJacobian(self._model, self._data, q, frame, LWA)[list(rows)]
        arm = np.setdiff1d(np.arange(self.nv), np.arange(self.nv)[base])
        A_b, A_m = A[:, base], A[:, arm]
        return J[:, arm] - J[:, base] @ np.linalg.lstsq(A_b, A_m, rcond=None)[0]

    def frame_placement(self, frame: int, q) -> tuple[np.ndarray, np.ndarray]:
        """(position (3,), rotation (3, 3)) of a frame in the world."""
        pin.framesForwardKinematics(self._model, self._data, np.asarray(q, float))
        oMf = self._data.oMf[frame]
        return oMf.translation.copy(), oMf.rotation.copy()

    def frame_jacobian(self, frame: int, q, rows=PLANAR_ROWS) -> np.ndarray:
        """Rows of the frame's Jacobian, world-aligned axes at the frame's origin."""
        J = pin.computeFrameJacobian(self._model, self._data, np.asarray(q, float), frame, LWA)
        return J[list(rows)].copy()

    def frame_velocity(self, frame: int, q, v) -> np.ndarray:
        """Twist (v, omega) of the frame's origin, world-aligned axes, (6,)."""
        pin.forwardKinematics(self._model, self._data, np.asarray(q, float), np.asarray(v, float))
        return pin.getFrameVelocity(self._model, self._data, frame, LWA).vector.copy()

    def frame_drift(self, frame: int, q, v) -> np.ndarray:
        """J-dot q-dot of the frame's origin: its classical acceleration at zero q-ddot, (6,)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        pin.forwardKinematics(self._model, self._data, q, v, np.zeros(self.nv))
        return pin.getFrameClassicalAcceleration(self._model, self._data, frame, LWA).vector.copy()

    def frame_jacobian_rate(self, frame: int, q, v, rows=PLANAR_ROWS) -> np.ndarray:
        """Time derivative of `frame_jacobian` along the motion (q, v)."""
        pin.computeJointJacobiansTimeVariation(self._model, self._data, np.asarray(q, float), np.asarray(v, float))
        pin.updateFramePlacements(self._model, self._data)
        return pin.getFrameJacobianTimeVariation(self._model, self._data, frame, LWA)[list(rows)].copy()

    def kinetic_energy(self, q, v) -> float:
        return float(pin.computeKineticEnergy(self._model, self._data, np.asarray(q, float), np.asarray(v, float)))

    def momentum(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """Linear momentum (3,) and angular momentum about the world origin (3,)."""
        h = pin.computeCentroidalMomentum(self._model, self._data, np.asarray(q, float), np.asarray(v, float))
        linear = h.linear.copy()
        return linear, h.angular + np.cross(self._data.com[0], linear)

    def impulse_dynamics(self, q, v, constraint_jacobian, restitution: float) -> tuple[np.ndarray, np.ndarray]:
        """Velocity after an impulsive constraint J v+ = -e J v-, and the impulse, by Pinocchio."""
        v_after = pin.impulseDynamics(
            self._model, self._data, np.asarray(q, float), np.asarray(v, float),
            np.asarray(constraint_jacobian, float), float(restitution), 0.0,
        )
        return v_after.copy(), self._data.impulse_c.copy()


class PlanarVMS(Multibody):
    """The vehicle-manipulator system: p = (x_b, y_b, theta0, q1, q2) for the thesis's URDF."""

    def __init__(self, built: VmsModel):
        super().__init__(built.model, built.springs)
        self.built = built
        self.ee_frame = built.ee_frame

    def ee_jacobian(self, p) -> np.ndarray:
        """J (2, nv): end-effector point velocity in the plane, eq. (2.24)."""
        return self.frame_jacobian(self.ee_frame, p, rows=(0, 1))

    def ee_pose(self, p) -> np.ndarray:
        """(x, y, angle) of the end-effector frame, eq. (2.23)."""
        pos, rot = self.frame_placement(self.ee_frame, p)
        return np.array([pos[0], pos[1], yaw(rot)])

    def arm_links(self) -> list[tuple[float, float, float]]:
        """(length, mass, moment of inertia about z at the centre of mass) of each arm link: the
        bodies after the base's planar chain, a link's length the distance to the next joint (the
        last one's to the end-effector frame)."""
        model = self._model
        joints = list(range(4, model.njoints))  # after x_b, y_b, theta0
        ends = [model.jointPlacements[j].translation for j in joints[1:]]
        ends.append(model.frames[self.ee_frame].placement.translation)
        return [(float(np.linalg.norm(end)), float(model.inertias[j].mass), float(model.inertias[j].inertia[2, 2]))
                for j, end in zip(joints, ends)]

    def ee_drift(self, p, pdot) -> np.ndarray:
        """J-dot p-dot (2,): the end-effector's acceleration at zero p-ddot."""
        return self.frame_drift(self.ee_frame, p, pdot)[:2]


class Satellite(Multibody):
    """The tumbling satellite: psi = (x_O, y_O, theta_O)."""

    def __init__(self, built: SatelliteModel):
        super().__init__(built.model)
        self.built = built
        self.contact_frame = built.contact_frame
        self.mass, self.radius, self.contact_angle = built.mass, built.radius, built.contact_angle
        self._contact_inv = built.model.frames[built.contact_frame].placement.inverse()
        self.check_planar_chain()

    @property
    def inertia_z(self) -> float:
        """The satellite's moment of inertia about z at its centre of mass."""
        return float(self._model.inertias[self.built.body_joint].inertia[2, 2])

    def contact_jacobian(self, psi) -> np.ndarray:
        """J_O (2, 3): contact point velocity in the plane, eq. (2.33)."""
        return self.frame_jacobian(self.contact_frame, psi, rows=(0, 1))

    def contact_point(self, psi) -> np.ndarray:
        """Contact point in the plane, eq. (2.32)."""
        return self.frame_placement(self.contact_frame, psi)[0][:2]

    def pose_at(self, contact_position: np.ndarray, contact_rotation: np.ndarray) -> np.ndarray:
        """psi that puts the contact frame at a world placement (the end-effector's, at capture).

        Assumes the planar chain x -> y -> theta of the satellite URDF, which `check_planar_chain`
        verifies once. theta_O is returned in [0, 2 pi), as in the thesis's Table 4.2.
        """
        oMs = pin.SE3(contact_rotation, contact_position) * self._contact_inv
        return np.array([oMs.translation[0], oMs.translation[1], yaw(oMs.rotation) % (2 * math.pi)])

    def check_planar_chain(self) -> None:
        """psi = (x, y, theta) must place the satellite at translation (x, y), rotated by theta about z."""
        if self.nv != 3:
            raise UserError(f"{self.built.urdf}: the satellite URDF must have 3 joints (x_O, y_O, theta_O), it has {self.nv}")
        psi = np.array([0.3, -0.7, 1.1])
        pos, rot = self.frame_placement(self.contact_frame, psi)
        if np.linalg.norm(self.pose_at(pos, rot) - psi) > 1e-9:
            raise UserError(f"{self.built.urdf}: the satellite URDF must be a planar chain: prismatic x, prismatic y, revolute z")


class System(Multibody):
    """VMS and satellite side by side, q = (p, psi): energies, momenta, the impact's constraints."""

    def __init__(self, vms: PlanarVMS, satellite: Satellite):
        model, visual, ee, contact = combined_model(vms.built, satellite.built)
        super().__init__(model, vms.built.springs)
        self.visual = visual
        self.ee_frame, self.contact_frame = ee, contact
        self.n_vms = vms.nv

    def split(self, x) -> tuple[np.ndarray, np.ndarray]:
        x = np.asarray(x, float)
        return x[: self.n_vms], x[self.n_vms :]

    def constraint_jacobian(self, q, rows) -> np.ndarray:
        """Relative velocity of end-effector and contact frames, the given rows of (v, omega)."""
        return self.frame_jacobian(self.ee_frame, q, rows) - self.frame_jacobian(self.contact_frame, q, rows)
