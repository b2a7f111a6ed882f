"""Independent truths for the planar VMS, written from the thesis by hand, without Pinocchio.

- Appendix A: the closed-form mass matrix M(p) and bias vector C(p, p-dot) of the VMS.
- §3.2: the homogeneous-matrix approach (pseudo-inertia tensors, velocity matrices, eqs. 3.18-3.30),
  T = 1/2 sum_k Tr(W_k J_k W_k^T), which gives M_ij = sum_k Tr(L_ki J_k L_kj^T).
- (2.23), (2.24), (2.32), (2.33): positions and Jacobians.
- The disk satellite: M_O = diag(m, m, m r^2 / 2), C_O = 0 (3.17).

These functions exist so that the engine's numbers are checked against something it did not compute.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Params:
    l1: float = 5.59
    l2: float = 5.59
    mb: float = 419725.0
    m1: float = 300.0
    m2: float = 300.0
    r: float = 0.12  # base radius
    mO: float = 3000.0
    rO: float = 0.12  # satellite radius
    gamma: float = 0.5


THESIS = Params()  # Table 4.1


# --- Appendix A ---------------------------------------------------------------------------------


def mass_matrix(p, k: Params = THESIS) -> np.ndarray:
    """Appendix A's M(p), entry by entry."""
    _, _, th0, q1, q2 = p
    a, b = th0 + q1, th0 + q1 + q2
    l1, l2, m1, m2, mb, r = k.l1, k.l2, k.m1, k.m2, k.mb, k.r
    m = m1 + m2 + mb
    sa = 0.5 * (-l1 * (m1 + 2 * m2) * np.sin(a) - l2 * m2 * np.sin(b))
    ca = 0.5 * (l1 * (m1 + 2 * m2) * np.cos(a) + l2 * m2 * np.cos(b))
    sb = -0.5 * l2 * m2 * np.sin(b)
    cb = 0.5 * l2 * m2 * np.cos(b)
    m33 = (2 * l1**2 * (m1 + 3 * m2) + 6 * l1 * l2 * m2 * np.cos(q2) + 2 * l2**2 * m2 + 3 * mb * r**2) / 6
    m34 = (l1**2 * (m1 + 3 * m2) + 3 * l1 * l2 * m2 * np.cos(q2) + l2**2 * m2) / 3
    m35 = l2 * m2 * (3 * l1 * np.cos(q2) + 2 * l2) / 6
    m55 = l2**2 * m2 / 3
    return np.array([
        [m, 0, sa, sa, sb],
        [0, m, ca, ca, cb],
        [sa, ca, m33, m34, m35],
        [sa, ca, m34, m34, m35],
        [sb, cb, m35, m35, m55],
    ])


def bias(p, pdot, k: Params = THESIS) -> np.ndarray:
    """Appendix A's C(p, p-dot) (the vector of Coriolis and centrifugal terms)."""
    _, _, th0, q1, q2 = p
    _, _, dth0, dq1, dq2 = pdot
    a, b = th0 + q1, th0 + q1 + q2
    w1, w2 = dth0 + dq1, dth0 + dq1 + dq2
    l1, l2, m1, m2 = k.l1, k.l2, k.m1, k.m2
    c1 = 0.5 * (-l1 * (m1 + 2 * m2) * w1**2 * np.cos(a) - l2 * m2 * w2**2 * np.cos(b))
    c2 = 0.5 * (-l1 * (m1 + 2 * m2) * w1**2 * np.sin(a) - l2 * m2 * w2**2 * np.sin(b))
    c3 = -0.5 * l1 * l2 * m2 * dq2 * np.sin(q2) * (2 * dq1 + dq2 + 2 * dth0)
    c5 = 0.5 * l1 * l2 * m2 * np.sin(q2) * w1**2
    return np.array([c1, c2, c3, c3, c5])


