"""The target's state and inertia ratios from pose measurements: a batch least-squares fit on SO(3).

Unknowns (20): the attitude at the first sample (a right perturbation of a reference), the body
rates there, the five inertia ratios (`tumble.RATIO_NAMES`; torque-free motion fixes the inertia
only up to scale, Aghili 2012, §III), the centre of mass and its velocity (world) and the centre of
mass's offset in the body frame. Residuals: each sample's position error over sigma_p and its
attitude error log(R_measured^T R_predicted) over sigma_a. The Jacobian is exact: the torque-free
motion's variational equations (`tumble.propagate(sensitivities=True)`) and the inverse right
Jacobian of SO(3)'s logarithm.

The fit does not move the ratios themselves but five parameters of the second-moment matrix
Sigma = L L^T (`retract_ratios`, Wensing, Kim & Slotine 2017): every iterate, and so every
estimate, is a rigid body's inertia, positive definite and within the triangle inequalities. A
window too short for the tumble to show the ratios leaves them poorly determined; unconstrained,
the fit then wandered along the flat valley to impossible inertias (J_yy/J_zz = -0.30 on 30 s of
10 Hz poses). Reported are the ratios and their covariance; a fit that does not converge raises
NotConverged (exit 3) rather than return an estimate. Levenberg-Marquardt with Nielsen's damping
and Transtrum & Sethna's geodesic acceleration (`_levenberg_marquardt`): in that curved valley
the plain steps crawled.

Why a batch fit and not Aghili's Kalman filter: planning looks at a finished window of
measurements, not a stream; over it the Gauss-Newton (Levenberg-Marquardt) solution is the
maximum-likelihood estimate for Gaussian noise, with no linearisation carried from step to step (a
filter's); noise-free data give the truth to round-off, and (J^T J)^-1 at the solution is the
estimate's covariance, which the prediction then propagates along the horizon through the same
sensitivities. The covariance holds while the fit is linear over the noise: small noise, or a
window long enough for the tumble to show the inertia ratios (tests: 60 s at 1 Hz).

In the plane (`PLANAR_PARAMETER_NAMES`, 8 unknowns) the torque-free disk turns at a constant rate
and its centre of mass moves uniformly: theta(t) = theta_0 + omega (t - t_0), com(t) = com_0 +
v (t - t_0), and the measured link origin is com(t) - R(theta(t)) c (c the centre of mass's offset
in the link frame). The same fit takes it, the angle residual wrapped to (-pi, pi]. The inertia is
not estimated there: a body turning about its one axis at a constant rate moves the same whatever
its inertia (Euler's equations about a principal axis are omega-dot = 0), so the poses hold no
information on it; its ratios are reported as none. Measurements must sample the turn finely
enough to unwrap it (|omega| times the sampling interval below pi).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import NotConverged, UserError
from ..results import frozen_arrays
from ..rk import StepFailure
from . import so3
from .measure import MIN_SAMPLES, PoseMeasurements
from .tumble import N_DYNAMIC, RATIO_ENTRIES, RATIO_NAMES, TargetState, Tumble, propagate, ratios_of, shape_of

PARAMETER_NAMES = ("dtheta_x", "dtheta_y", "dtheta_z", "omega_x", "omega_y", "omega_z", *RATIO_NAMES,
                   "com_x", "com_y", "com_z", "vcom_x", "vcom_y", "vcom_z", "c_x", "c_y", "c_z")
#: The plane's unknowns: angle and rate at the first sample, centre of mass, its velocity, its offset.
PLANAR_PARAMETER_NAMES = ("theta", "omega_z", "com_x", "com_y", "vcom_x", "vcom_y", "c_x", "c_y")
#: Residual over noise above which the measurements do not fit any torque-free motion.
INCONSISTENT = 5.0
#: The initial rates come from the attitude change over this long a stretch (s), at least.
RATE_SPAN = 1.0
#: Levenberg-Marquardt's limits: iterations; the relative step that ends them; the fraction of its
#: own standard deviation a Gauss-Newton step may still move the estimate by at convergence.
MAX_ITERATIONS, STEP_TOLERANCE, DECREMENT = 50, 1e-10, 1e-6
#: A second-moment matrix whose least eigenvalue is below this fraction of its trace is called
#: nearly degenerate (a lamina or a rod) in an unconverged fit's message: words only, no decision.
DEGENERATE = 0.05
#: Rows a block of the Jacobian's products (`_row_blocks`).
ROW_BLOCK = 256
#: A ratio's sigma (J_zz = 1) above which an unconverged fit's message calls the ratios not
#: determined by the poses: words only, no decision.
UNDETERMINED = 0.1
#: The most elongated inertia a trial may have (condition number): a needle's Euler equations
#: stiffen the integrator to a standstill, and no tumbling satellite is one.
MAX_CONDITION = 1e6
#: On the physical set's edge the fit's local chart reaches the constrained minimum only as a
#: log-pivot runs to -infinity (a few per cent a step): converged there within this fraction of
#: the estimate's own standard deviation (interior minima: DECREMENT).
EDGE_TOLERANCE = 0.05


@dataclass(frozen=True, eq=False)
class TargetEstimate:
    """The fitted target: `state` at the first sample's instant (its inertia the shape J / J_zz),
    `covariance` (20, 20) of the parameters (`PARAMETER_NAMES`: the attitude as a body-axis
    perturbation), `twist` (6,) the link origin's world-axis (v, omega) at the epoch with
    `twist_covariance` (6, 6), `ratios` (5,) with `ratios_covariance` (5, 5), and
    `residual_over_noise` (1 when the model fits to the noise). In the plane: `covariance` (8, 8)
    of `PLANAR_PARAMETER_NAMES`, `twist` (3,) the plane's (v_x, v_y, omega), no ratios (empty;
    the state's inertia NaN): see the module's docstring."""

    state: TargetState
    covariance: np.ndarray
    twist: np.ndarray
    twist_covariance: np.ndarray
    ratios: np.ndarray
    ratios_covariance: np.ndarray
    residual_over_noise: float
    noise: tuple[float, float]
    samples: int

    def __post_init__(self):
        frozen_arrays(self)

    def predict(self, times, sensitivities: bool = False) -> Tumble:
        return propagate(self.state, times, sensitivities)

    @property
    def parameter_names(self) -> tuple[str, ...]:
        return PLANAR_PARAMETER_NAMES if self.state.planar else PARAMETER_NAMES

    def point_covariance(self, body_point, times) -> np.ndarray:
        """The covariance (N, 3, 3) of a body-fixed point's predicted world position at `times`."""
        tb = propagate(self.state, times, sensitivities=not self.state.planar)
        G = planar_point_jacobian(tb, body_point) if self.state.planar else point_jacobian(tb, body_point)
        return G @ self.covariance @ np.swapaxes(G, 1, 2)

    def to_dict(self) -> dict:
        std = lambda C: np.sqrt(np.diag(C)).tolist()  # noqa: E731
        planar = self.state.planar  # no ratios in the plane: the poses hold nothing of the inertia
        return {"epoch": self.state.t, "twist": self.twist.tolist(), "twist_std": std(self.twist_covariance),
                "inertia_ratios": None if planar else dict(zip(RATIO_NAMES, self.ratios.tolist())),
                "inertia_ratios_std": None if planar else dict(zip(RATIO_NAMES, std(self.ratios_covariance))),
                "center_of_mass_offset": self.state.com_offset.tolist(),
                "center_of_mass_offset_std": std(self.covariance[-2:, -2:] if planar else self.covariance[17:20, 17:20]),
                "residual_over_noise": self.residual_over_noise, "noise": list(self.noise), "samples": self.samples}


