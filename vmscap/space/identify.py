"""The satellite's 10 inertial parameters and its pre-impact twist from the arm's joint motion
after a 3D capture.

theta = (m, m c_x, m c_y, m c_z, I_xx, I_xy, I_yy, I_xz, I_yz, I_zz) -- Pinocchio's dynamic
parameters of the satellite about its body frame origin, the dynamics are linear in them -- and
(v, omega), its frame origin's twist before the impact, world axes. The model is the one that made
the data: the impact, the captured tree and the controller holding its guess; the fit is the
planar `nonlinear` one (`identify.nonlinear.levenberg_marquardt`: scaled, SVD, a Jacobian kept
while steps shrink fast), and parameters along null directions of the sensitivities are reported
as not identifiable.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from ..errors import VmscapError
from ..identify.nonlinear import _hidden, levenberg_marquardt, _free_jacobian
from .motion import simulate3d

PARAMS = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz",
          "v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z")
FIT = {"rtol": 1e-9, "atol": 1e-11}


@dataclass(frozen=True)
class Estimate3D:
    theta: np.ndarray
    std: np.ndarray
    identifiable: dict

    @property
    def inertia(self) -> pin.Inertia:
        return pin.Inertia.FromDynamicParameters(self.theta[:10])


class OutputError3D:
    """Arm joint angles of the model minus the data, for a parameter vector theta."""

    def __init__(self, sc, t, data, control, capture):
        self.sc, self.t, self.data, self.control, self.capture = sc, t, data.ravel(), control, capture
        self.calls = 0

    def __call__(self, theta) -> np.ndarray:
        self.calls += 1
        try:
            sc = self.sc.with_satellite(pin.Inertia.FromDynamicParameters(np.asarray(theta[:10])), theta[10:])
            _, Q, _, _, _ = simulate3d(sc, self.capture, control=self.control, times=self.t, **FIT)
        except (VmscapError, ValueError, RuntimeError, np.linalg.LinAlgError):
            return np.full(self.data.shape, np.inf)
        return Q[:, 7:].ravel() - self.data

    def residuals_many(self, thetas) -> np.ndarray:
        return np.array([self(th) for th in thetas])


def measure3d(sc, guess: pin.Inertia, noise: float = 0.0, seed=None, capture=None, duration=10.0, step=0.01):
    """Joint angles of the arm after the capture, the controller holding `guess`."""
    t, Q, _, _, _ = simulate3d(sc, capture, duration=duration, output_step=step,
                               control={"kp": 1.0, "damping_ratio": 1.0, "guess": guess})
    Y = Q[:, 7:]
    if noise > 0:
        Y = Y + np.random.default_rng(seed).normal(0.0, noise, Y.shape)
    return t, Y


def identify3d(sc, t, Y, guess: pin.Inertia, theta0=None, capture=None) -> Estimate3D:
    """Fit theta from the arm's joint angles; theta0 default: the guessed inertia, zero twist (the
    twist is fitted first with the inertia held)."""
    control = {"kp": 1.0, "damping_ratio": 1.0, "guess": guess}
    f = OutputError3D(sc, t, Y, control, capture)
    theta0 = np.concatenate([guess.toDynamicParameters(), np.zeros(6)]) if theta0 is None else np.array(theta0, float)
    m = theta0[0]
    size = float(np.sqrt(np.max(np.abs(theta0[4:10])) / m))  # a body's size, from its inertia
    scale = np.array([m, *(m * size,) * 3, *(m * size**2,) * 6, *(0.05,) * 3, *(0.05,) * 3])
    # the twist first, the inertia held at the guess: at rest nothing moves, and nothing tells
    # the inertia; then everything from there
    twist = np.arange(10, 16)
    theta0, *_ = levenberg_marquardt(f, theta0, scale, twist, max_iter=8, tol=1e-4)
    r0, J_all = _free_jacobian(f, theta0, np.arange(16), 1e-6 * scale)
    hidden = _hidden(J_all * scale, list(range(16)))
    free = [i for i in range(16) if i not in hidden]
    theta, r, J, _ = levenberg_marquardt(f, theta0, scale, free, first=(r0, J_all[:, free]), geodesic=True)
    sigma2 = float(r @ r) / max(r.size - len(free), 1)
    std = np.full(16, np.nan)
    std[free] = np.sqrt(np.clip(np.diag(sigma2 * np.linalg.pinv(J.T @ J)), 0, None))
    return Estimate3D(theta, std, {PARAMS[i]: i not in hidden for i in range(16)})