def lagrangian_bias(p, pdot, k: Params = THESIS, mass=None, h: float = 1e-5) -> np.ndarray:
    """C = M-dot p-dot - 1/2 d/dp (p-dot^T M p-dot), from central differences of a mass matrix."""
    mass = mass or (lambda x: mass_matrix(x, k))
    p, pdot = np.asarray(p, float), np.asarray(pdot, float)
    n = len(p)
    dM = []
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        dM.append((mass(p + e) - mass(p - e)) / (2 * h))
    Mdot = sum(dM[i] * pdot[i] for i in range(n))
    grad = np.array([pdot @ dM[i] @ pdot for i in range(n)])
    return Mdot @ pdot - 0.5 * grad


# --- §3.2: homogeneous matrices -----------------------------------------------------------------


def _pose(angle, x, y) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0, x], [s, c, 0, y], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def _L_revolute(px, py) -> np.ndarray:
    """Fixed-frame L matrix of a revolute joint about z through (px, py), as (2.30)."""
    L = np.zeros((4, 4))
    L[0, 1], L[1, 0] = -1.0, 1.0
    L[0, 3], L[1, 3] = py, -px
    return L


def _L_prismatic(axis) -> np.ndarray:
    L = np.zeros((4, 4))
    L[axis, 3] = 1.0
    return L


def _pseudo_inertia_rod(m, l) -> np.ndarray:
    """Pseudo-inertia (3.18) of a uniform rod from x = -l to 0 (its frame at the far end, §3.1)."""
    J = np.zeros((4, 4))
    J[0, 0] = m * l**2 / 3  # int x^2 dm
    J[0, 3] = J[3, 0] = -m * l / 2  # m x_G
    J[3, 3] = m
    return J


def _pseudo_inertia_disk(m, r) -> np.ndarray:
    J = np.zeros((4, 4))
    J[0, 0] = J[1, 1] = m * r**2 / 4
    J[3, 3] = m
    return J


def homogeneous_mass_matrix(p, k: Params = THESIS) -> np.ndarray:
    """M(p) from T = 1/2 sum_k Tr(W_k J_k W_k^T) (3.25), W_k = sum_j L_j p-dot_j, all in the fixed frame."""
    xb, yb, th0, q1, q2 = p
    T0 = _pose(th0, xb, yb)
    T1 = T0 @ _pose(q1, k.l1 * np.cos(q1), k.l1 * np.sin(q1))  # frame 1 at the end of link 1, (2.22)
    T2 = T1 @ _pose(q2, k.l2 * np.cos(q2), k.l2 * np.sin(q2))
    joint1 = T0[:2, 3]  # the arm's first joint at the base centre
    joint2 = T1[:2, 3]
    L = [_L_prismatic(0), _L_prismatic(1), _L_revolute(*T0[:2, 3]), _L_revolute(*joint1), _L_revolute(*joint2)]
    bodies = [  # (fixed-frame pseudo-inertia, number of joints upstream)
        (T0 @ _pseudo_inertia_disk(k.mb, k.r) @ T0.T, 3),
        (T1 @ _pseudo_inertia_rod(k.m1, k.l1) @ T1.T, 4),
        (T2 @ _pseudo_inertia_rod(k.m2, k.l2) @ T2.T, 5),
    ]
    M = np.zeros((5, 5))
    for J, upstream in bodies:
        for i in range(upstream):
            for j in range(upstream):
                M[i, j] += np.trace(L[i] @ J @ L[j].T)
    return M


# --- kinematics ---------------------------------------------------------------------------------


def ee_position(p, k: Params = THESIS) -> np.ndarray:
    """(2.23)."""
    xb, yb, th0, q1, q2 = p
    return np.array([
        xb + k.l1 * np.cos(th0 + q1) + k.l2 * np.cos(th0 + q1 + q2),
        yb + k.l1 * np.sin(th0 + q1) + k.l2 * np.sin(th0 + q1 + q2),
    ])


