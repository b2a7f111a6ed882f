"""The thesis's identification model, eqs. (5.3)-(5.7).

The base is fixed, the post-capture dynamics are linearised about the capture configuration and
C' = 0 there, so the arm joints q obey

    M(m) q-ddot + M^ K_d q-dot + M^ K_p (q - q_d) = 0,        (5.7)

with M(m) the fixed-base post-capture mass matrix at the capture configuration for a satellite
mass m and M^ = M(m^) the controller's, m^ the guessed mass (5.5)-(5.6). The satellite's inertia
scales with its mass, so M(m) = A + m B exactly; `linearise` finds A and B from the Pinocchio
post-capture model (Appendix B lists them for q2 = pi/2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..config import ControlSpec
from ..control import Gains, error_response
from ..engine import Partition
from ..errors import VmscapError
from ..results import frozen_arrays


@dataclass(frozen=True, eq=False)
class LinearModel:
    """The thesis's linearised fixed-base model (5.3)-(5.7) of the arm joints: M(m) = A + m B, the
    controller's gains and target."""

    names: tuple[str, ...]  # the arm joints the model describes (the actuated, non-base ones)
    A: np.ndarray
    B: np.ndarray
    guess_mass: float
    kp: np.ndarray
    kd: np.ndarray
    q_d: np.ndarray  # the capture configuration, which the controller holds

    def __post_init__(self):
        frozen_arrays(self)

    def to_dict(self) -> dict:
        """JSON-ready: every field as lists."""
        return {"names": list(self.names), "A": self.A.tolist(), "B": self.B.tolist(), "guess_mass": self.guess_mass,
                "kp": self.kp.tolist(), "kd": self.kd.tolist(), "q_d": self.q_d.tolist()}

    def mass_matrix(self, m: float) -> np.ndarray:
        """M(m) = A + m B: the linearised mass matrix for a satellite of mass m (kg)."""
        return self.A + m * self.B

    @property
    def M_hat(self) -> np.ndarray:
        """The controller's mass matrix: M at the guessed mass."""
        return self.mass_matrix(self.guess_mass)

    def state_matrix(self, m: float) -> np.ndarray:
        """x = (q - q_d, q-dot): x-dot = F x, eq. (4.32) with the mass-matrix mismatch of (5.7)."""
        k = len(self.names)
        Mi_Mh = np.linalg.solve(self.mass_matrix(m), self.M_hat)
        return np.block([[np.zeros((k, k)), np.eye(k)], [-Mi_Mh * self.kp, -Mi_Mh * self.kd]])

    def response(self, m: float, t: np.ndarray, rate0: np.ndarray, q0: np.ndarray | None = None) -> np.ndarray:
        """q(t) (N, k): the exact solution of (5.7) by matrix exponentials, from q(0) = q0 (default:
        the capture configuration) and q-dot(0) = rate0."""
        t = np.asarray(t, float)
        F = self.state_matrix(m)
        x0 = np.concatenate([np.zeros(len(self.names)) if q0 is None else q0 - self.q_d, rate0])
        return self.q_d + _propagate(F, x0, t)[:, : len(self.names)]

    def response_basis(self, m: float, t: np.ndarray) -> np.ndarray:
        """Phi (N, k, k): q(t) - q_d = Phi(t) q-dot(0) from the capture configuration; (5.7) is linear
        in the initial rates, so they can be fitted by linear least squares for each m."""
        k = len(self.names)
        X0 = np.vstack([np.zeros((k, k)), np.eye(k)])  # one initial state per unit rate, propagated together
        return _propagate(self.state_matrix(m), X0, np.asarray(t, float))[:, :k]

    def decoupled_masses(self, m: float) -> np.ndarray:
        """m~_i of (5.11): the diagonal of M(m), other joints' accelerations set to zero."""
        return np.diag(self.mass_matrix(m)).copy()

    def mass_from_decoupled(self, i: int, m_tilde: float) -> float:
        """Invert m~_i(m) = A_ii + m B_ii."""
        return float((m_tilde - self.A[i, i]) / self.B[i, i])

    def decoupled_response(self, i: int, m: float, t, rate0: float) -> np.ndarray:
        """Joint i alone, eq. (5.12)/(5.18) from q_i(0) = q_d,i: m~ e'' + m^ k_d e' + m^ k_p e = 0."""
        ratio = self.M_hat[i, i] / self.decoupled_masses(m)[i]  # m^_i / m~_i, eq. (5.12)
        return self.q_d[i] + error_response(0.0, rate0, ratio * self.kp[i], ratio * self.kd[i], t)