def point_jacobian(tb: Tumble, body_point) -> np.ndarray:
    """d(world position of a body point)/d(parameters), (N, 3, 20), along a sensitivity run.

    x = com_0 + v (t - t_0) + R (b - c): R exp([phi]x) a = R a - R [a]x phi."""
    a = np.asarray(body_point, float) - tb.state.com_offset
    n = len(tb.t)
    G = np.zeros((n, 3, 20))
    G[:, :, :N_DYNAMIC] = -tb.rotation @ so3.hat(a) @ tb.phi
    G[:, :, 11:14] = np.eye(3)
    G[:, :, 14:17] = (tb.t - tb.state.t)[:, None, None] * np.eye(3)
    G[:, :, 17:20] = -tb.rotation
    return G


def planar_point_jacobian(tb: Tumble, body_point) -> np.ndarray:
    """The plane's `point_jacobian`, (N, 3, 8) over `PLANAR_PARAMETER_NAMES` (the z row zero):
    x = com_0 + v tau + R(theta_0 + omega tau) (b - c), dR/dtheta = S R with S the quarter turn."""
    a = (np.asarray(body_point, float) - tb.state.com_offset)[:2]
    R = tb.rotation[:, :2, :2]
    tau = tb.t - tb.state.t
    Ra = R @ a
    turn = np.stack([-Ra[:, 1], Ra[:, 0]], axis=1)  # S R a
    G = np.zeros((len(tau), 3, 8))
    G[:, :2, 0], G[:, :2, 1] = turn, tau[:, None] * turn
    G[:, :2, 2:4] = np.eye(2)
    G[:, :2, 4:6] = tau[:, None, None] * np.eye(2)
    G[:, :2, 6:8] = -R
    return G


