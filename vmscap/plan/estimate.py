"""The target's state and inertia ratios from pose measurements: a batch least-squares fit on SO(3).

Unknowns (20): the attitude at the first sample (a right perturbation of a reference), the body
rates there, the five inertia ratios (`tumble.RATIO_NAMES`; torque-free motion fixes the inertia
only up to scale, Aghili 2012, §III), the centre of mass and its velocity (world) and the centre of
mass's offset in the body frame. Residuals: each sample's position error over sigma_p and its
attitude error log(R_measured^T R_predicted) over sigma_a. The Jacobian is exact: the torque-free
motion's variational equations (`tumble.propagate(sensitivities=True)`) and the inverse right
Jacobian of SO(3)'s logarithm.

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

from ..errors import UserError
from ..results import frozen_arrays
from . import so3
from .measure import MIN_SAMPLES, PoseMeasurements
from .tumble import N_DYNAMIC, RATIO_NAMES, TargetState, Tumble, propagate, ratios_of, shape_of

PARAMETER_NAMES = ("dtheta_x", "dtheta_y", "dtheta_z", "omega_x", "omega_y", "omega_z", *RATIO_NAMES,
                   "com_x", "com_y", "com_z", "vcom_x", "vcom_y", "vcom_z", "c_x", "c_y", "c_z")
#: The plane's unknowns: angle and rate at the first sample, centre of mass, its velocity, its offset.
PLANAR_PARAMETER_NAMES = ("theta", "omega_z", "com_x", "com_y", "vcom_x", "vcom_y", "c_x", "c_y")
#: Residual over noise above which the measurements do not fit any torque-free motion.
INCONSISTENT = 5.0
#: The initial rates come from the attitude change over this long a stretch (s), at least.
RATE_SPAN = 1.0
#: Levenberg-Marquardt's limits: iterations, and the relative step that ends them.
MAX_ITERATIONS, STEP_TOLERANCE = 50, 1e-10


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


def _state(t0: float, R_ref: np.ndarray, x: np.ndarray) -> TargetState:
    return TargetState(t0, R_ref @ so3.exp(x[:3]), x[3:6], shape_of(x[6:11]), x[11:14], x[14:17], x[17:20])


def _residuals_and_jacobian(meas: PoseMeasurements, R_ref, x, sigma, jacobian: bool):
    state = _state(meas.t[0], R_ref, x)
    tb = propagate(state, meas.t, sensitivities=jacobian)
    n = len(meas.t)
    c = state.com_offset
    pos = tb.com - tb.rotation @ c
    r_pos = (pos - meas.position) / sigma[0]
    r_att = so3.log_many(np.swapaxes(meas.rotation, 1, 2) @ tb.rotation) / sigma[1]
    r = np.concatenate([r_pos.ravel(), r_att.ravel()])
    if not jacobian:
        return r, None
    Jr = np.linalg.inv(so3.right_jacobian_inverse(x[:3]))  # d(R_ref exp(x)) = R_0 exp([Jr dx]x)
    assert tb.phi is not None
    phi = tb.phi.copy()
    phi[:, :, :3] = phi[:, :, :3] @ Jr
    J_pos = point_jacobian(Tumble(state, tb.t, tb.rotation, tb.omega, tb.com, phi, tb.w), np.zeros(3)) / sigma[0]
    J_att = np.zeros((n, 3, 20))
    J_att[:, :, :N_DYNAMIC] = so3.right_jacobian_inverse_many(r_att * sigma[1]) @ phi
    J_att /= sigma[1]
    return r, np.concatenate([J_pos.reshape(-1, 20), J_att.reshape(-1, 20)])


def _initial_guess(meas: PoseMeasurements) -> np.ndarray:
    """Rates from the attitude change over the first RATE_SPAN s (constant-rate rotation), a
    spherical inertia, and the centre of mass's track by linear least squares on the measured
    attitudes: x_i = com_0 + v (t_i - t_0) - R_i c."""
    t, R = meas.t - meas.t[0], meas.rotation
    k = min(len(t) - 1, max(1, int(np.searchsorted(t, RATE_SPAN))))
    omega = so3.log(R[0].T @ R[k]) / t[k]
    return np.concatenate([np.zeros(3), omega, [1.0, 1.0, 0.0, 0.0, 0.0], _track(t, R, meas.position)])


def _covariance(J: np.ndarray) -> np.ndarray | None:
    """(J^T J)^-1 by the SVD of J with its columns scaled to unit norm: the parameters' scales
    (rad/s, ratios, metres) differ by orders of magnitude, and forming J^T J squares that."""
    scale = np.linalg.norm(J, axis=0)
    if np.any(scale == 0):
        return None
    # J = Q R: J's singular values and right vectors are R's (20 x 20); the tall SVD's cost is
    # the left vectors, which the covariance does not need
    _, sv, Vt = np.linalg.svd(np.linalg.qr(J / scale, mode="r"))
    if sv[-1] <= 1e-12 * sv[0]:
        return None
    B = Vt.T / sv
    return (B @ B.T) / np.outer(scale, scale)


def _normal_equations(J: np.ndarray, r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(J^T J, J^T r). J^T J by numpy's own loop (einsum), not BLAS: a (6n, 20) product is small,
    and OpenBLAS's threads, when the cores are busy, made it 50 times slower (2.6 ms, not 0.05;
    the estimator's whole time on a loaded two-core machine was mostly this wait)."""
    return np.einsum("ki,kj->ij", J, J), r @ J