def linearise(scenario, guess_mass: float, control: ControlSpec, capture: str | None = None) -> LinearModel:
    """The linearised fixed-base model of a scenario's capture (default: its capture model)."""
    capture = capture or scenario.spec.simulation.capture
    base = set(scenario.vms.base_names)
    actuated = scenario.actuated(control)

    def mass_matrix(m: float):
        sc = scenario.with_satellite(mass=m)
        dyn = sc.captured(capture)
        q0, _ = dyn.state_from(sc.p0, sc.pdot0, sc.psi0, sc.psidot0)
        keep = [i for i, n in enumerate(dyn.coordinate_names) if n not in base]
        names = [dyn.coordinate_names[i] for i in keep]
        arm = [n for n in actuated if n not in base]
        M = dyn.mass_matrix(q0)[np.ix_(keep, keep)]
        Mr, _ = Partition(len(keep), [names.index(n) for n in arm]).reduce(M, np.zeros(len(keep)))
        return Mr, tuple(arm)

    m1, m2 = guess_mass, 2.0 * guess_mass
    (M1, names), (M2, _) = mass_matrix(m1), mass_matrix(m2)
    B = (M2 - M1) / (m2 - m1)
    A = M1 - m1 * B
    M3, _ = mass_matrix(5.0 * guess_mass)
    if np.linalg.norm(M3 - (A + 5.0 * guess_mass * B)) > 1e-9 * np.linalg.norm(M3):
        raise VmscapError("the post-capture mass matrix is not affine in the satellite mass; cannot linearise")
    gains = Gains.from_damping(control.kp, control.damping_ratio, len(actuated))
    index = [actuated.index(n) for n in names]
    q_d = np.array([scenario.p0[scenario.vms.coordinate_names.index(n)] for n in names])
    if control.desired_position is not None:
        q_d = np.array(control.desired_position)[index]
    return LinearModel(names, A, B, float(guess_mass), gains.kp[index], gains.kd[index], q_d)


def _propagate(F: np.ndarray, x0: np.ndarray, t: np.ndarray) -> np.ndarray:
    """x(t) = exp(F t) x0 at every t, (N, n), or for initial states as columns x0 (n, k), (N, n, k):
    by the eigendecomposition when F is well diagonalisable, otherwise (repeated eigenvalues:
    critical damping with the exact mass) by exponentials of the time steps."""
    from scipy.linalg import expm

    lam, V = np.linalg.eig(F)
    if np.linalg.cond(V) < 1e6:
        c = np.linalg.solve(V, x0)
        modes = np.exp(np.outer(t, lam))  # (N, n)
        if x0.ndim == 1:
            return np.real((modes * c) @ V.T)
        return np.real(np.einsum("ij,tj,jk->tik", V, modes, c))
    out = np.empty((len(t), *x0.shape))
    out[0] = expm(F * t[0]) @ x0 if t[0] != 0.0 else x0
    steps = np.diff(t)
    uniform = len(steps) and np.allclose(steps, steps[0], rtol=1e-9, atol=0)
    E = expm(F * steps[0]) if uniform else None
    for i, h in enumerate(steps):
        out[i + 1] = (E if uniform else expm(F * h)) @ out[i]
    return out