def _planar_state(t0: float, x: np.ndarray) -> TargetState:
    """The plane's target from its 8 parameters; its inertia unknown (NaN): see the module's docstring."""
    c, s = math.cos(x[0]), math.sin(x[0])
    R = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    flat = lambda v: np.array([v[0], v[1], 0.0])  # noqa: E731
    return TargetState(t0, R, np.array([0.0, 0.0, x[1]]), np.full((3, 3), np.nan), flat(x[2:4]), flat(x[4:6]),
                       flat(x[6:8]), planar=True)


def _planar_residuals_and_jacobian(meas: PoseMeasurements, x, sigma, jacobian: bool):
    """Position residuals (the link origin, 2 a sample) then angle residuals (wrapped), over the
    noise, and their Jacobian over `PLANAR_PARAMETER_NAMES`."""
    tb = propagate(_planar_state(meas.t[0], x), meas.t)
    G = planar_point_jacobian(tb, np.zeros(3))
    pos = tb.origin[:, :2]
    r_pos = (pos - meas.position[:, :2]) / sigma[0]
    theta = x[0] + x[1] * (meas.t - meas.t[0])
    d = theta - _angles(meas)
    r_att = np.arctan2(np.sin(d), np.cos(d)) / sigma[1]
    r = np.concatenate([r_pos.ravel(), r_att])
    if not jacobian:
        return r, None
    J_att = np.zeros((len(theta), 8))
    J_att[:, 0], J_att[:, 1] = 1.0, meas.t - meas.t[0]
    return r, np.concatenate([G[:, :2].reshape(-1, 8) / sigma[0], J_att / sigma[1]])


def _angles(meas: PoseMeasurements) -> np.ndarray:
    """The measured angles theta_i (wrapped) of a planar target's attitudes."""
    return np.arctan2(meas.rotation[:, 1, 0], meas.rotation[:, 0, 0])


def _planar_initial_guess(meas: PoseMeasurements) -> np.ndarray:
    """theta_0 and omega by a straight line through the unwrapped angles, then the centre of
    mass's track by linear least squares on the measured attitudes (`_track`)."""
    tau = meas.t - meas.t[0]
    omega, theta0 = np.polyfit(tau, np.unwrap(_angles(meas)), 1)
    return np.concatenate([[theta0, omega], _track(tau, meas.rotation[:, :2, :2], meas.position[:, :2])])


def _track(tau: np.ndarray, R: np.ndarray, position: np.ndarray) -> np.ndarray:
    """(com_0, v, c) of x_i = com_0 + v tau_i - R_i c by linear least squares, in d = 2 or 3
    dimensions (R (n, d, d), position (n, d)): linear once the attitudes are taken as measured."""
    n, d = position.shape
    A = np.zeros((n, d, 3 * d))
    A[:, :, :d] = np.eye(d)
    A[:, :, d:2 * d] = tau[:, None, None] * np.eye(d)
    A[:, :, 2 * d:] = -R
    return np.linalg.lstsq(A.reshape(-1, 3 * d), position.ravel(), rcond=None)[0]


def second_moments(ratios) -> np.ndarray:
    """The second-moment matrix Sigma = int r r^T dm = tr(J)/2 1 - J of an inertia shape (J_zz = 1):
    J is a rigid body's inertia iff Sigma is positive semi-definite (Wensing, Kim & Slotine,
    "Linear matrix inequalities for physically consistent inertial parameter identification",
    IEEE RA-L 2017, eqs 6-8): positive definite and within the triangle inequalities."""
    J = shape_of(ratios)
    return 0.5 * np.trace(J) * np.eye(3) - J


def _factor(p) -> tuple[np.ndarray, np.ndarray]:
    """L(p) and dL/dp (5, 3, 3), p = (L_yx, log L_yy, L_zx, L_zy, log L_zz), L_xx = 1: a lower
    triangle with a positive diagonal (exp), so L L^T is positive definite at every p; L_xx fixed
    removes the scale that torque-free motion cannot see (Sigma and s Sigma move the body alike)."""
    b, c, d, f, g = (float(v) for v in p)
    ec, eg = float(np.exp(c)), float(np.exp(g))  # inf, not OverflowError, for a step too long
    L = np.array([[1.0, 0.0, 0.0], [b, ec, 0.0], [d, f, eg]])
    dL = np.zeros((5, 3, 3))
    dL[0, 1, 0], dL[1, 1, 1], dL[2, 2, 0], dL[3, 2, 1], dL[4, 2, 2] = 1.0, ec, 1.0, 1.0, eg
    return L, dL


def retract_ratios(ratios, p) -> np.ndarray:
    """The physical inertia p away from `ratios` (physical): Sigma' = M L(p) L(p)^T M^T, M the
    Cholesky factor of `second_moments(ratios)`. The fit steps in these local coordinates, re-centred
    at every accepted step as SO(3)'s exp re-centres the attitude: every step lands on a physical
    inertia, and the physical set's edge (a lamina, Sigma singular), where a fixed chart would put it
    at infinity in several coordinates, lies one log-pivot (L_yy or L_zz) away from any iterate."""
    M = np.linalg.cholesky(second_moments(ratios))
    ML = M @ _factor(p)[0]
    S = ML @ ML.T
    return ratios_of(np.trace(S) * np.eye(3) - S)


