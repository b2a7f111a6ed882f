"""SO(3) in numpy: the exponential, the logarithm and the inverse right Jacobian of the log.

A rotation's perturbation is taken on the right, R exp([d]x) (body axes), as Pinocchio's LOCAL
velocities are; the estimator's attitude residuals are log(R_measured^T R_predicted).
"""

from __future__ import annotations

import math

import numpy as np


def hat(w) -> np.ndarray:
    """[w]x: the cross-product matrix of a 3-vector."""
    x, y, z = np.asarray(w, float)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def exp(w) -> np.ndarray:
    """Rodrigues' formula: the rotation by angle |w| about w/|w|."""
    w = np.asarray(w, float)
    theta = float(np.linalg.norm(w))
    K = hat(w)
    if theta < 1e-8:  # the series to second order: exact to round-off at this size
        return np.eye(3) + K + 0.5 * K @ K
    return np.eye(3) + np.sin(theta) / theta * K + (1 - np.cos(theta)) / theta**2 * K @ K


def log(R) -> np.ndarray:
    """The rotation vector w of R (|w| <= pi), exp(w) = R."""
    return np.array(log_floats(R))


def log_floats(R) -> list[float]:
    """`log` as three Python floats (the IK's hot path builds its error vector from them)."""
    R = np.asarray(R, float)
    (r00, r01, r02), (r10, r11, r12), (r20, r21, r22) = R.tolist()
    theta = math.acos(min(1.0, max(-1.0, 0.5 * (r00 + r11 + r22 - 1.0))))
    x, y, z = r21 - r12, r02 - r20, r10 - r01
    if theta < 1e-6:
        c = 1 + theta**2 / 6
        return [0.5 * x * c, 0.5 * y * c, 0.5 * z * c]
    if theta > np.pi - 1e-6:  # near a half turn the antisymmetric part vanishes: read the axis from R + I
        B = 0.5 * (R + np.eye(3))
        i = int(np.argmax(np.diag(B)))
        a = B[:, i] / np.sqrt(max(B[i, i], 1e-300))
        return (theta * a * (1.0 if a @ np.array([x, y, z]) >= 0 else -1.0)).tolist()
    f = theta / (2 * math.sin(theta))  # the same products as numpy's scalar times array, in floats
    return [f * x, f * y, f * z]


def right_jacobian_inverse(w) -> np.ndarray:
    """J_r^-1(w): log(exp(w) exp(d)) = w + J_r^-1(w) d + O(d^2)."""
    w = np.asarray(w, float)
    theta = float(np.linalg.norm(w))
    K = hat(w)
    if theta < 1e-6:
        return np.eye(3) + 0.5 * K + K @ K / 12.0
    coef = 1.0 / theta**2 - (1 + np.cos(theta)) / (2 * theta * np.sin(theta))
    return np.eye(3) + 0.5 * K + coef * K @ K


def log_many(R: np.ndarray) -> np.ndarray:
    """`log` of each of (N, 3, 3) rotations, (N, 3); vectorised away from a half turn."""
    R = np.asarray(R, float)
    cos = np.clip(0.5 * (np.trace(R, axis1=1, axis2=2) - 1.0), -1.0, 1.0)
    theta = np.arccos(cos)
    axis = np.stack([R[:, 2, 1] - R[:, 1, 2], R[:, 0, 2] - R[:, 2, 0], R[:, 1, 0] - R[:, 0, 1]], axis=1)
    small = theta < 1e-6
    factor = np.where(small, 0.5 * (1 + theta**2 / 6), theta / (2 * np.sin(np.where(small, 1.0, theta))))
    out = factor[:, None] * axis
    for i in np.flatnonzero(theta > np.pi - 1e-6):
        out[i] = log(R[i])
    return out


def right_jacobian_inverse_many(w: np.ndarray) -> np.ndarray:
    """`right_jacobian_inverse` of each row of (N, 3), (N, 3, 3)."""
    w = np.asarray(w, float)
    theta = np.linalg.norm(w, axis=1)
    K = np.zeros((len(w), 3, 3))
    K[:, 0, 1], K[:, 0, 2], K[:, 1, 2] = -w[:, 2], w[:, 1], -w[:, 0]
    K[:, 1, 0], K[:, 2, 0], K[:, 2, 1] = w[:, 2], -w[:, 1], w[:, 0]
    small = theta < 1e-6
    safe = np.where(small, 1.0, theta)
    coef = np.where(small, 1.0 / 12.0, 1.0 / safe**2 - (1 + np.cos(safe)) / (2 * safe * np.sin(safe)))
    return np.eye(3) + 0.5 * K + coef[:, None, None] * (K @ K)