def _levenberg_marquardt(model, x, iterations: int = MAX_ITERATIONS) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Minimise |r(x)|^2 by Levenberg-Marquardt steps (J^T J + mu diag(J^T J)) dx = -J^T r; one
    residual-and-Jacobian evaluation per accepted step (scipy's MINPACK driver takes about three
    times as many propagations of the tumble, each the whole window's sensitivities). Stops when a
    step moves no parameter by more than STEP_TOLERANCE of its size. Returns (x, r, J) there.

    A trial right after a rejected one (mu ten times larger) is nearly always accepted: it is
    propagated with its sensitivities at once, rather than once without to be judged and once
    more with them when accepted (measured: a third of the trials, one propagation each)."""
    r, J = model(x, True)
    cost, mu = float(r @ r), 1e-3
    A, g = _normal_equations(J, r)
    with_jacobian = False
    for _ in range(iterations):
        D = np.diag(np.maximum(np.diag(A), 1e-300))
        dx = -np.linalg.solve(A + mu * D, g)
        if np.all(np.abs(dx) <= STEP_TOLERANCE * (np.abs(x) + STEP_TOLERANCE)):
            break  # converged: no step, accepted or not, would move a parameter
        trial = x + dx
        r_new, J_new = model(trial, with_jacobian)
        cost_new = float(r_new @ r_new)
        if np.isfinite(cost_new) and cost_new <= cost:
            x, mu = trial, max(mu / 10, 1e-12)
            r, J = (r_new, J_new) if J_new is not None else model(x, True)
            cost = float(r @ r)
            A, g = _normal_equations(J, r)  # only when J changes: a rejected step keeps them
            with_jacobian = False
        else:
            mu *= 10
            with_jacobian = True
            if mu > 1e12:
                break
    return x, r, J


def estimate(meas: PoseMeasurements, noise=None) -> TargetEstimate:
    """Fit the target's torque-free motion to pose measurements (3D, or the plane's constant turn).
    noise: (sigma_p, sigma_a); default the measurements' own (simulated), else estimated from the
    residuals."""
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
                               "a spin about a principal axis hides the inertia ratios")
    # the attitude parameter as a perturbation of the fitted attitude itself
    Jr = np.linalg.inv(so3.right_jacobian_inverse(x[:3]))
    T = np.eye(20)
    T[:3, :3] = Jr
    cov = T @ cov @ T.T
    state = _state(meas.t[0], R_ref, x)
    G = twist_jacobian(state)
    return TargetEstimate(state, cov, twist_of(state), G @ cov @ G.T, x[6:11], cov[6:11, 6:11], over, sigma, n)


def _fit(meas: PoseMeasurements, noise, residuals, x0: np.ndarray, m: int, unknowns: tuple[int, int], hidden: str):
    """The batch fit: Levenberg-Marquardt on residuals(x, sigma, jacobian) (the m position rows
    first, then the attitude's), the noise per channel from its own residuals when not given
    (each channel's unknowns `unknowns` off its degrees of freedom), the consistency check and the
    covariance. Returns (x, covariance, residual over noise, (sigma_p, sigma_a))."""
    given = noise if noise is not None else meas.noise
    sigma = np.array([1.0, 1.0]) if given is None else np.maximum(np.array(given, float), [1e-12, 1e-12])
    x, r, J = _levenberg_marquardt(lambda x, jac: residuals(x, sigma, jac), x0)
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
