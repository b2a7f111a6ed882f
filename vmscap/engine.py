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
from functools import cache
from typing import NamedTuple, Sequence

import numpy as np
import pinocchio as pin

from .errors import UserError
from .inertia import BodyInertia
from .kinematics import PLANE, JointLayout, Kinematics
from .model import SatelliteModel, VmsModel, combined_model
from .model.joints import joint_kind
from .model.limits import JointLimits, joint_limits
from .model.urdf import find_frame

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
LOCAL = pin.ReferenceFrame.LOCAL
#: The in-plane rows (v_x, v_y, omega_z) of a 6D twist or Jacobian.
PLANAR_ROWS = PLANE.twist_rows
#: All six rows (v, omega).
SPATIAL_ROWS = (0, 1, 2, 3, 4, 5)


@cache
def _dposv():
    """LAPACK's Cholesky solve from scipy, imported on the first solve (scipy.linalg alone costs
    vmscap's start-up a fifth of a second that `vmscap impact` never needs)."""
    from scipy.linalg.lapack import dposv

    return dposv


@cache
def _dgesv():
    """LAPACK's LU solve from scipy (numpy.linalg.solve's routine), imported on the first solve."""
    from scipy.linalg.lapack import dgesv

    return dgesv


def default_threads() -> int:
    """Threads of Pinocchio's parallel algorithms (the batches of `*_many`): VMSCAP_THREADS if set
    (a sweep's workers set 1: their parallelism is the processes), else up to two cores."""
    try:
        return max(1, int(os.environ.get("VMSCAP_THREADS", "")))
    except ValueError:
        return max(1, min(os.cpu_count() or 1, 2))


def joint_layout(model: pin.Model) -> JointLayout:
    """Where each joint of a Pinocchio model sits in q and v, by kind."""
    free, ball, sq, sv = [], [], [], []
    for joint in model.joints[1:]:
        kind = joint.shortname()
        if kind == "JointModelFreeFlyer":
            free.append((joint.idx_q, joint.idx_v))
        elif kind == "JointModelSpherical":
            ball.append((joint.idx_q, joint.idx_v))
        elif joint.nq == 1 and joint.nv == 1:
            sq.append(joint.idx_q)
            sv.append(joint.idx_v)
        else:
            raise UserError(f"joint {model.names[joint.id]!r} is a {joint_kind(joint)} joint: vmscap handles "
                            "free-flyer, spherical, revolute, continuous and prismatic joints")
    return JointLayout(model.nq, model.nv, tuple(free), tuple(ball), tuple(sq), tuple(sv))


_FREE_Q = ("x", "y", "z", "qx", "qy", "qz", "qw")
_FREE_V = ("vx", "vy", "vz", "wx", "wy", "wz")
_BALL_Q, _BALL_V = ("qx", "qy", "qz", "qw"), ("wx", "wy", "wz")


def cross3(a, b) -> np.ndarray:
    """a x b of two 3-vectors written out: numpy's `cross` costs tens of microseconds a call (axis
    handling), more than the dynamics, where one is taken per sample or per right-hand side."""
    a0, a1, a2 = float(a[0]), float(a[1]), float(a[2])
    b0, b1, b2 = float(b[0]), float(b[1]), float(b[2])
    return np.array([a1 * b2 - a2 * b1, a2 * b0 - a0 * b2, a0 * b1 - a1 * b0])


def yaw(rotation: np.ndarray) -> float:
    """Angle of a rotation about z, in (-pi, pi]."""
    return math.atan2(rotation[1, 0], rotation[0, 0])


def compact_index(indices) -> slice | np.ndarray:
    """A slice for contiguous ascending indices (numpy slices without copying), else the array."""
    idx = np.asarray(indices, int)
    if idx.size and np.all(np.diff(idx) == 1):
        return slice(int(idx[0]), int(idx[-1]) + 1)
    return idx