def _ratios_chain(ratios) -> np.ndarray:
    """d retract_ratios(ratios, p) / dp at p = 0, (5, 5): with L(0) = 1, dSigma = M (dL + dL^T) M^T,
    dJ = tr(dSigma) 1 - dSigma, and d(J_ij / J_zz) = (dJ_ij - (J_ij / J_zz) dJ_zz) / J_zz."""
    M = np.linalg.cholesky(second_moments(ratios))
    dL = _factor(np.zeros(5))[1]
    dS = M @ (dL + np.swapaxes(dL, 1, 2)) @ M.T
    dJ = np.trace(dS, axis1=1, axis2=2)[:, None, None] * np.eye(3) - dS
    J = shape_of(ratios)  # J_zz = 1
    rows, cols = np.array(RATIO_ENTRIES).T
    return (dJ[:, rows, cols] - np.outer(dJ[:, 2, 2], ratios)).T / J[2, 2]


def _retract(x: np.ndarray, dx: np.ndarray) -> np.ndarray:
    """The 3D fit's step: x + dx but for the inertia ratios, moved by `retract_ratios`."""
    out = x + dx
    with np.errstate(all="ignore"):  # a step too long for exp gives inf: the trial is rejected
        out[6:11] = retract_ratios(x[6:11], dx[6:11])
    if not np.all(np.isfinite(out[6:11])):
        out[6:11] = np.inf
        return out
    try:  # and so is one onto the edge to round-off, where the next chart has no Cholesky factor
        np.linalg.cholesky(second_moments(out[6:11]))
    except np.linalg.LinAlgError:
        out[6:11] = np.inf
    return out


def _state(t0: float, R_ref: np.ndarray, x: np.ndarray) -> TargetState:
    return TargetState(t0, R_ref @ so3.exp(x[:3]), x[3:6], shape_of(x[6:11]), x[11:14], x[14:17], x[17:20])


def _residuals_and_jacobian(meas: PoseMeasurements, R_ref, x, sigma, jacobian: bool):
    """Position residuals (3 a sample) then attitude residuals log(R_measured^T R_predicted), over
    the noise, and their Jacobian over `PARAMETER_NAMES` at the state x stands for: the attitude
    as a perturbation of R_ref exp(x[:3]) itself, the inertia as its ratios (`_chain` takes it to
    the fit's own parameters)."""
    n = len(meas.t)
    with np.errstate(all="ignore"):
        state = _state(meas.t[0], R_ref, x)
    if not np.all(np.isfinite(state.inertia)) or np.linalg.cond(state.inertia) > MAX_CONDITION:
        # a trial step too long for exp, or a needle of a body whose Euler equations stiffen
        # the integrator to a standstill: rejected, the step shortened
        return np.full(6 * n, np.inf), None
    try:
        tb = propagate(state, meas.t, sensitivities=jacobian)
    except StepFailure:  # a trial inertia so extreme that Euler's equations stiffen: rejected
        return np.full(6 * n, np.inf), None
    pos = tb.com - tb.rotation @ state.com_offset
    r_pos = (pos - meas.position) / sigma[0]
    r_att = so3.log_many(np.swapaxes(meas.rotation, 1, 2) @ tb.rotation) / sigma[1]
    r = np.concatenate([r_pos.ravel(), r_att.ravel()])
    if not jacobian:
        return r, None
    assert tb.phi is not None
    J_pos = point_jacobian(tb, np.zeros(3)) / sigma[0]
    J_att = np.zeros((n, 3, 20))
    J_att[:, :, :N_DYNAMIC] = so3.right_jacobian_inverse_many(r_att * sigma[1]) @ tb.phi
    J_att /= sigma[1]
    return r, np.concatenate([J_pos.reshape(-1, 20), J_att.reshape(-1, 20)])


def _heading(state: TargetState, cov: np.ndarray | None) -> str:
    """Where an unconverged fit's inertia was: near a degenerate body (the second-moment matrix's
    least eigenvalue a small fraction of its trace: a lamina or a rod, the physical set's edge)
    or inside; and, from the covariance at that last iterate (its linearisation, not an
    estimate's), how well the twist and the ratios are determined: a window too short for the
    tumble to show the inertia (10 s of the bench's satellite, a sixth of its nutation) fixes the
    twist to 3e-4 while the ratios' sigma is 0.2-1.5, as large as the ratios."""
    S = second_moments(state.ratios)
    least = float(np.linalg.eigvalsh(S)[0] / np.trace(S))
    edge = "running to a degenerate inertia" if least < DEGENERATE else "inside the physical inertias"
    text = f"; the inertia ratios {_ratios_text(state.ratios)}, {edge}"
    if cov is None:
        return text
    G = twist_jacobian(state)
    twist_std = float(np.sqrt(np.max(np.diag(G @ cov @ G.T))))
    ratio_std = np.sqrt(np.diag(cov)[6:11])
    text += f", their sigma {ratio_std.min():.2g}-{ratio_std.max():.2g} (the twist's at most {twist_std:.2g} m/s or rad/s)"
    if ratio_std.max() > UNDETERMINED:
        text += ": the poses determine the twist but not the inertia ratios"
    return text


