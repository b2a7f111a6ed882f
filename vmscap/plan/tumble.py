"""The target's torque-free motion: Euler's equations with its full inertia tensor, and a uniformly
moving centre of mass.

A free rigid body keeps its linear momentum (the centre of mass moves uniformly) and its angular
momentum about the centre of mass, h = R J omega (world axes), while its body rates obey Euler's
equations J omega-dot = -omega x J omega (J the inertia about the centre of mass in body axes,
omega the body-axis angular velocity) and its attitude R-dot = R [omega]x. Both are integrated
on the unit quaternion, renormalised at every sample, by Chebyshev-Picard segments (`chebyshev`:
the whole segment's nodes in one vectorised evaluation an iteration; the estimator propagates its
window ~60 times), or by vmscap's DOP853 (`rk`) where a segment will not converge. Torque-free
motion fixes J only up to scale (any multiple of J gives the same motion): the shape `J / J_zz`,
whose five entries (J_xx, J_yy, J_xy, J_xz, J_yz)/J_zz are the inertia ratios an estimator can
recover (Aghili 2012, §III). In the plane the body turns at its constant rate about z.

With `sensitivities=True` the variational equations ride along: for the 11 parameters
(d theta_0, d omega_0, d ratios) the attitude perturbation Phi (R -> R exp([Phi dp]x), body axes)
and the body-rate perturbation W obey Phi-dot = -[omega]x Phi + W,
W-dot = J^-1 ([J omega]x - [omega]x J) W - J^-1 (E_k omega-dot + omega x E_k omega) (the last term on
ratio k's column only, E_k its unit matrix): the Jacobian of the estimator (`estimate`) and the
growth of the prediction's uncertainty with the horizon. The attitude's three columns need no
integration: turning the initial attitude turns the whole motion in the world, Phi = R(t)^T R_0,
W = 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import UserError
from ..kinematics import quaternion_of, quaternion_rate, rotation_of
from ..results import frozen_arrays
from ..rk import dop853
from . import chebyshev

#: The inertia ratios' names, in the estimator's order.
RATIO_NAMES = ("J_xx/J_zz", "J_yy/J_zz", "J_xy/J_zz", "J_xz/J_zz", "J_yz/J_zz")
#: The entry (row, column) of J each ratio divides by J_zz, in the same order.
RATIO_ENTRIES = ((0, 0), (1, 1), (0, 1), (0, 2), (1, 2))
#: Parameters the sensitivities are taken with respect to: attitude (3), body rate (3), ratios (5).
N_DYNAMIC = 11
#: Of them, integrated (body rate, ratios): the attitude's columns are in closed form (`propagate`).
N_INTEGRATED = 8
#: The integrator's tolerances: the prediction is the estimator's model, tight enough that a
#: noise-free fit recovers the truth to 1e-8.
RTOL, ATOL = 1e-12, 1e-14
#: Chebyshev-Picard segments (`chebyshev`): the most the body turns over one at first (rad,
#: |omega| T), the iterations one may take, and how much shorter than the first a segment may be
#: halved to before DOP853 takes the motion (Euler's equations far faster than the turn: a stiff,
#: needle-like trial inertia).
SEGMENT_TURN, PICARD_ITERATIONS, MAX_HALVING = 2.0, 40, 64


def ratios_of(J: np.ndarray) -> np.ndarray:
    """The five inertia ratios of an inertia tensor (any scale)."""
    J = np.asarray(J, float)
    return np.array([J[i, j] / J[2, 2] for i, j in RATIO_ENTRIES])


def shape_of(ratios) -> np.ndarray:
    """The inertia shape J / J_zz of five ratios."""
    J = np.eye(3)
    for value, (i, j) in zip(ratios, RATIO_ENTRIES):
        J[i, j] = J[j, i] = value
    return J


def _unit(k: int) -> np.ndarray:
    E = np.zeros((3, 3))
    i, j = RATIO_ENTRIES[k]
    E[i, j] = E[j, i] = 1.0
    return E


_UNITS = np.array([_unit(k) for k in range(5)])


def _hat_many(v: np.ndarray) -> np.ndarray:
    """[v]x of each row of (..., 3), (..., 3, 3)."""
    out = np.zeros((*v.shape[:-1], 3, 3))
    out[..., 0, 1], out[..., 0, 2], out[..., 1, 2] = -v[..., 2], v[..., 1], -v[..., 0]
    out[..., 1, 0], out[..., 2, 0], out[..., 2, 1] = v[..., 2], -v[..., 1], v[..., 0]
    return out


_HATS = _hat_many(np.eye(3))  # [e_i]x
_QUATERNION_RATE = quaternion_rate(np.eye(4)[None, :, :], np.eye(3)[:, None, :]).reshape(12, 4)  # [omega_j q_k, :]
_cross = np.einsum("iab,kbj->ijak", _HATS, _UNITS)  # [i, j, :, k] = e_i x E_k e_j
_RATIO_CROSS = 0.5 * (_cross + np.swapaxes(_cross, 0, 1))


def _euler_coefficients(J: np.ndarray, Jinv: np.ndarray) -> np.ndarray:
    """Euler's omega-dot = J^-1 (-omega x J omega) = sum_ij omega_i omega_j G_ij as its symmetric
    coefficients G (3, 3, 3): G_ij = -J^-1 (e_i x J e_j + e_j x J e_i) / 2."""
    G = -(np.swapaxes(_HATS @ J, 1, 2) @ Jinv.T)  # [i, j, :] = -J^-1 (e_i x J e_j): _HATS[i] @ J's column j
    return 0.5 * (G + np.swapaxes(G, 0, 1))


def _state_map(J: np.ndarray, Jinv: np.ndarray) -> np.ndarray:
    """x' = [omega (x) q, omega (x) omega] M for x = (q, omega) (7,), M (21, 7): the quaternion's
    rate bilinear in (omega, q), Euler's equations quadratic in omega; every node in one product."""
    M = np.zeros((21, 7))
    M[:12, :4] = _QUATERNION_RATE
    M[12:, 4:] = _euler_coefficients(J, Jinv).reshape(9, 3)
    return M