def ee_jacobian(p, k: Params = THESIS) -> np.ndarray:
    """(2.24)."""
    _, _, th0, q1, q2 = p
    a, b = th0 + q1, th0 + q1 + q2
    s = -k.l1 * np.sin(a) - k.l2 * np.sin(b)
    c = k.l1 * np.cos(a) + k.l2 * np.cos(b)
    return np.array([[1, 0, s, s, -k.l2 * np.sin(b)], [0, 1, c, c, k.l2 * np.cos(b)]])


def contact_jacobian(psi, k: Params = THESIS) -> np.ndarray:
    """(2.33)."""
    a = psi[2] + k.gamma
    return np.array([[1, 0, -k.rO * np.sin(a)], [0, 1, k.rO * np.cos(a)]])


def satellite_mass_matrix(k: Params = THESIS) -> np.ndarray:
    """(3.17)."""
    return np.diag([k.mO, k.mO, k.mO * k.rO**2 / 2])


def capture_pose(p, k: Params = THESIS) -> np.ndarray:
    """Satellite pose at capture: contact point on the end-effector, theta_O by (4.20)."""
    theta = p[2] + p[3] + p[4] + np.pi - k.gamma
    ee = ee_position(p, k)
    return np.array([ee[0] - k.rO * np.cos(theta + k.gamma), ee[1] - k.rO * np.sin(theta + k.gamma), theta])


# --- momentum and the impacts -------------------------------------------------------------------


def momentum(p, pdot, psi, psidot, k: Params = THESIS) -> tuple[np.ndarray, float]:
    """Linear momentum (x, y) and angular momentum about the origin (z) of VMS + satellite,
    summed body by body from centre-of-mass positions and velocities."""
    xb, yb, th0, q1, q2 = p
    dxb, dyb, dth0, dq1, dq2 = pdot
    a, b = th0 + q1, th0 + q1 + q2
    wa, wb = dth0 + dq1, dth0 + dq1 + dq2
    bodies = [
        (k.mb, k.mb * k.r**2 / 2, np.array([xb, yb]), np.array([dxb, dyb]), dth0),
        (k.m1, k.m1 * k.l1**2 / 12,
         np.array([xb + k.l1 / 2 * np.cos(a), yb + k.l1 / 2 * np.sin(a)]),
         np.array([dxb - k.l1 / 2 * np.sin(a) * wa, dyb + k.l1 / 2 * np.cos(a) * wa]), wa),
        (k.m2, k.m2 * k.l2**2 / 12,
         np.array([xb + k.l1 * np.cos(a) + k.l2 / 2 * np.cos(b), yb + k.l1 * np.sin(a) + k.l2 / 2 * np.sin(b)]),
         np.array([dxb - k.l1 * np.sin(a) * wa - k.l2 / 2 * np.sin(b) * wb,
                   dyb + k.l1 * np.cos(a) * wa + k.l2 / 2 * np.cos(b) * wb]), wb),
        (k.mO, k.mO * k.rO**2 / 2, np.asarray(psi[:2]), np.asarray(psidot[:2]), psidot[2]),
    ]
    P = sum(m * v for m, _, _, v, _ in bodies)
    L = sum(m * (x[0] * v[1] - x[1] * v[0]) + I * w for m, I, x, v, w in bodies)
    return P, float(L)


def kinetic_energy(p, pdot, psidot, k: Params = THESIS) -> float:
    pdot, psidot = np.asarray(pdot), np.asarray(psidot)
    return 0.5 * pdot @ mass_matrix(p, k) @ pdot + 0.5 * psidot @ satellite_mass_matrix(k) @ psidot


