"""The engine layer of the fit's sensitivities: Pinocchio's analytic derivatives of a captured tree
and of the impact's combined model, for any satellite inertia, many states at a time.

The dynamics are affine in the satellite's 10 dynamic parameters pi (m, m c, the inertia about its
frame's origin; `inertia.BodyInertia`): the satellite is one body of the tree, fixed in a joint's
frame by a placement, and a body's dynamic parameters move to another frame by a linear map
(`parameter_transform`). So one Pinocchio model serves every case of a batch: the joint's inertia
is set to base + X pi before each state's call (`_Slot`), and

- d q-ddot / d q, d q-ddot / d q-dot at fixed tau, and M^-1 come from `computeABADerivatives`;
- d tau / d q, d tau / d q-dot of inverse dynamics (the controller's computed torque) from
  `computeRNEADerivatives`;
- d tau / d pi = Y_j(q, q-dot, q-ddot) X, Y_j the joint's columns of `computeJointTorqueRegressor`
  (independent of every inertia), hence d q-ddot / d pi = -M^-1 Y_j X at fixed tau.

Derivatives in q are Pinocchio's: in the tangent space, q (+) dq = integrate(q, dq) (a free-flyer's
and a ball's local perturbation), so they have nv columns.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .engine import Multibody, System, spd_solve

#: Pinocchio's order of a rotational inertia's upper triangle in the dynamic parameters.
_UPPER = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


def _parameters_moved(theta: np.ndarray, rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """A body's dynamic parameters in its own frame B -> in a frame A where B sits at (R, p):
    m' = m, h' = R h + m p, I'_A = R I_B R^T + 2 (h'_R . p) 1 - (h'_R p^T + p h'_R^T) + m (|p|^2 1 - p p^T),
    h'_R = R h (parallel axes written for the first moment h = m c, linear in (m, h, I_B))."""
    m, h = theta[0], theta[1:4]
    I = np.empty((3, 3))
    for value, (i, j) in zip(theta[4:10], _UPPER):
        I[i, j] = I[j, i] = value
    R, p = rotation, translation
    hr = R @ h
    I_A = R @ I @ R.T + 2.0 * float(hr @ p) * np.eye(3) - (np.outer(hr, p) + np.outer(p, hr)) \
        + m * (float(p @ p) * np.eye(3) - np.outer(p, p))
    return np.array([m, *(hr + m * p), *(I_A[i, j] for i, j in _UPPER)])


def parameter_transform(rotation: np.ndarray, translation: np.ndarray) -> np.ndarray:
    """X (10, 10): the dynamic parameters of a body in frame A from those in its own frame B, B at
    (rotation, translation) in A (Pinocchio's `SE3.act` on an inertia, as a matrix)."""
    return np.column_stack([_parameters_moved(e, rotation, translation) for e in np.eye(10)])


class _Slot:
    """The joint of a (copied) Pinocchio model that carries the satellite: its inertia is
    base + X pi for the satellite's parameters pi, set when a state of another case comes."""

    def __init__(self, model: pin.Model, joint: int, placement: pin.SE3, built: np.ndarray):
        self.model, self.joint = model, joint
        self.X = parameter_transform(placement.rotation, placement.translation)
        # what the joint carries besides the satellite (the end-effector's link for a weld, nothing
        # for a hinge), from the model as built with the satellite `built`
        self.base = model.inertias[joint].toDynamicParameters() - self.X @ np.asarray(built, float)
        self._current: object = None

    def inertias(self, PI: np.ndarray) -> list:
        """The joint's Pinocchio inertia for each row of PI (N, 10), one object per distinct row."""
        objects: dict = {}
        out = []
        for pi in np.asarray(PI, float):
            key = pi.tobytes()
            if key not in objects:
                objects[key] = pin.Inertia.FromDynamicParameters(self.base + self.X @ pi)
            out.append(objects[key])
        return out

    def use(self, inertia) -> None:
        if inertia is not self._current:
            self.model.inertias[self.joint] = inertia
            self._current = inertia