def _variational_maps(J: np.ndarray, Jinv: np.ndarray):
    """The variational equations' coefficients as polynomials in omega (body rates and ratios'
    columns of (Phi, W), 6 x 8): A(omega) = K0 + sum_i omega_i Kw_i, linear since
    A = [[-[omega]x, 1], [0, J^-1 ([J omega]x - [omega]x J)]], and the ratios' forcing
    J^-1 (E_k omega-dot + omega x E_k omega) = sum_ij omega_i omega_j F_ij, quadratic (Euler's
    omega-dot is: `_euler_coefficients`). Returns K0 (36,), Kw (3, 36), F (9, 15)."""
    K = np.zeros((4, 6, 6))
    K[0, :3, 3:] = np.eye(3)
    K[1:, :3, :3] = -_HATS
    K[1:, 3:, 3:] = Jinv @ (_hat_many(J.T) - _HATS @ J)  # [J e_i]x: rows of J^T are J's columns
    # the forcing's coefficients: J^-1 (E_k G_ij + (e_i x E_k e_j + e_j x E_k e_i) / 2)
    F = np.einsum("ab,ijbk->ijak", Jinv, np.einsum("kab,ijb->ijak", _UNITS, _euler_coefficients(J, Jinv)) + _RATIO_CROSS)
    return K[0].ravel(), K[1:].reshape(3, 36), F.reshape(9, 15)


def _variational_terms(w: np.ndarray, maps, p: int) -> tuple[np.ndarray, np.ndarray]:
    """(A, b) of the variational equations Y' = A Y + b at body rates w (L, 3), Y = (Phi, W)'s p
    integrated columns (6, p): A (L, 6, 6), b (L, 6, p) the ratios' forcing, from the polynomial
    coefficients `maps` (`_variational_maps`). One form for both integrators."""
    K0, Kw, Fww = maps
    A = (K0 + w @ Kw).reshape(-1, 6, 6)
    b = np.zeros((len(w), 6, p))
    b[:, 3:, 3:] = -((w[:, :, None] * w[:, None, :]).reshape(-1, 9) @ Fww).reshape(-1, 3, 5)
    return A, b