def pinv_impact(p, psi, pdot, psidot, k: Params = THESIS) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. (4.9)-(4.11) with the closed forms above."""
    M, J, MO = mass_matrix(p, k), ee_jacobian(p, k), satellite_mass_matrix(k)
    JOp = np.linalg.pinv(contact_jacobian(psi, k))
    G = M + J.T @ JOp.T @ MO @ JOp @ J
    H = M @ pdot + J.T @ JOp.T @ MO @ psidot
    pf = np.linalg.solve(G, H)
    return pf, JOp @ J @ pf


def constraint_jacobian(p, psi, capture: str, k: Params = THESIS) -> np.ndarray:
    """Relative velocity (EE minus contact point; and angular rates for a weld) on (p-dot, psi-dot)."""
    rows = np.hstack([ee_jacobian(p, k), -contact_jacobian(psi, k)])
    if capture == "hinge":
        return rows
    spin = np.array([[0, 0, 1, 1, 1, 0, 0, -1.0]])
    return np.vstack([rows, spin])


def constrained_impact(p, psi, pdot, psidot, capture: str, e: float = 0.0, k: Params = THESIS):
    """Newton's impact law with the KKT system: M dv = A^T lambda, A v+ = -e A v-."""
    M = np.zeros((8, 8))
    M[:5, :5], M[5:, 5:] = mass_matrix(p, k), satellite_mass_matrix(k)
    A = constraint_jacobian(p, psi, capture, k)
    v = np.concatenate([pdot, psidot])
    Minv = np.linalg.inv(M)
    lam = np.linalg.solve(A @ Minv @ A.T, -(1 + e) * (A @ v))
    v_after = v + Minv @ A.T @ lam
    return v_after[:5], v_after[5:], lam


def plastic_energy_loss(p, psi, pdot, psidot, capture: str, k: Params = THESIS) -> float:
    """1/2 g^T (A M^-1 A^T)^-1 g, g = A v-: the energy a plastic impact dissipates."""
    M = np.zeros((8, 8))
    M[:5, :5], M[5:, 5:] = mass_matrix(p, k), satellite_mass_matrix(k)
    A = constraint_jacobian(p, psi, capture, k)
    g = A @ np.concatenate([pdot, psidot])
    return 0.5 * g @ np.linalg.solve(A @ np.linalg.solve(M, A.T), g)


# --- the post-capture trees --------------------------------------------------------------------


def _offset(psi0, p0, k: Params) -> np.ndarray:
    """The satellite centre relative to the end-effector at capture, in end-effector axes."""
    return _rot(-(p0[2] + p0[3] + p0[4])) @ (np.asarray(psi0[:2]) - ee_position(p0, k))


def _carried_mass_matrix(M_arm, J_point, d_world, spin, k: Params) -> np.ndarray:
    """M_arm plus a disk whose centre moves with E-dot + omega x d (J_point, d_world), spin rate `spin` . q-dot."""
    perp = np.array([-d_world[1], d_world[0]])
    Jc = J_point + np.outer(perp, spin)
    return M_arm + k.mO * Jc.T @ Jc + (k.mO * k.rO**2 / 2) * np.outer(spin, spin)


def weld_mass_matrix(p, psi0, p0, k: Params = THESIS) -> np.ndarray:
    """M of the welded system: the satellite rides rigidly on link 2, its centre at
    E(p) + R(theta_EE) d with d fixed at capture, spinning at theta_EE-dot."""
    d = _rot(p[2] + p[3] + p[4]) @ _offset(psi0, p0, k)
    return _carried_mass_matrix(mass_matrix(p, k), ee_jacobian(p, k), d, np.array([0, 0, 1, 1, 1.0]), k)


def hinge_mass_matrix(q, psi0, p0, k: Params = THESIS) -> np.ndarray:
    """M of the hinged system, q = (p, phi): the satellite turns about the end-effector point."""
    q = np.asarray(q, float)
    d = _rot(q[2] + q[3] + q[4] + q[5]) @ _offset(psi0, p0, k)
    M_arm = np.zeros((6, 6))
    M_arm[:5, :5] = mass_matrix(q[:5], k)
    J_point = np.hstack([ee_jacobian(q[:5], k), np.zeros((2, 1))])
    return _carried_mass_matrix(M_arm, J_point, d, np.array([0, 0, 1, 1, 1, 1.0]), k)


def _rot(a) -> np.ndarray:
    return np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