class TreeSensitivity:
    """A post-capture tree's derivatives for any satellite: a copy of its Pinocchio model whose
    satellite joint takes each case's inertia. `frame` is the tree's satellite frame (the body's
    placement on its joint), `built` the dynamic parameters of the satellite the tree was built with.

    The `*_many` methods take rows of states (N, nq), (N, nv) and `inertias` (N objects of
    `prepare`), and fill arrays (N, ...)."""

    def __init__(self, tree: Multibody, frame: int, built: np.ndarray):
        self._model = tree.pinocchio_model.copy()
        self._data = self._model.createData()
        self.nq, self.nv = self._model.nq, self._model.nv
        placement = self._model.frames[frame].placement
        joint = self._model.frames[frame].parentJoint
        self._slot = _Slot(self._model, joint, placement, built)
        self._columns = slice(10 * (joint - 1), 10 * joint)  # the joint's block of the torque regressor
        self._blocks: dict = {}  # indices -> (their square block's index, the unit matrix)

    def prepare(self, PI: np.ndarray) -> list:
        """The satellite inertias of the rows of PI (N, 10), for the `*_many` calls."""
        return self._slot.inertias(PI)

    def dynamics_many(self, inertias, Q, V, block=None) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
        """M (N, nv, nv) by CRBA, the bias h (N, nv) by RNEA at zero acceleration, and the inverse
        of M's (block, block) block (N, b, b) if `block` (indices) is given, by Cholesky row by row
        (numpy's batched inverse costs ten times more on a few small matrices)."""
        model, data, use = self._model, self._data, self._slot.use
        N = len(Q)
        M, h = np.empty((N, self.nv, self.nv)), np.empty((N, self.nv))
        inv = None
        if block is not None:
            key = tuple(int(i) for i in block)
            if key not in self._blocks:
                self._blocks[key] = (np.ix_(key, key), np.eye(len(key)))
            square, unit = self._blocks[key]
            inv = np.empty((N, len(key), len(key)))
        for i in range(N):
            use(inertias[i])
            M[i] = pin.crba(model, data, Q[i])  # the Python binding returns the whole symmetric matrix
            h[i] = pin.nonLinearEffects(model, data, Q[i], V[i])
            if inv is not None:
                inv[i] = spd_solve(M[i][square], unit)
        return M, h, inv

    def forward_many(self, inertias, Q, V, TAU):
        """q-ddot (N, nv) by ABA."""
        model, data, use = self._model, self._data, self._slot.use
        out = np.empty((len(Q), self.nv))
        for i in range(len(Q)):
            use(inertias[i])
            out[i] = pin.aba(model, data, Q[i], V[i], TAU[i])
        return out

    def forward_derivatives_many(self, inertias, Q, V, TAU):
        """q-ddot (N, nv), d q-ddot/d q and d q-ddot/d q-dot at fixed tau (N, nv, nv), M^-1 (N, nv, nv)."""
        model, data, use = self._model, self._data, self._slot.use
        N, n = len(Q), self.nv
        a, dq, dv, Minv = np.empty((N, n)), np.empty((N, n, n)), np.empty((N, n, n)), np.empty((N, n, n))
        for i in range(N):
            use(inertias[i])
            dq[i], dv[i], Minv[i] = pin.computeABADerivatives(model, data, Q[i], V[i], TAU[i])
            a[i] = data.ddq
        return a, dq, dv, Minv

    def inverse_derivatives_many(self, inertias, Q, V, A) -> tuple[np.ndarray, np.ndarray]:
        """d tau/d q and d tau/d q-dot (N, nv, nv) of inverse dynamics at (q, q-dot, q-ddot)."""
        model, data, use = self._model, self._data, self._slot.use
        N, n = len(Q), self.nv
        dq, dv = np.empty((N, n, n)), np.empty((N, n, n))
        for i in range(N):
            use(inertias[i])
            dq[i], dv[i], _ = pin.computeRNEADerivatives(model, data, Q[i], V[i], A[i])
        return dq, dv

    def satellite_regressor_many(self, Q, V, A) -> np.ndarray:
        """d tau / d pi (N, nv, 10): inverse dynamics' derivative in the satellite's parameters (in
        its own frame), at (q, q-dot, q-ddot); no inertia enters it."""
        model, data = self._model, self._data
        out = np.empty((len(Q), self.nv, 10))
        for i in range(len(Q)):
            out[i] = pin.computeJointTorqueRegressor(model, data, Q[i], V[i], A[i])[:, self._columns]
        return out @ self._slot.X


class ImpactSensitivity:
    """The impact's combined model (VMS and satellite side by side, `engine.System`) for any
    satellite inertia: its mass matrix and d (M a) / d pi at a configuration."""

    def __init__(self, system: System, built: np.ndarray):
        self._model = system.pinocchio_model.copy()
        self._data = self._model.createData()
        self.nv = self._model.nv
        joint = self._model.njoints - 1  # the satellite's body: the last joint (`model.combined_model`)
        self._slot = _Slot(self._model, joint, pin.SE3.Identity(), built)
        self._columns = slice(10 * (joint - 1), 10 * joint)

    def prepare(self, PI: np.ndarray) -> list:
        return self._slot.inertias(PI)

    def mass_matrices(self, inertias, q) -> np.ndarray:
        """M (N, nv, nv) at one configuration for each inertia."""
        out = np.empty((len(inertias), self.nv, self.nv))
        q = np.asarray(q, float)
        for i, inertia in enumerate(inertias):
            self._slot.use(inertia)
            out[i] = pin.crba(self._model, self._data, q)
        return out

    def mass_derivative_many(self, q, DV) -> np.ndarray:
        """d (M dv) / d pi (N, nv, 10) for each row of DV (N, nv): the regressor at rest (zero
        gravity: inverse dynamics at q-dot = 0 is M q-ddot)."""
        zero = np.zeros(self.nv)
        q = np.asarray(q, float)
        out = np.empty((len(DV), self.nv, 10))
        for i, dv in enumerate(DV):
            out[i] = pin.computeJointTorqueRegressor(self._model, self._data, q, zero, dv)[:, self._columns]
        return out @ self._slot.X