@dataclass(frozen=True, eq=False)
class TargetState:
    """The target at time `t` (s): attitude `rotation` (world <- body), body-axis angular velocity
    `omega` (rad/s), inertia `inertia` about the centre of mass in body axes (any scale), centre
    of mass `com` and its velocity `com_velocity` (world, m and m/s), and `com_offset`, the centre
    of mass in the body (link) frame (m). `planar`: the plane's target, turning about z."""

    t: float
    rotation: np.ndarray
    omega: np.ndarray
    inertia: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_offset: np.ndarray
    planar: bool = False

    def __post_init__(self):
        frozen_arrays(self)
        object.__setattr__(self, "t", float(self.t))

    @classmethod
    def from_pose(cls, t: float, kinematics, pose, twist, inertia, com_offset) -> "TargetState":
        """From the satellite's configuration (its link frame's pose: (x, y, theta) in the plane,
        (x, y, z, qx, qy, qz, qw) in space) and world-axis twist (v, omega) of the link origin."""
        pose, twist = np.asarray(pose, float), np.asarray(twist, float)
        c = np.asarray(com_offset, float)
        if kinematics.planar:
            R = kinematics.rotation(pose)
            origin = np.array([pose[0], pose[1], 0.0])
            v_o, w = np.array([twist[0], twist[1], 0.0]), np.array([0.0, 0.0, twist[2]])
        else:
            R = rotation_of(pose[3:7])
            origin, v_o, w = pose[:3], twist[:3], twist[3:]
        arm = R @ c
        return cls(t, R, R.T @ w, inertia, origin + arm, v_o + np.cross(w, arm), c, kinematics.planar)

    @classmethod
    def from_scenario(cls, scenario) -> "TargetState":
        """The scenario's satellite just before its own capture instant (t = 0)."""
        sat = scenario.satellite
        return cls.from_pose(0.0, scenario.kinematics, scenario.psi0, scenario.satellite_twist,
                             sat.inertia.rotational, sat.inertia.com)

    @property
    def ratios(self) -> np.ndarray:
        return ratios_of(self.inertia)

    def angular_momentum(self) -> np.ndarray:
        """h = R J omega about the centre of mass, world axes, per unit of the inertia's scale."""
        return self.rotation @ (self.inertia @ self.omega)


@dataclass(frozen=True, eq=False)
class Tumble:
    """The target's predicted motion at times `t`: attitude `rotation` (N, 3, 3), body rates
    `omega` (N, 3), centre of mass `com` (N, 3); with sensitivities, `phi` and `w` (N, 3, 11) as
    the module's docstring defines them."""

    state: TargetState
    t: np.ndarray
    rotation: np.ndarray
    omega: np.ndarray
    com: np.ndarray
    phi: np.ndarray | None = None
    w: np.ndarray | None = None

    def __post_init__(self):
        frozen_arrays(self)

    @property
    def world_omega(self) -> np.ndarray:
        return np.einsum("nij,nj->ni", self.rotation, self.omega)

    @property
    def origin(self) -> np.ndarray:
        """The body (link) frame's origin in the world, (N, 3)."""
        return self.com - self.rotation @ self.state.com_offset

    def origin_velocity(self) -> np.ndarray:
        """The link origin's velocity, world axes: v_com + omega x (origin - com)."""
        arm = -(self.rotation @ self.state.com_offset)
        return self.state.com_velocity + np.cross(self.world_omega, arm)

    def pose(self, i: int, kinematics) -> np.ndarray:
        """The satellite's configuration at sample i (its link frame's pose)."""
        return kinematics.pose(self.origin[i], self.rotation[i])

    def twist(self, i: int, kinematics) -> np.ndarray:
        """The satellite's world-axis twist (v, omega) of its link origin at sample i (the plane's rows)."""
        w = np.concatenate([self.origin_velocity()[i], self.world_omega[i]])
        return w[list(kinematics.twist_rows)]

    def state_at(self, i: int) -> TargetState:
        """The target's state at sample i: a start for a short propagation from there."""
        s = self.state
        return TargetState(self.t[i], self.rotation[i], self.omega[i], s.inertia, self.com[i], s.com_velocity,
                           s.com_offset, s.planar)

    def point(self, body_point) -> np.ndarray:
        """A body-fixed point (body frame, m) in the world at every sample, (N, 3)."""
        return self.origin + self.rotation @ np.asarray(body_point, float)


