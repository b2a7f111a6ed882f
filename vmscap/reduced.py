"""A multibody constrained to a linear subspace of its coordinates: q = T r, v = T r-dot, T constant.

The flexible links' full-coupling assumed-modes model (`vmscap.flexible`) is a fine segments chain
(N rigid pieces per link, `vmscap.segments`) whose pieces' relative angles follow the links' mode
shapes: the rigid coordinates pass through T, each link's piece angles are linear in its modal
coordinates. A constant T is an ideal holonomic constraint, so the reduced system is exactly
Lagrangian (d'Alembert: the constraint forces do no work on admissible motions):

    M_r(r) = T^T M(T r) T,   h_r(r, r-dot) = T^T C(T r, T r-dot) + K_r r + D_r r-dot,

with M and C from Pinocchio's CRBA and RNEA of the full chain, and the springs K_r, D_r acting on
the reduced coordinates (the modal stiffness (4.61) per mode). Jacobians are J T, velocities,
energies and momenta those of the full chain at (T r, T r-dot). Pinocchio cannot apply T inside
ABA, its M^-1 or `impulseDynamics` (its mimic joints express a single coordinate per joint, cost
O((N n)^2) in CRBA and are refused by ABA), so forward dynamics and impulses solve the small
projected systems in numpy: a Cholesky factorisation of M_r, the KKT system of an impact.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .derivatives import ElasticMultibody
from .engine import LWA, VMS, FrameTerms, Multibody, Partition, System
from .kinematics import PLANE, JointLayout
from .model import captured_tree
from .reduction import Reduction

WORLD = pin.Convention.WORLD


class Reduced(Multibody):
    """A `Multibody` in the reduced coordinates r of a `Reduction` (the module's docstring).

    The springs {reduced coordinate: (stiffness, damping)} act on r. Every method of `Multibody`
    answers in r; the full chain's coordinates never leave this class."""

    def __init__(self, model: pin.Model, reduction: Reduction, springs: dict | None = None):
        super().__init__(model)
        self._reduce(reduction, springs)

    def _reduce(self, reduction: Reduction, springs: dict | None) -> None:
        full_names = super().coordinate_names
        if reduction.T.shape[0] != super().nv:
            reduction = reduction.extended(full_names)
        self.reduction = reduction
        self._T = np.ascontiguousarray(reduction.T)
        self._Tt = np.ascontiguousarray(reduction.T.T)
        self._Kr, self._Dr = np.zeros(len(reduction.names)), np.zeros(len(reduction.names))
        for name, (k, d) in (springs or {}).items():
            if name in reduction.names:
                i = reduction.names.index(name)
                self._Kr[i], self._Dr[i] = k, d
        self.has_springs = bool(np.any(self._Kr) or np.any(self._Dr))
        n = len(reduction.names)
        self.layout = JointLayout(n, n, (), (), tuple(range(n)), tuple(range(n)))  # planar: q-dot = r-dot
        self._last: tuple | None = None  # (q, v, M_r, h_r) of the last state asked
        self._partitions: dict = {}  # actuated set -> engine.Partition

    # --- the map --------------------------------------------------------------------------------

    def full(self, r) -> np.ndarray:
        """T r: the full chain's coordinates (or velocities) of reduced ones; rows of states too."""
        return np.asarray(r, float) @ self._T.T

    @property
    def nq(self) -> int:
        return self._T.shape[1]

    @property
    def nv(self) -> int:
        return self._T.shape[1]

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return self.reduction.names

    @property
    def velocity_names(self) -> tuple[str, ...]:
        return self.reduction.names

    def joint_index(self, name: str) -> tuple[int, int]:
        """A rigid joint's (or an elastic coordinate's) index in r (q and v alike)."""
        if name not in self.reduction.names:
            raise KeyError(name)
        i = self.reduction.names.index(name)
        return i, i

    # --- dynamics -------------------------------------------------------------------------------

    def mass_matrix(self, q) -> np.ndarray:
        """M_r = T^T M(T r) T, M by the CRBA of the full chain (its WORLD variant: the same M,
        fewer operations on a long chain)."""
        return self._Tt @ pin.crba(self._model, self._data, self._T @ np.asarray(q, float), WORLD) @ self._T

    def bias(self, q, v) -> np.ndarray:
        """h_r = T^T C(T r, T r-dot) + K_r r + D_r r-dot (C by RNEA; eq. 4.65 in reduced coordinates)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        C = pin.nonLinearEffects(self._model, self._data, self._T @ q, self._T @ v)
        return self._Tt @ C + self._Kr * q + self._Dr * v

    def spring_force(self, q, v) -> np.ndarray:
        return -(self._Kr * np.asarray(q, float) + self._Dr * np.asarray(v, float))

    def elastic_energy(self, q) -> float:
        """1/2 r^T K_r r (eq. 4.61 for the modal stiffness)."""
        q = np.asarray(q, float)
        return float(0.5 * np.sum(self._Kr * q * q))

    def dynamics(self, q, v) -> tuple[np.ndarray, np.ndarray]:
        """(M_r, h_r) from one CRBA and one RNEA; the last state's kept, since a controlled right-hand
        side asks twice at one state (the control law's inverse dynamics, then the forward dynamics)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        last = self._last
        if last is not None and np.array_equal(last[0], q) and np.array_equal(last[1], v):
            return last[2], last[3]
        M, h = self.mass_matrix(q), self.bias(q, v)
        self._last = (q.copy(), v.copy(), M, h)
        return M, h

    def forward_dynamics(self, q, v, tau) -> np.ndarray:
        """r-ddot = M_r^-1 (tau - h_r), by Cholesky."""
        from scipy.linalg.lapack import dposv

        M, h = self.dynamics(q, v)
        _, a, info = dposv(M, np.asarray(tau, float) - h)
        if info != 0:
            raise np.linalg.LinAlgError("the reduced mass matrix is not positive definite")
        return a

    def actuated_inverse_dynamics(self, q, v, actuated: tuple[int, ...], qdd_r) -> np.ndarray:
        """u = M~ qdd_r + C~ of eqs. (4.24)-(4.25) (with the springs in C~: (4.73)-(4.75))."""
        return self._partition(actuated).accelerations(*self.dynamics(q, v), np.asarray(qdd_r, float))[1]

    def actuated_forward_dynamics(self, q, v, actuated: tuple[int, ...], qdd_r) -> np.ndarray:
        """q-ddot when the actuated coordinates get qdd_r and the others stay force-free (4.23)."""
        return self._partition(actuated).accelerations(*self.dynamics(q, v), np.asarray(qdd_r, float))[0]

    def _partition(self, actuated) -> Partition:
        partition = self._partitions.get(actuated)
        if partition is None:
            partition = self._partitions[actuated] = Partition(self.nv, actuated)
        return partition

    def forward_dynamics_many(self, Q, V, TAU, out=None, springs: bool = True) -> np.ndarray:
        """`forward_dynamics` row by row (Pinocchio's parallel ABA cannot take the map T)."""
        out = np.empty((len(Q), self.nv)) if out is None else out
        for i, (q, v, tau) in enumerate(zip(Q, V, TAU)):
            if not springs:
                tau = tau - self.spring_force(q, v)  # cancel the springs that forward_dynamics adds
            out[i] = self.forward_dynamics(q, v, tau)
        return out

    def actuated_inverse_dynamics_many(self, Q, V, actuated: tuple[int, ...], QDD_r) -> np.ndarray:
        return np.array([self.actuated_inverse_dynamics(q, v, actuated, a) for q, v, a in zip(Q, V, QDD_r)])

    def forward_dynamics_derivatives(self, q, v, tau):
        """(r-ddot, d r-ddot/d r, d r-ddot/d r-dot, M_r^-1) at fixed tau. From M_r a + h_r = tau,
        d a/d r = -M_r^-1 (T^T dID/dq T + K_r) and d a/d r-dot = -M_r^-1 (T^T dID/dv T + D_r), the
        full chain's inverse-dynamics derivatives at (T r, T r-dot, T a) by Pinocchio's
        `computeRNEADerivatives` (T is constant: no term from it)."""
        from scipy.linalg import cho_factor, cho_solve

        q, v = np.asarray(q, float), np.asarray(v, float)
        M, h = self.dynamics(q, v)
        factor = cho_factor(M)
        a = cho_solve(factor, np.asarray(tau, float) - h)
        T, Tt = self._T, self._Tt
        dq, dv, _ = pin.computeRNEADerivatives(self._model, self._data, T @ q, T @ v, T @ a)
        da_dq = -cho_solve(factor, Tt @ dq @ T + np.diag(self._Kr))
        da_dv = -cho_solve(factor, Tt @ dv @ T + np.diag(self._Dr))
        return a, da_dq, da_dv, cho_solve(factor, np.eye(self.nv))

    def frame_terms(self, frame: int, q, v) -> FrameTerms:
        """`Multibody.frame_terms` in r: M_r, h_r, and the frame's Jacobian and its rate times T."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        q_full, v_full = self.full(q), self.full(v)
        position, rotation, J, dJ = self._frame_kinematics(frame, q_full, v_full)
        M, h = self.dynamics(q, v)
        return FrameTerms(M, h, position, rotation, J @ self._T, dJ @ self._T, J @ v_full, dJ @ v_full)

    def kinetic_energy(self, q, v) -> float:
        return super().kinetic_energy(self.full(q), self.full(v))

    def momentum(self, q, v):
        return super().momentum(self.full(q), self.full(v))

    def energy_and_momenta_many(self, Q, V):
        return super().energy_and_momenta_many(self.full(Q), self.full(V))

    def frame_motion_many(self, frame: int, Q, V):
        return super().frame_motion_many(frame, self.full(Q), self.full(V))

    def impulse_dynamics(self, q, v, constraint_jacobian, restitution: float):
        """v+ and the impulse lambda of M_r (v+ - v-) = J^T lambda, J v+ = -e J v- (J in reduced
        coordinates, `frame_jacobian`), the KKT system solved in numpy (Pinocchio's impulseDynamics
        cannot take the map T); the impulse's sign is Pinocchio's."""
        M = self.mass_matrix(q)
        J = np.atleast_2d(np.asarray(constraint_jacobian, float))
        v = np.asarray(v, float)
        k = len(J)
        kkt = np.block([[M, -J.T], [J, np.zeros((k, k))]])
        solution = np.linalg.solve(kkt, np.concatenate([M @ v, -restitution * (J @ v)]))
        return solution[: self.nv], solution[self.nv:]

    def generalized_jacobian(self, q, frame: int, base: slice, rows=(0, 1, 2, 3, 4, 5)) -> np.ndarray:
        raise NotImplementedError("the generalized Jacobian of a VMS with flexible links is not implemented")

    # --- kinematics -----------------------------------------------------------------------------

    def frame_placement(self, frame: int, q):
        return super().frame_placement(frame, self.full(q))

    def frame_jacobian(self, frame: int, q, rows=(0, 1, 5)) -> np.ndarray:
        return super().frame_jacobian(frame, self.full(q), rows) @ self._T

    def frame_velocity(self, frame: int, q, v) -> np.ndarray:
        return super().frame_velocity(frame, self.full(q), self.full(v))

    def frame_drift(self, frame: int, q, v) -> np.ndarray:
        """J-dot r-dot: the frame's classical acceleration at zero acceleration (T is constant)."""
        pin.forwardKinematics(self._model, self._data, self.full(q), self.full(v), np.zeros(self._model.nv))
        return pin.getFrameClassicalAcceleration(self._model, self._data, frame, LWA).vector.copy()

    def frame_jacobian_rate(self, frame: int, q, v, rows=(0, 1, 5)) -> np.ndarray:
        return super().frame_jacobian_rate(frame, self.full(q), self.full(v), rows) @ self._T


class ReducedVMS(Reduced, VMS):
    """The planar VMS in reduced coordinates (flexible links with the full coupling)."""

    def __init__(self, built, kinematics=PLANE):
        VMS.__init__(self, built, kinematics)
        self._reduce(built.reduction, built.springs)


class ReducedSystem(Reduced, System):
    """VMS (reduced) and satellite side by side: the impact's model."""

    def __init__(self, vms: ReducedVMS, satellite):
        System.__init__(self, vms, satellite)
        self._reduce(vms.reduction, vms.built.springs)


def captured_multibody(vms, satellite, p0, psi0, capture: str) -> tuple[Multibody, int]:
    """The post-capture tree (`models.captured_tree`) as a `Multibody` in the VMS's coordinates:
    reduced if the VMS is, with its springs' derivatives if it has springs; and the id of its
    satellite frame."""
    p0 = vms.full(p0) if isinstance(vms, ReducedVMS) else np.asarray(p0, float)
    model, frame = captured_tree(vms.built, satellite.built, p0, np.asarray(psi0, float), capture, vms.kinematics)
    if isinstance(vms, ReducedVMS):
        return Reduced(model, vms.reduction, vms.built.springs), frame
    return (ElasticMultibody if vms.has_springs else Multibody)(model, vms.built.springs), frame


def system_for(vms, satellite) -> System:
    """The VMS and satellite side by side (`engine.System`), reduced if the VMS is."""
    return ReducedSystem(vms, satellite) if isinstance(vms, ReducedVMS) else System(vms, satellite)