def _ratios_text(ratios) -> str:
    return ", ".join(f"{name} {value:.3g}" for name, value in zip(RATIO_NAMES, ratios))


def _chain(x: np.ndarray) -> np.ndarray:
    """d(reported parameters)/d(fit's parameters), (20, 20): the attitude's perturbation of
    R_ref exp(x[:3]) moves by the right Jacobian, d(R_ref exp(x)) = R exp([J_r(x) dx]x), and the
    ratios by `_ratios_chain`; the rest are the same parameters."""
    C = np.eye(20)
    C[:3, :3] = np.linalg.inv(so3.right_jacobian_inverse(x[:3]))
    C[6:11, 6:11] = _ratios_chain(x[6:11])
    return C


def _initial_guess(meas: PoseMeasurements) -> np.ndarray:
    """Rates from the attitude change over the first RATE_SPAN s (constant-rate rotation), a
    spherical inertia, and the centre of mass's track by linear least squares on the measured
    attitudes: x_i = com_0 + v (t_i - t_0) - R_i c."""
    t, R = meas.t - meas.t[0], meas.rotation
    k = min(len(t) - 1, max(1, int(np.searchsorted(t, RATE_SPAN))))
    omega = so3.log(R[0].T @ R[k]) / t[k]
    return np.concatenate([np.zeros(3), omega, [1.0, 1.0, 0.0, 0.0, 0.0], _track(t, R, meas.position)])


def _row_blocks(J: np.ndarray) -> list[np.ndarray]:
    """J's rows in blocks of ROW_BLOCK: products this small stay on one BLAS thread."""
    return [J[i:i + ROW_BLOCK] for i in range(0, len(J), ROW_BLOCK)]


def _triangular_factor(J: np.ndarray) -> np.ndarray:
    """R of J = Q R for a tall J, by blocks (TSQR, Demmel et al., "Communication-optimal parallel
    and sequential QR and LU factorizations", SIAM J. Sci. Comput. 2012): the R of the stacked
    blocks' own R factors, the same up to its rows' signs. One LAPACK call on the whole (6n, 20)
    waited on OpenBLAS's threads when the cores were busy (0.39 s once, in a 0.4 s fit)."""
    while len(J) > ROW_BLOCK:
        J = np.vstack([np.linalg.qr(B, mode="r") for B in _row_blocks(J)])
    return np.asarray(np.linalg.qr(J, mode="r"))


def _covariance(J: np.ndarray) -> np.ndarray | None:
    """(J^T J)^-1 by the SVD of J with its columns scaled to unit norm: the parameters' scales
    (rad/s, ratios, metres) differ by orders of magnitude, and forming J^T J squares that."""
    scale = np.linalg.norm(J, axis=0)
    if np.any(scale == 0):
        return None
    # J = Q R: J's singular values and right vectors are R's (20 x 20); the tall SVD's cost is
    # the left vectors, which the covariance does not need
    _, sv, Vt = np.linalg.svd(_triangular_factor(J / scale))
    if sv[-1] <= 1e-12 * sv[0]:
        return None
    B = Vt.T / sv
    return (B @ B.T) / np.outer(scale, scale)