def euler_rates(J: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """omega-dot = J^-1 (-omega x J omega): Euler's equations, torque-free."""
    return np.linalg.solve(J, -np.cross(omega, J @ omega))


def propagate(state: TargetState, times, sensitivities: bool = False, rtol: float = RTOL, atol: float = ATOL) -> Tumble:
    """The torque-free motion from `state` sampled at `times` (s, increasing, none before state.t)."""
    times = np.asarray(times, float)
    if times.ndim != 1 or len(times) == 0 or np.any(np.diff(times) < 0) or times[0] < state.t - 1e-12:
        raise UserError("times must increase from the state's instant")
    n = len(times)
    com = state.com + np.outer(times - state.t, state.com_velocity)
    if state.planar:  # about z at a constant rate: the plane's torque-free motion
        angle = math.atan2(state.rotation[1, 0], state.rotation[0, 0]) + state.omega[2] * (times - state.t)
        R = np.zeros((n, 3, 3))
        R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1] = np.cos(angle), -np.sin(angle), np.sin(angle), np.cos(angle)
        R[:, 2, 2] = 1.0
        return Tumble(state, times, R, np.tile(state.omega, (n, 1)), com)
    J = state.inertia / state.inertia[2, 2]
    Jinv = np.linalg.inv(J)
    p = N_INTEGRATED if sensitivities else 0
    x0 = np.zeros(7 + 6 * p)
    x0[:4], x0[4:7] = quaternion_of(state.rotation), state.omega
    if p:
        x0[7 + 3 * p:] = np.eye(3, p).ravel()  # d omega_0
    X = _spectral(J, Jinv, x0, state.t, times, p, rtol, atol)
    if X is None:
        grid = times if times[0] == state.t else np.concatenate([[state.t], times])
        X = dop853(_stepwise_rhs(J, Jinv, p), x0, grid, rtol, atol)[len(grid) - n:]
    quat = X[:, :4] / np.linalg.norm(X[:, :4], axis=1, keepdims=True)
    R = rotation_of(quat)
    phi = w = None
    if p:
        # d theta_0: a turn of the initial attitude is a turn of the whole motion in the world
        # (torque-free: Euler's equations do not see the attitude), R(t) -> R_0 exp(d) R_0^T R(t),
        # so Phi = R(t)^T R_0 and W = 0, in closed form
        phi, w = np.zeros((n, 3, N_DYNAMIC)), np.zeros((n, 3, N_DYNAMIC))
        phi[:, :, :3] = np.swapaxes(R, 1, 2) @ state.rotation
        phi[:, :, 3:] = X[:, 7:7 + 3 * p].reshape(n, 3, p)
        w[:, :, 3:] = X[:, 7 + 3 * p:].reshape(n, 3, p)
    return Tumble(state, times, R, X[:, 4:7], com, phi, w)