class Partition:
    """Actuated (r) and unactuated (t) index sets of n coordinates, with their block indexers
    (slices where the indices are contiguous: views, not copies)."""

    def __init__(self, n: int, actuated: Sequence[int]):
        self.n = n
        self.r = np.asarray(actuated, int)
        self.t = np.setdiff1d(np.arange(n), self.r)
        r, t = compact_index(self.r), compact_index(self.t)
        self._r, self._t = r, t
        self.rr, self.rt, self.tt, self.tr = (block_index(a, b) for a, b in ((r, r), (r, t), (t, t), (t, r)))

    def reduce(self, M: np.ndarray, C: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """M~ and C~ of eq. (4.25)."""
        if self.t.size == 0:
            return M[self.rr], C[self._r]
        M_rt = M[self.rt]
        X = spd_solve(M[self.tt], np.column_stack([M[self.tr], C[self._t]]))  # M_tt^-1 [M_tr, C_t]
        return M[self.rr] - M_rt @ X[:, :-1], C[self._r] - M_rt @ X[:, -1]

    def accelerations(self, M: np.ndarray, C: np.ndarray, qdd_r) -> tuple[np.ndarray, np.ndarray]:
        """q-ddot of every coordinate and the actuated forces u when the actuated coordinates get the
        accelerations qdd_r and the others stay force-free: q-ddot_t = -M_tt^-1 (M_tr qdd_r + C_t)
        (4.23), u = M_rr qdd_r + M_rt q-ddot_t + C_r (= M~ qdd_r + C~, eq. 4.24)."""
        qdd = np.empty(self.n)
        qdd[self._r] = qdd_r
        if self.t.size == 0:
            return qdd, M[self.rr] @ qdd_r + C[self._r]
        qdd_t = -spd_solve(M[self.tt], M[self.tr] @ qdd_r + C[self._t])
        qdd[self._t] = qdd_t
        return qdd, M[self.rr] @ qdd_r + M[self.rt] @ qdd_t + C[self._r]


def block_index(rows, cols) -> tuple:
    """An indexer of the block (rows, cols) of a matrix: a pair of slices, or np.ix_ of index
    arrays; put `slice(None)` before it for every matrix of a stack (N, n, n)."""
    if isinstance(rows, slice) and isinstance(cols, slice):
        return rows, cols
    as_array = [np.arange(i.start, i.stop) if isinstance(i, slice) else i for i in (rows, cols)]
    return np.ix_(*as_array)


def spd_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x of A x = b for a small symmetric positive definite A (its upper triangle read), by LAPACK's
    Cholesky without numpy.linalg's per-call overhead (a few times the solve itself at this size)."""
    _, x, info = _dposv()(A, b)
    if info != 0:
        raise np.linalg.LinAlgError("the matrix is not positive definite")
    return x


def lu_solve(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """x of A x = b for a small square A by LAPACK's LU with partial pivoting (dgesv, what
    numpy.linalg.solve calls, the same numbers) without numpy.linalg's per-call overhead (a 6 x 6
    solve: 1.3 us instead of 6); LinAlgError for an exactly singular A, as numpy's."""
    _, _, x, info = _dgesv()(A, b)
    if info != 0:
        raise np.linalg.LinAlgError("Singular matrix")
    return x


def reduced_dynamics(M: np.ndarray, C: np.ndarray, actuated: Sequence[int]) -> tuple[np.ndarray, np.ndarray]:
    """M~ and C~ of eq. (4.25) for the actuated indices; every other coordinate is unactuated."""
    return Partition(M.shape[0], actuated).reduce(M, C)


def _take_rows(J: np.ndarray, rows) -> np.ndarray:
    """The rows of a Jacobian Pinocchio returned (a new array, the caller's own): all six as they
    are, a subset by fancy indexing (a copy already); the inverse kinematics' hot path, where a
    second copy cost more than the Jacobian."""
    rows = tuple(rows)
    return J if rows == SPATIAL_ROWS and len(J) == 6 else J[list(rows)]


def _position_and_rotation(placement: pin.SE3) -> tuple[np.ndarray, np.ndarray]:
    """(translation (3,), rotation (3, 3)) of a placement, views of one new 4 x 4 array: a third of
    the time of the two copies through Pinocchio's accessors."""
    H = placement.homogeneous
    return H[:3, 3], H[:3, :3]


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


class BodyWrench:
    """The Newton-Euler wrench a rigid body's motion takes, about its centre of mass, in the axes of a
    frame it is fixed to: w = Y a + v x* (Y v) at the frame (Featherstone, Rigid Body Dynamics
    Algorithms, eq. 2.47; RNEA's body step), Y the body's spatial inertia there, v and a the frame's
    spatial velocity and acceleration (LOCAL); then its moment moved to the centre c, n_c = n_O - c x f.
    Its force is m a_c, its moment I_c omega-dot + omega x I_c omega.

    The one computation of the grasp wrench: the laws' affine map (`Multibody.body_wrench_map`), the
    sampled wrenches (`Multibody.body_wrench_many`) and the minimum-time search's residual
    (`detumble.optimal.GraspWrench`), in whose inner loop a call is two Pinocchio products and one
    inverse action of a placement built here once."""

    def __init__(self, inertia: pin.Inertia):
        self.inertia = inertia
        self.matrix = inertia.matrix()  # Y, what the acceleration's derivatives pass through
        c = np.asarray(inertia.lever, float)
        # n_c = n_O - c x f: a constant map of the wrench at the frame, as a matrix and as a placement
        self.to_centre = np.eye(6)
        self.to_centre[3:, :3] = -pin.skew(c)
        self._centre = pin.SE3(np.eye(3), c)

    @classmethod
    def of(cls, body: BodyInertia) -> "BodyWrench":
        """The wrench of a body given by its mass, centre and inertia about the centre (frame axes)."""
        return cls(pin.Inertia(body.mass, np.asarray(body.com, float), np.asarray(body.rotational, float)))

    def at(self, twist: pin.Motion, acceleration: pin.Motion) -> pin.Force:
        """The wrench (force; moment about the centre of mass), frame axes, at the frame's motion."""
        return self._centre.actInv(self.inertia * acceleration + self.inertia.vxiv(twist))


class FrameTerms(NamedTuple):
    """A body's M and C at a state, and one frame's placement, world-aligned Jacobian (6, nv), its
    time derivative, twist (v, omega) and drift J-dot q-dot (6,)."""

    M: np.ndarray
    C: np.ndarray
    position: np.ndarray
    rotation: np.ndarray
    jacobian: np.ndarray
    jacobian_rate: np.ndarray
    twist: np.ndarray
    drift: np.ndarray


class Multibody:
    """One Pinocchio model and its workspace, answering with numpy arrays."""

    def __init__(self, model: pin.Model, springs: dict | None = None, threads: int | None = None):
        self._model = model
        self._data = model.createData()
        self.layout = joint_layout(model)
        self.threads = threads or default_threads()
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
    def pinocchio_model(self):
        """The Pinocchio model, for Pinocchio-aware consumers (meshcat's visualizer)."""
        return self._model

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(self._model.names[i] for i in range(1, self._model.njoints))

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        """One name per configuration coordinate: a one-degree-of-freedom joint's name, a
        free-flyer's `name_x ... name_qw`, a ball's `name_qx ... name_qw`."""
        return self._names(_FREE_Q, _BALL_Q)

    @property
    def velocity_names(self) -> tuple[str, ...]:
        """One name per velocity coordinate: a joint's name, a free-flyer's `name_vx ... name_wz`,
        a ball's `name_wx ... name_wz`."""
        return self._names(_FREE_V, _BALL_V)

    def _names(self, free, ball) -> tuple[str, ...]:
        out = []
        for joint in self._model.joints[1:]:
            name, kind = self._model.names[joint.id], joint.shortname()
            parts = free if kind == "JointModelFreeFlyer" else ball if kind == "JointModelSpherical" else None
            out += [name] if parts is None else [f"{name}_{c}" for c in parts]
        return tuple(out)

    def joint_index(self, name: str) -> tuple[int, int]:
        """(index in q, index in v) of a one-degree-of-freedom joint."""
        if not self._model.existJointName(name):
            raise KeyError(name)
        joint = self._model.joints[self._model.getJointId(name)]
        if joint.nv != 1:
            raise KeyError(f"{name} is not a one-degree-of-freedom joint")
        return joint.idx_q, joint.idx_v

    def frame_id(self, name: str) -> int:
        """The frame a name means (a link before its joint's frame of the same name)."""
        frame = find_frame(self._model, name)
        if frame is None:
            raise KeyError(name)
        return frame

    def configuration_rate(self, q, v) -> np.ndarray:
        """q-dot = T(q) v (v itself without quaternions); one state or rows of states."""
        return self.layout.configuration_rate(q, v)

    def normalize(self, q) -> np.ndarray:
        return self.layout.normalize(q)

    def world_velocity(self, q, v) -> np.ndarray:
        """v with free-flyers' LOCAL velocities as world-axis twists of their origin."""
        return self.layout.world_velocity(q, v)

    def local_velocity(self, q, w) -> np.ndarray:
        return self.layout.local_velocity(q, w)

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
        u, _, _, block = self._actuated(q, v, actuated, qdd_r)
        return block.unsort(u)

    def actuated_forward_dynamics(self, q, v, actuated: tuple[int, ...], qdd_r) -> np.ndarray:
        """q-ddot of every coordinate when the actuated ones get the accelerations qdd_r and the
        others stay force-free (an exact computed-torque law's closed loop, eq. 4.31): the force-free
        accelerations plus M^-1's actuated columns times the u of `actuated_inverse_dynamics`."""
        u, Minv, free, block = self._actuated(q, v, actuated, qdd_r)
        return free + Minv[:, block.rows] @ u

    def _actuated(self, q, v, actuated: tuple[int, ...], qdd_r):
        """u (in the block's sorted order), M^-1, the force-free accelerations and the block."""
        block = self._blocks.get(actuated)
        if block is None:
            block = self._blocks[actuated] = _Block(actuated)
        q, v = np.asarray(q, float), np.asarray(v, float)
        # Pinocchio's Python M^-1 is the whole symmetric matrix (the C++ fills the upper triangle)
        Minv = pin.computeMinverse(self._model, self._data, q)
        at_rest_force = self.spring_force(q, v) if self.has_springs else self._zero
        free = pin.aba(self._model, self._data, q, v, at_rest_force)
        try:
            u = spd_solve(Minv[block.square], block.sort(qdd_r) - free[block.rows])
        except np.linalg.LinAlgError:
            raise np.linalg.LinAlgError("the actuated block of M^-1 is not positive definite") from None
        return u, Minv, free, block

    # Many states at once: one call of Pinocchio's parallel ABA for a batch (N, nv), rows = states.

    def _pool(self):
        if self._parallel is None:
            self._parallel = pin.ModelPool(self._model, self.threads)
        return self._parallel

    def forward_dynamics_many(self, Q, V, TAU, out=None, springs: bool = True) -> np.ndarray:
        """q-ddot for each row of (Q, V, TAU), by ABA in parallel: (N, nv). springs=False leaves
        the flexible links' springs out (TAU is then the whole generalized force)."""
        out = np.empty((len(Q), self.nv)) if out is None else out
        if springs and self.has_springs:
            TAU = TAU + self.spring_force(Q, V)
        # C-ordered (N, nv) rows are Fortran-ordered (nv, N) columns for Eigen: no copies
        pin.abaInParallel(self.threads, self._pool(), _columns(Q), _columns(V), _columns(TAU), out.T)
        return out

    def actuated_inverse_dynamics_many(self, Q, V, actuated: tuple[int, ...], QDD_r) -> np.ndarray:
        """`actuated_inverse_dynamics` for each row, (N, k): the actuated block of M^-1 from ABA at
        unit forces and rest (M^-1 e_j, no bias), the free accelerations from ABA at zero force."""
        N, k = len(Q), len(actuated)
        key = (N, actuated)
        work = self._workspaces.get(key)
        if work is None:  # per state: (q, v, 0), then (q, 0, e_j) for each actuated j
            units = np.zeros((N, k + 1, self.nv))
            units[:, np.arange(1, k + 1), list(actuated)] = 1.0
            work = self._workspaces[key] = (np.empty((N, k + 1, self.nq)), np.zeros_like(units),
                                            units.reshape(-1, self.nv), np.empty((N * (k + 1), self.nv)), list(actuated))
        Qs, Vs, Ts, out, rows = work
        Qs[:] = Q[:, None, :]
        Vs[:, 0] = V
        if self.has_springs:  # the free accelerations feel the springs; the unit columns M^-1 e_j do not
            Ts = Ts.copy()
            Ts.reshape(N, k + 1, self.nv)[:, 0] = self.spring_force(Q, V)
        A = self.forward_dynamics_many(Qs.reshape(-1, self.nq), Vs.reshape(-1, self.nv), Ts, out, springs=False)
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
        return _position_and_rotation(self._data.oMf[frame])

    def frame_jacobian(self, frame: int, q, rows=PLANAR_ROWS) -> np.ndarray:
        """Rows of the frame's Jacobian, world-aligned axes at the frame's origin."""
        J = pin.computeFrameJacobian(self._model, self._data, np.asarray(q, float), frame, LWA)
        return _take_rows(J, rows)

    def frame_placement_and_jacobian(self, frame: int, q, rows=PLANAR_ROWS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(`frame_placement`, `frame_jacobian`) from one pass of Pinocchio's kinematics (the
        Jacobian's pass places the frame too): what a Newton step of inverse kinematics needs."""
        J = pin.computeFrameJacobian(self._model, self._data, np.asarray(q, float), frame, LWA)
        return (*_position_and_rotation(self._data.oMf[frame]), _take_rows(J, rows))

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

    def frame_terms(self, frame: int, q, v) -> "FrameTerms":
        """Everything the thesis's pinv model (4.19) asks of a body at one state, in one pass of
        Pinocchio: M, C, and the frame's placement, world-aligned Jacobian, its time derivative,
        twist and drift (the classical acceleration at zero q-ddot, J-dot q-dot)."""
        position, rotation, J, dJ = self._frame_kinematics(frame, q, v)
        return FrameTerms(self.mass_matrix(q), self.bias(q, v), position, rotation, J, dJ, J @ v, dJ @ v)

    def _frame_kinematics(self, frame: int, q, v):
        """The frame's position, rotation, world-aligned Jacobian and its time derivative, in one
        pass of Pinocchio over this model's own coordinates."""
        model, data = self._model, self._data
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.updateFramePlacements(model, data)
        J = pin.getFrameJacobian(model, data, frame, LWA)
        dJ = pin.getFrameJacobianTimeVariation(model, data, frame, LWA)
        oMf = data.oMf[frame]
        return oMf.translation.copy(), oMf.rotation.copy(), J, dJ

    def kinetic_energy(self, q, v) -> float:
        return float(pin.computeKineticEnergy(self._model, self._data, np.asarray(q, float), np.asarray(v, float)))

    def momentum(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """Linear momentum (3,) and angular momentum about the world origin (3,)."""
        h = pin.computeCentroidalMomentum(self._model, self._data, np.asarray(q, float), np.asarray(v, float))
        linear = h.linear.copy()
        return linear, h.angular + np.cross(self._data.com[0], linear)

    def centroidal_angular_momentum(self, q, v) -> np.ndarray:
        """Angular momentum about the system's centre of mass (3,), world axes: what internal torques
        (joints, wheels) redistribute but cannot change, whatever the system's drift."""
        return pin.computeCentroidalMomentum(self._model, self._data, np.asarray(q, float),
                                             np.asarray(v, float)).angular.copy()

    def energy_and_momenta_many(self, Q, V) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Kinetic energy (N,), linear momentum (N, 3) and angular momentum about the world origin
        (N, 3) of each row of (Q, V): one forward pass per state serves all three."""
        model, data = self._model, self._data
        Q, V = np.asarray(Q, float), np.asarray(V, float)
        n = len(Q)
        energy, linear, angular, com = np.empty(n), np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
        for i in range(n):
            h = pin.computeCentroidalMomentum(model, data, Q[i], V[i])  # forward kinematics, com, h_G
            energy[i] = pin.computeKineticEnergy(model, data)  # from that pass's velocities
            linear[i], angular[i], com[i] = h.linear, h.angular, data.com[0]
        return energy, linear, angular + np.cross(com, linear)

    def frame_motion_many(self, frame: int, Q, V) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """A frame's world position (N, 3), rotation (N, 3, 3) and twist (v, omega) of its origin in
        world axes (N, 6) at each row of (Q, V), from one forward pass per state."""
        model, data = self._model, self._data
        Q, V = np.asarray(Q, float), np.asarray(V, float)
        n = len(Q)
        position, rotation, twist = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 6))
        for i in range(n):
            pin.forwardKinematics(model, data, Q[i], V[i])
            oMf = pin.updateFramePlacement(model, data, frame)
            position[i], rotation[i] = oMf.translation, oMf.rotation
            twist[i] = pin.getFrameVelocity(model, data, frame, LWA).vector
        return position, rotation, twist

    def body_wrench_map(self, frame: int, body: BodyInertia | BodyWrench, q, v) -> tuple[np.ndarray, np.ndarray]:
        """(W (6, nv), w0 (6,)) with w = W q-ddot + w0 the Newton-Euler wrench on a body rigidly
        attached at `frame` (`body` its inertia in that frame, or its `BodyWrench` built once by a
        caller that asks at every step): the force m a_c and the moment
        I omega-dot + omega x I omega about its centre of mass, world axes (`BodyWrench`), affine
        in the accelerations through the frame's a = J q-ddot + a_drift: w0 is the wrench at the
        drift, W the map of Y J q-ddot; both turned into world axes."""
        model, data = self._model, self._data
        q, v = np.asarray(q, float), np.asarray(v, float)
        pin.forwardKinematics(model, data, q, v, np.zeros(self.nv))
        oMf = pin.updateFramePlacement(model, data, frame)
        J = pin.computeFrameJacobian(model, data, q, frame, LOCAL)
        twist = pin.getFrameVelocity(model, data, frame, LOCAL)
        drift = pin.getFrameAcceleration(model, data, frame, LOCAL)
        wrench = body if isinstance(body, BodyWrench) else BodyWrench.of(body)
        R6 = np.zeros((6, 6))  # frame axes -> world axes, force and moment alike
        R6[:3, :3] = R6[3:, 3:] = oMf.rotation
        return R6 @ wrench.to_centre @ wrench.matrix @ J, R6 @ wrench.at(twist, drift).vector

    def body_wrench_many(self, frame: int, body: BodyInertia, Q, V, A) -> np.ndarray:
        """`body_wrench_map` applied to the accelerations: (N, 6) wrenches (force; moment about the
        body's centre of mass; world axes) at the rows of (Q, V, A)."""
        model, data = self._model, self._data
        joint = model.frames[frame].parentJoint
        # the body's inertia in its joint's frame: the joint's own velocity and acceleration serve
        wrench = BodyWrench(model.frames[frame].placement.act(BodyWrench.of(body).inertia))
        out = np.empty((len(Q), 6))
        for i, (q, v, a) in enumerate(zip(Q, V, A)):
            # the same Newton-Euler step with the accelerations in: one forward pass, no matrices
            pin.forwardKinematics(model, data, q, v, a)
            f = wrench.at(data.v[joint], data.a[joint])  # about the centre, the joint's axes
            R = data.oMi[joint].rotation
            out[i, :3] = R @ f.linear
            out[i, 3:] = R @ f.angular
        return out

    def impulse_dynamics(self, q, v, constraint_jacobian, restitution: float) -> tuple[np.ndarray, np.ndarray]:
        """Velocity after an impulsive constraint J v+ = -e J v-, and the impulse, by Pinocchio."""
        v_after = pin.impulseDynamics(
            self._model, self._data, np.asarray(q, float), np.asarray(v, float),
            np.asarray(constraint_jacobian, float), float(restitution), 0.0,
        )
        return v_after.copy(), self._data.impulse_c.copy()


def _base_joints(model: pin.Model) -> int:
    """How many joints, from the root, carry the spacecraft: a free-flyer, or the plane's chain up
    to its first body with mass (x_b and y_b move massless links, theta0 the base)."""
    if model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer":
        return 1
    for j in range(1, model.njoints):
        if model.inertias[j].mass > 0:
            return j
    return model.njoints - 1


class VMS(Multibody):
    """The vehicle-manipulator system: the spacecraft base (the plane's x_b, y_b, theta0 chain, or a
    free-flyer) and the arm's joints. In the plane q = p = (x_b, y_b, theta0, q1, q2) for the
    thesis's URDF."""

    def __init__(self, built: VmsModel, kinematics: Kinematics = PLANE):
        super().__init__(built.model, built.springs)
        self.built = built
        self.kinematics = kinematics
        self.ee_frame = built.ee_frame
        last = self._model.joints[_base_joints(self._model)]
        #: the base's coordinates in v and in q
        self.base_v = slice(0, last.idx_v + last.nv)
        self.base_q = slice(0, last.idx_q + last.nq)
        self._limits: dict = {}  # names (None: the arm's) -> JointLimits

    @property
    def total_mass(self) -> float:
        return float(sum(self._model.inertias[j].mass for j in range(self._model.njoints)))

    @property
    def base_names(self) -> tuple[str, ...]:
        return self.velocity_names[self.base_v]

    @property
    def arm_joints(self) -> tuple[str, ...]:
        """The arm's joints (one degree of freedom each, after the base; elastic coordinates out)."""
        return tuple(n for n in self.velocity_names[self.base_v.stop:] if n not in self.built.elastic)

    def reference_configuration(self) -> np.ndarray:
        """The robot's reference configuration (robot-data's q0 for the arm; the neutral elsewhere),
        within the URDF's position limits: robot-data's q0 is a posture, not a checked one (Kinova's
        puts joint 3 at -pi/2, below its 0.33 rad limit), and a start beyond a limit is refused."""
        q = pin.neutral(self._model)
        if self.built.reference is not None:
            arm = slice(self.base_q.stop, self._model.nq)
            q[arm] = np.clip(self.built.reference, self._model.lowerPositionLimit[arm],
                             self._model.upperPositionLimit[arm])
        return q

    def ee_jacobian(self, p) -> np.ndarray:
        """The end-effector point's velocity per coordinate rate: (2, nv) in the plane, eq. (2.24)."""
        return self.frame_jacobian(self.ee_frame, p, rows=(0, 1) if self.kinematics.planar else (0, 1, 2))

    def ee_pose(self, p) -> np.ndarray:
        """The end-effector frame's pose coordinates: (x, y, angle) in the plane, eq. (2.23)."""
        pos, rot = self.frame_placement(self.ee_frame, p)
        return self.kinematics.pose(pos, rot)

    def arm_links(self) -> list[tuple[float, float, float]]:
        """(length, mass, moment of inertia about z at the centre of mass) of each planar arm link:
        the bodies after the base, a link's length the distance to the next joint (the last one's
        to the end-effector frame)."""
        model = self._model
        joints = list(range(_base_joints(model) + 1, model.njoints))
        ends = [model.jointPlacements[j].translation for j in joints[1:]]
        ends.append(model.frames[self.ee_frame].placement.translation)
        return [(float(np.linalg.norm(end)), float(model.inertias[j].mass), float(model.inertias[j].inertia[2, 2]))
                for j, end in zip(joints, ends)]

    def ee_drift(self, p, pdot) -> np.ndarray:
        """J-dot p-dot (2,): the end-effector's acceleration at zero p-ddot (the plane)."""
        return self.frame_drift(self.ee_frame, p, pdot)[:2]

    def base_twist(self, q, v) -> np.ndarray:
        """The base frame's world-axis twist at its origin, the kinematics' rows."""
        return self.world_velocity(q, v)[self.base_v]

    def generalized_jacobian_at(self, q) -> np.ndarray:
        """Umetani-Yoshida's generalized Jacobian of the end-effector, the kinematics' rows."""
        return self.generalized_jacobian(q, self.ee_frame, self.base_v, self.kinematics.twist_rows)

    def joint_limits(self, names=None) -> JointLimits:
        """The position, velocity and effort limits (`model.limits`; inf where none) of the named
        one-degree-of-freedom joints (default: the arm's)."""
        key = None if names is None else tuple(names)
        if key not in self._limits:  # Pinocchio's lookups cost ~1 ms; every controller asks
            self._limits[key] = joint_limits(self._model, self.arm_joints if names is None else names)
        return self._limits[key]


class Satellite(Multibody):
    """The tumbling satellite: psi = (x_O, y_O, theta_O) in the plane, a free-flyer's pose in space."""

    def __init__(self, built: SatelliteModel, kinematics: Kinematics = PLANE):
        super().__init__(built.model)
        self.built = built
        self.kinematics = kinematics
        self.contact_frame = built.contact_frame
        self.radius, self.contact_angle = built.radius, built.contact_angle
        self._contact_inv = built.model.frames[built.contact_frame].placement.inverse()
        if kinematics.planar:
            self.check_planar_chain()

    @property
    def mass(self) -> float:
        return self.built.mass

    @property
    def inertia(self) -> BodyInertia:
        return self.built.inertia

    @property
    def inertia_z(self) -> float:
        """The satellite's moment of inertia about z at its centre of mass."""
        return float(self.inertia.rotational[2, 2])

    def same_shape(self, other: "Satellite") -> bool:
        """Whether `other` is this satellite but for its inertia (a controller's guess): the same
        joints, frames and contact frame, placed alike."""
        a, b = self._model, other._model
        return (a.nq == b.nq and a.njoints == b.njoints and a.nframes == b.nframes
                and self.contact_frame == other.contact_frame and self.kinematics == other.kinematics
                and all(x.isApprox(y) for x, y in zip(a.jointPlacements, b.jointPlacements))
                and all(f.placement.isApprox(g.placement) for f, g in zip(a.frames, b.frames)))

    def contact_jacobian(self, psi) -> np.ndarray:
        """J_O: the contact point's velocity per coordinate rate, (2, 3) in the plane, eq. (2.33)."""
        return self.frame_jacobian(self.contact_frame, psi, rows=(0, 1) if self.kinematics.planar else (0, 1, 2))

    def contact_point(self, psi) -> np.ndarray:
        """Contact point in the world (the plane's (x, y), eq. 2.32)."""
        point = self.frame_placement(self.contact_frame, psi)[0]
        return point[:2] if self.kinematics.planar else point

    def pose_at(self, contact_position: np.ndarray, contact_rotation: np.ndarray) -> np.ndarray:
        """The satellite's configuration that puts its contact frame at a world placement (the
        end-effector's, at capture). In the plane theta_O is returned in [0, 2 pi), as in the
        thesis's Table 4.2."""
        oMs = pin.SE3(contact_rotation, contact_position) * self._contact_inv
        pose = self.kinematics.pose(oMs.translation, oMs.rotation)
        if self.kinematics.planar:
            pose[2] %= 2 * math.pi
        return pose

    def twist(self, psi, psidot) -> np.ndarray:
        """The satellite frame's world-axis twist at its origin (the kinematics' rows)."""
        return self.world_velocity(psi, psidot)

    def check_planar_chain(self) -> None:
        """psi = (x, y, theta) must place the satellite at translation (x, y), rotated by theta about z."""
        if self.nv != 3:
            raise UserError(f"{self.built.urdf}: the satellite URDF must have 3 joints (x_O, y_O, theta_O), it has {self.nv}")
        psi = np.array([0.3, -0.7, 1.1])
        pos, rot = self.frame_placement(self.contact_frame, psi)
        if np.linalg.norm(self.pose_at(pos, rot) - psi) > 1e-9:
            raise UserError(f"{self.built.urdf}: the satellite URDF must be a planar chain: prismatic x, prismatic y, revolute z")


class System(Multibody):
    """VMS and satellite side by side, q = (q_vms, q_sat): energies, momenta, the impact's constraints."""

    def __init__(self, vms: VMS, satellite: Satellite):
        model, visual, ee, contact = combined_model(vms.built, satellite.built)
        super().__init__(model, vms.built.springs)
        self.visual = visual
        self.kinematics = vms.kinematics
        self.ee_frame, self.contact_frame = ee, contact
        self.n_vms, self.nq_vms = vms.nv, vms.nq
        self.base_v = vms.base_v

    def split(self, x) -> tuple[np.ndarray, np.ndarray]:
        """(VMS part, satellite part) of a velocity."""
        x = np.asarray(x, float)
        return x[..., : self.n_vms], x[..., self.n_vms:]

    def split_configuration(self, q) -> tuple[np.ndarray, np.ndarray]:
        q = np.asarray(q, float)
        return q[..., : self.nq_vms], q[..., self.nq_vms:]

    def constraint_jacobian(self, q, rows) -> np.ndarray:
        """Relative velocity of end-effector and contact frames, the given rows of (v, omega)."""
        return self.frame_jacobian(self.ee_frame, q, rows) - self.frame_jacobian(self.contact_frame, q, rows)