def _normal_equations(J: np.ndarray, r: np.ndarray, C: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """(J^T J, J^T r) over the fit's parameters, J being over the reported ones and C the chain
    between them (`_chain`; None: the same). J^T J as a sum over blocks of rows (`ROW_BLOCK`): one
    BLAS product of the whole (6n, 20) J waited on OpenBLAS's threads when the cores were busy
    (180 ms, not 0.06; the estimator's whole time on a loaded two-core machine was once mostly this
    wait), and numpy's own loop (einsum) takes 0.37 ms. The chain applies to the 20 x 20
    products, not to the tall J."""
    A = sum(B.T @ B for B in _row_blocks(J))
    g = r @ J
    return (A, g) if C is None else (C.T @ A @ C, g @ C)


def _newton_decrement(A: np.ndarray, g: np.ndarray) -> float:
    """g^T A^-1 g: what a Gauss-Newton step would take off |r|^2, and the squared distance to the
    linearised minimum in the covariance's metric (A^-1, for residuals over their noise). Solved
    with A's rows and columns scaled to a unit diagonal (the parameters' scales differ)."""
    d = np.sqrt(np.maximum(np.diag(A), 1e-300))
    try:
        return float(g / d @ np.linalg.solve(A / np.outer(d, d), g / d))
    except np.linalg.LinAlgError:
        return math.inf


def _geodesic_acceleration(model, retract, h: float = 0.1):
    """Transtrum & Sethna's second-order correction to a Levenberg-Marquardt step v (Transtrum &
    Sethna 2012, "Improvements to the Levenberg-Marquardt algorithm for nonlinear least-squares
    minimization", eqs 14-17): a/2 with (J^T J + mu D) a = -J^T r_vv, r_vv the residuals' second
    derivative along v by one extra propagation, without sensitivities. It bends the step along a
    curved, flat valley, where the linear model over-promises and the plain steps crawl. Dropped
    when it is not small beside v (2 |a| / |v| > 3/4, their alpha)."""

    def correction(x, r, J, v, M, C):
        r_h = model(retract(x, h * v), False)[0]
        Jv = J @ (v if C is None else C @ v)
        if not np.all(np.isfinite(r_h)):  # out of the model's domain: no correction
            return np.zeros_like(v)
        r_vv = 2.0 / h * ((r_h - r) / h - Jv)
        a = -np.linalg.solve(M, r_vv @ J if C is None else (r_vv @ J) @ C)
        d = np.sqrt(np.maximum(np.diag(M), 1e-300))  # |a| / |v| in the damping's metric
        return 0.5 * a if 2 * np.linalg.norm(d * a) <= 0.75 * np.linalg.norm(d * v) else np.zeros_like(v)

    return correction


def _edge(x: np.ndarray) -> tuple[float, np.ndarray]:
    """The 3D fit's distance to the physical set's edge, phi = the least eigenvalue of
    `second_moments` (J_zz = 1), and its gradient over `PARAMETER_NAMES` (20,): d phi / d ratio_k
    = n^T (tr(E_k) / 2 1 - E_k) n, n phi's eigenvector, E_k ratio k's unit matrix."""
    values, vectors = np.linalg.eigh(second_moments(x[6:11]))
    n = vectors[:, 0]
    a = np.zeros(20)
    for k, (i, j) in enumerate(RATIO_ENTRIES):
        E = np.zeros((3, 3))
        E[i, j] = E[j, i] = 1.0
        a[6 + k] = 0.5 * np.trace(E) - n @ E @ n
    return float(values[0]), a


def _on_edge(A: np.ndarray, g: np.ndarray, phi: float, a: np.ndarray, C: np.ndarray | None, tol: float) -> bool:
    """Converged onto the physical set's edge phi = 0, the constrained minimum's first-order (KKT)
    conditions to `tol` (Nocedal & Wright §12.3, one active constraint): the unconstrained
    Gauss-Newton step leaves the set (a . dx < 0: the data would have an impossible inertia), the
    edge lies within sqrt(tol) of phi's standard deviation (phi^2 <= tol a^T A^-1 a), and the step
    along the edge, the Newton decrement with a's direction projected out, is below tol.
    A, g are over the fit's parameters, a over the reported ones (C takes it across)."""
    a = a if C is None else C.T @ a
    d = np.sqrt(np.maximum(np.diag(A), 1e-300))
    try:
        Ag, Aa = np.linalg.solve(A / np.outer(d, d), np.column_stack([g / d, a / d])).T / d
    except np.linalg.LinAlgError:
        return False
    var = float(a @ Aa)
    if var <= 0 or float(a @ Ag) <= 0:  # the Gauss-Newton step -A^-1 g keeps phi from falling
        return False
    along = float(g @ Ag) - float(a @ Ag) ** 2 / var
    return phi**2 <= tol * var and along <= tol


@dataclass(frozen=True)
class _Solution:
    """Levenberg-Marquardt's end: the parameters, residuals and Jacobian there, the accepted
    steps taken and whether it met its tolerance (else it ran out of iterations or of damping)."""

    x: np.ndarray
    r: np.ndarray
    J: np.ndarray
    iterations: int
    converged: bool


def _levenberg_marquardt(model, x, chain=None, retract=None, accelerate=None, edge=None,
                        iterations: int = MAX_ITERATIONS) -> _Solution:
    """Minimise |r(x)|^2 by Levenberg-Marquardt steps (J^T J + mu diag(J^T J)) dx = -J^T r (Nocedal
    & Wright, Numerical Optimization, 2nd ed., §10.3), J = model's Jacobian times chain(x); one
    residual-and-Jacobian evaluation per accepted step (scipy's MINPACK driver takes about three
    times as many propagations of the tumble, each the whole window's sensitivities).

    Converged when the Gauss-Newton step would move the estimate by no more than DECREMENT of its
    own standard deviation (`_newton_decrement` against the residual's variance per degree of
    freedom: a scale-free test, whatever the noise's units), or when a step moves no parameter by
    more than STEP_TOLERANCE of its size, or absolutely for a parameter near 0 (noise-free data, whose
    residual is round-off).

    Every trial is propagated with its sensitivities: with Nielsen's damping nearly all are
    accepted, and one propagated without them to be judged and again with them when accepted cost
    a propagation more a step (the bench's case: 0.72 s, now 0.59)."""
    chain = chain or (lambda x: None)
    retract = retract or (lambda x, dx: x + dx)
    r, J = model(x, True)
    cost, mu, grow = float(r @ r), 1e-3, 2.0
    dof = max(1, len(r) - len(x))
    C = chain(x)  # at the current x: a rejected step keeps it
    A, g = _normal_equations(J, r, C)
    accepted = 0
    for _ in range(iterations):
        tol = DECREMENT**2 * cost / dof
        phi, a = edge(x) if edge is not None else (0.0, None)
        # judged over the reported parameters: at the edge the chart's chain is singular (a
        # log-pivot at -infinity), and its normal equations with it; the test is invariant elsewhere
        on_edge = a is not None and _on_edge(*_normal_equations(J, r, None), phi, a, None,
                                             EDGE_TOLERANCE**2 * cost / dof)
        if _newton_decrement(A, g) <= tol or on_edge:
            return _Solution(x, r, J, accepted, True)
        D = np.maximum(np.diag(A), 1e-300)
        dx = -np.linalg.solve(A + mu * np.diag(D), g)
        if np.all(np.abs(dx) <= STEP_TOLERANCE * (np.abs(x) + 1.0)):
            return _Solution(x, r, J, accepted, True)  # no step, accepted or not, would move a parameter
        # the linear model's reduction of |r|^2: -(2 g.dx + dx^T A dx) = dx^T (mu D) dx - g.dx
        predicted = float(mu * (D * dx) @ dx - g @ dx)
        if accelerate is not None:
            dx = dx + accelerate(x, r, J, dx, A + mu * np.diag(D), C)
        trial = retract(x, dx)
        r_new, J_new = model(trial, True)
        cost_new = float(r_new @ r_new)
        if np.isfinite(cost_new) and cost_new <= cost:
            rho = (cost - cost_new) / predicted if predicted > 0 else 0.0
            x, accepted = trial, accepted + 1
            # Nielsen's damping: mu follows the gain ratio rho (a model that over-promises, rho
            # below 1/2, keeps or raises mu), rather than mu / 10 and a rejection next
            mu, grow = max(mu * max(1 / 3, 1 - (2 * rho - 1) ** 3), 1e-12), 2.0
            r, J, cost = r_new, J_new, cost_new
            C = chain(x)
            A, g = _normal_equations(J, r, C)  # only when J changes: a rejected step keeps them
        else:
            mu, grow = mu * grow, 2 * grow
            if mu > 1e12:
                break
    return _Solution(x, r, J, accepted, False)


def estimate(meas: PoseMeasurements, noise=None) -> TargetEstimate:
    """Fit the target's torque-free motion to pose measurements (3D, or the plane's constant turn).
    noise: (sigma_p, sigma_a); default the measurements' own (simulated), else estimated from the
    residuals. Raises NotConverged (a fit that did not meet its tolerance) rather than return it."""
    n = len(meas.t)
    if n < MIN_SAMPLES:
        raise UserError(f"{n} pose measurements: expected at least {MIN_SAMPLES}")
    if meas.planar:
        x, cov, over, sigma = _fit(meas, noise, lambda x, sigma, jac: _planar_residuals_and_jacobian(meas, x, sigma, jac),
                                   _planar_initial_guess(meas), 2 * n, (6, 2),
                                   "a target that does not turn hides its centre of mass's offset")
        state = _planar_state(meas.t[0], x)
        G = planar_twist_jacobian(state)
        return TargetEstimate(state, cov, planar_twist_of(state), G @ cov @ G.T, np.zeros(0), np.zeros((0, 0)), over,
                              sigma, n)
    R_ref = meas.rotation[0]
    x, cov, over, sigma = _fit(meas, noise, lambda x, sigma, jac: _residuals_and_jacobian(meas, R_ref, x, sigma, jac),
                               _initial_guess(meas), 3 * n, (10, 10),
                               "a spin about a principal axis hides the inertia ratios", _chain, _retract, _edge,
                               lambda x, cov: _heading(_state(meas.t[0], R_ref, x), cov))
    state = _state(meas.t[0], R_ref, x)
    G = twist_jacobian(state)
    return TargetEstimate(state, cov, twist_of(state), G @ cov @ G.T, state.ratios, cov[6:11, 6:11], over, sigma, n)


def _fit(meas: PoseMeasurements, noise, residuals, x0: np.ndarray, m: int, unknowns: tuple[int, int], hidden: str,
         chain=None, retract=None, edge=None, boundary=None):
    """The batch fit: Levenberg-Marquardt on residuals(x, sigma, jacobian) (the m position rows
    first, then the attitude's; the Jacobian over the reported parameters, chain(x) to the fit's),
    the noise per channel from its own residuals when not given (each channel's unknowns
    `unknowns` off its degrees of freedom), the consistency check and the covariance of the
    reported parameters, (J^T J)^-1: for the ratios the delta method through the physical
    parametrisation, D (J_p^T J_p)^-1 D^T with J_p = J D, is that same matrix, taken here without
    D's conditioning. A fit that does not converge raises NotConverged, with what boundary(x, cov)
    says of where it was heading. Returns (x, covariance, residual over noise, (sigma_p, sigma_a))."""
    given = noise if noise is not None else meas.noise
    sigma = np.array([1.0, 1.0]) if given is None else np.maximum(np.array(given, float), [1e-12, 1e-12])
    model = lambda x, jac: residuals(x, sigma, jac)  # noqa: E731
    fit = _levenberg_marquardt(model, x0, chain, retract, _geodesic_acceleration(model, retract or np.add), edge)
    x, r, J = fit.x, fit.r, fit.J
    dof = max(1, len(r) - len(x))
    if given is None:  # each channel's variance from its own residuals
        m_a = len(r) - m
        scale = np.array([math.sqrt(r[:m] @ r[:m] / (m - unknowns[0])), math.sqrt(r[m:] @ r[m:] / (m_a - unknowns[1]))])
        sigma = sigma * scale
        # the residuals and their Jacobian are each channel's over its sigma: rescaled, not recomputed
        rows = np.repeat(1.0 / scale, [m, m_a])
        r, J = r * rows, J * rows[:, None]
    over = math.sqrt(float(r @ r) / dof)
    if given is not None and over > INCONSISTENT and min(given) > 0:
        raise UserError(f"the pose measurements do not fit a torque-free rigid body: residual {over:.3g} times "
                        "their noise (inconsistent samples, or a target under torque)")
    if not fit.converged:
        cov = _covariance(J) if boundary else None
        raise NotConverged(f"the pose fit did not converge in {MAX_ITERATIONS} iterations ({fit.iterations} steps "
                           f"taken; residual {over:.3g} times the noise){boundary(x, cov) if boundary else ''}: the window "
                           "does not determine the target's motion well enough; measure longer")
    cov = _covariance(J)
    if cov is None:
        raise UserError(f"the pose measurements do not determine the target's motion (a singular fit: too short a "
                        f"window, or {hidden})") from None
    return x, cov, over, (float(sigma[0]), float(sigma[1]))


def twist_of(state: TargetState) -> np.ndarray:
    """The link origin's world-axis twist (v, omega) of a target state."""
    w = state.rotation @ state.omega
    return np.concatenate([state.com_velocity - np.cross(w, state.rotation @ state.com_offset), w])


def twist_jacobian(state: TargetState) -> np.ndarray:
    """d(twist_of)/d(parameters), (6, 20): omega_w = R omega, v = v_com - omega_w x (R c)."""
    R, w_b, c = state.rotation, state.omega, state.com_offset
    w, a = R @ w_b, R @ c
    dw = np.zeros((3, 20))
    dw[:, :3] = -R @ so3.hat(w_b)
    dw[:, 3:6] = R
    da = np.zeros((3, 20))
    da[:, :3] = -R @ so3.hat(c)
    da[:, 17:20] = R
    dv = np.zeros((3, 20))
    dv[:, 14:17] = np.eye(3)
    dv += so3.hat(a) @ dw - so3.hat(w) @ da
    return np.vstack([dv, dw])


def planar_twist_of(state: TargetState) -> np.ndarray:
    """The plane's twist (v_x, v_y, omega) of the link origin: v_com - omega S (R c)."""
    w = state.omega[2]
    a = state.rotation[:2, :2] @ state.com_offset[:2]
    return np.array([state.com_velocity[0] + w * a[1], state.com_velocity[1] - w * a[0], w])


def planar_twist_jacobian(state: TargetState) -> np.ndarray:
    """d(planar_twist_of)/d(`PLANAR_PARAMETER_NAMES`), (3, 8); d(R c)/dtheta = S R c, d(R c)/dc = R."""
    w = state.omega[2]
    R = state.rotation[:2, :2]
    a = R @ state.com_offset[:2]
    G = np.zeros((3, 8))
    G[0, 0], G[0, 1], G[0, 4], G[0, 6:8] = w * a[0], a[1], 1.0, w * R[1]
    G[1, 0], G[1, 1], G[1, 5], G[1, 6:8] = w * a[1], -a[0], 1.0, -w * R[0]
    G[2, 1] = 1.0
    return G


__all__ = ["TargetEstimate", "estimate", "point_jacobian", "planar_point_jacobian", "planar_twist_of", "twist_of",
           "ratios_of"]