def _spectral(J: np.ndarray, Jinv: np.ndarray, x0: np.ndarray, t0: float, times: np.ndarray, p: int, rtol: float,
              atol: float) -> np.ndarray | None:
    """The motion (q, omega, then Phi and W's p integrated columns) at `times` by Chebyshev-Picard
    segments (`chebyshev`): on each, Picard's iteration for the state, then the variational
    equations, linear, along it, each to a tenth of atol + rtol |x| and resolved to that by the
    series' tail. A segment first spans SEGMENT_TURN of the body's turn, halved until it
    converges and is resolved; None when that takes a segment MAX_HALVING times shorter (a trial
    inertia so elongated that Euler's equations stiffen): DOP853 takes it."""
    span = float(times[-1]) - t0
    out = np.empty((len(times), len(x0)))
    if span <= 0:
        out[:] = x0
        return out
    M = _state_map(J, Jinv)
    maps = _variational_maps(J, Jinv) if p else None

    def f(X):
        w = X[:, 4:7]
        return np.concatenate([(w[:, :, None] * X[:, None, :4]).reshape(-1, 12),
                               (w[:, :, None] * w[:, None, :]).reshape(-1, 9)], axis=1) @ M

    def segment(x, half):
        scale = np.r_[np.full(4, atol + rtol), np.full(3, atol + rtol * float(np.linalg.norm(x[4:7])))]
        X = chebyshev.picard(f, x[:7], half, scale, PICARD_ITERATIONS)
        if X is None or not chebyshev.resolved(X, scale):
            return None
        if not p:
            return X
        A, b = _variational_terms(X[:, 4:7], maps, p)
        Y0 = x[7:].reshape(6, p)
        Y = chebyshev.linear_picard(A, b, Y0, half, rtol, atol, PICARD_ITERATIONS)
        if Y is None or not chebyshev.resolved(Y, atol + rtol * float(np.abs(Y).max())):
            return None
        return np.concatenate([X, Y.reshape(len(X), -1)], axis=1)

    first = SEGMENT_TURN / max(float(np.linalg.norm(x0[4:7])), 1e-300)
    length = min(span, first)
    t, x, done = t0, x0, 0
    t_end = float(times[-1])
    while done < len(times):
        if length < first / MAX_HALVING:
            return None
        length = min(length, t_end - t)
        nodal = segment(x, 0.5 * length)
        if nodal is None:
            length *= 0.5
            continue
        last = len(times) if length == t_end - t else int(np.searchsorted(times, t + length, side="right"))
        out[done:last] = chebyshev.interpolate(nodal, 2.0 * (times[done:last] - t) / length - 1.0)
        t, x, done = t + length, nodal[-1], last
    return out


def _stepwise_rhs(J: np.ndarray, Jinv: np.ndarray, p: int):
    """The right-hand side for DOP853: (q, omega) and, p > 0, the variational equations' columns."""
    (j00, j01, j02), (j10, j11, j12), (j20, j21, j22) = J.tolist()
    (i00, i01, i02), (i10, i11, i12), (i20, i21, i22) = Jinv.tolist()
    maps = _variational_maps(J, Jinv) if p else None

    def rhs(t, x):
        # Euler's equations and the quaternion's rate in floats: numpy's calls on 3-vectors cost
        # more than the arithmetic
        qx, qy, qz, qw, wx, wy, wz = x[:7].tolist()
        hx, hy, hz = j00 * wx + j01 * wy + j02 * wz, j10 * wx + j11 * wy + j12 * wz, j20 * wx + j21 * wy + j22 * wz
        tx, ty, tz = wz * hy - wy * hz, wx * hz - wz * hx, wy * hx - wx * hy  # -w x J w
        out = np.empty_like(x)
        # q-dot = 1/2 q (x) (omega, 0), body rates (`kinematics.quaternion_rate`)
        out[:7] = (0.5 * (qw * wx + qy * wz - qz * wy), 0.5 * (qw * wy + qz * wx - qx * wz),
                   0.5 * (qw * wz + qx * wy - qy * wx), -0.5 * (qx * wx + qy * wy + qz * wz),
                   i00 * tx + i01 * ty + i02 * tz, i10 * tx + i11 * ty + i12 * tz, i20 * tx + i21 * ty + i22 * tz)
        if p:
            # (Phi, W) stacked (6, p): A(omega) (Phi, W) plus the ratios' forcing, both polynomial
            # in omega (`_variational_maps`): two small products, not a dozen 3 x 3 ones
            A, b = _variational_terms(x[None, 4:7], maps, p)
            out[7:] = (A[0] @ x[7:].reshape(6, p) + b[0]).ravel()
        return out

    return rhs
