"""An independent model of a free-floating URDF robot: the URDF read with xml.etree, the dynamics
by a recursive Newton-Euler in numpy. It shares nothing with Pinocchio (or vmscap) but the file.

Spatial vectors are world-frame and taken at the world origin, linear part first (Pinocchio's
order): a motion (v_O, omega), v_O the velocity of the body point passing through the origin; a
force (F, n_O). The free-flyer's coordinates are Pinocchio's: q = (p, qx, qy, qz, qw), v = the base
frame's LOCAL linear and angular velocity, so that the matrices compare entry by entry.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np


def _vec(text, default="0 0 0"):
    return np.array([float(x) for x in (text or default).split()])


def _rpy(r, p, y):
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    Rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    Ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    Rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return Rz @ Ry @ Rx


def _axis_angle(axis, angle):
    a = axis / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def _quaternion(q):
    x, y, z, w = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def _cross_motion(m1, m2):
    v1, w1, v2, w2 = m1[:3], m1[3:], m2[:3], m2[3:]
    return np.concatenate([np.cross(w1, v2) + np.cross(v1, w2), np.cross(w1, w2)])


def _cross_force(m, f):
    v, w, F, n = m[:3], m[3:], f[:3], f[3:]
    return np.concatenate([np.cross(w, F), np.cross(v, F) + np.cross(w, n)])


class FreeFloatingRobot:
    """The URDF's links and joints (revolute, continuous, prismatic, fixed), its root on a free-flyer."""

    def __init__(self, path):
        root = ET.parse(path).getroot()
        self.links = {}
        for link in root.iter("link"):
            inertial = link.find("inertial")
            if inertial is None:
                self.links[link.get("name")] = (0.0, np.zeros(3), np.zeros((3, 3)))
                continue
            origin = inertial.find("origin")
            com = _vec(None if origin is None else origin.get("xyz"))
            R = _rpy(*_vec(None if origin is None else origin.get("rpy")))
            i = inertial.find("inertia")
            g = lambda k: float(i.get(k, 0.0))  # noqa: E731
            I = np.array([[g("ixx"), g("ixy"), g("ixz")], [g("ixy"), g("iyy"), g("iyz")], [g("ixz"), g("iyz"), g("izz")]])
            self.links[link.get("name")] = (float(inertial.find("mass").get("value")), com, R @ I @ R.T)
        self.joints = []  # (name, kind, parent, child, origin R, origin p, axis), in the file's order
        children = set()
        for j in root.iter("joint"):
            origin = j.find("origin")
            axis = j.find("axis")
            self.joints.append((j.get("name"), j.get("type"), j.find("parent").get("link"), j.find("child").get("link"),
                                _rpy(*_vec(None if origin is None else origin.get("rpy"))),
                                _vec(None if origin is None else origin.get("xyz")),
                                _vec(None if axis is None else axis.get("xyz"), "1 0 0")))
            children.add(j.find("child").get("link"))
        (self.root,) = [name for name in self.links if name not in children]
        self.joints = self._ordered()
        self.movable = [j for j in self.joints if j[1] != "fixed"]
        self.nv = 6 + len(self.movable)

    def _ordered(self):
        out, frontier = [], [self.root]
        while frontier:
            link = frontier.pop(0)
            for j in self.joints:
                if j[2] == link:
                    out.append(j)
                    frontier.append(j[3])
        return out

    def _kinematics(self, q):
        """World placement (R, p) of every link, and per movable joint its world motion axis S."""
        place = {self.root: (_quaternion(q[3:7]), q[:3].copy())}
        S = {}
        k = 7
        for name, kind, parent, child, Ro, po, axis in self.joints:
            R_p, p_p = place[parent]
            R_j, p_j = R_p @ Ro, p_p + R_p @ po
            a = R_j @ (axis / np.linalg.norm(axis))
            if kind in ("revolute", "continuous"):  # URDF: continuous is revolute without limits
                place[child] = (R_j @ _axis_angle(axis, q[k]), p_j)
                S[name] = np.concatenate([np.cross(p_j, a), a])
                k += 1
            elif kind == "prismatic":
                place[child] = (R_j, p_j + a * q[k])
                S[name] = np.concatenate([a, np.zeros(3)])
                k += 1
            else:
                place[child] = (R_j, p_j)
        return place, S

    def _base_subspace(self, q):
        R, p = _quaternion(q[3:7]), q[:3]
        px = np.array([[0, -p[2], p[1]], [p[2], 0, -p[0]], [-p[1], p[0], 0]])
        S0 = np.zeros((6, 6))
        S0[:3, :3], S0[:3, 3:], S0[3:, 3:] = R, px @ R, R
        return S0

    def _inertia_times(self, link, place, V):
        m, c_local, I_local = self.links[link]
        R, p = place[link]
        c = p + R @ c_local
        F = m * (V[:3] + np.cross(V[3:], c))
        return np.concatenate([F, R @ I_local @ R.T @ V[3:] + np.cross(c, F)])

    def rnea(self, q, v, a) -> np.ndarray:
        """Generalized forces tau(q, v, a) by recursive Newton-Euler (no gravity: space)."""
        place, S = self._kinematics(q)
        S0 = self._base_subspace(q)
        V = {self.root: S0 @ v[:6]}
        A = {self.root: S0 @ a[:6]}  # the base's subspace moves with the base: S0-dot v = V x V = 0
        index = {j[0]: 6 + i for i, j in enumerate(self.movable)}
        for name, kind, parent, child, *_ in self.joints:
            if kind == "fixed":
                V[child], A[child] = V[parent], A[parent]
                continue
            i = index[name]
            V[child] = V[parent] + S[name] * v[i]
            A[child] = A[parent] + S[name] * a[i] + _cross_motion(V[child], S[name]) * v[i]
        F = {link: self._inertia_times(link, place, A[link]) + _cross_force(V[link], self._inertia_times(link, place, V[link]))
             for link in self.links}
        tau = np.zeros(self.nv)
        for name, kind, parent, child, *_ in reversed(self.joints):
            if kind != "fixed":
                tau[index[name]] = S[name] @ F[child]
            F[parent] = F[parent] + F[child]
        tau[:6] = S0.T @ F[self.root]
        return tau

    def mass_matrix(self, q) -> np.ndarray:
        zero = np.zeros(self.nv)
        return np.column_stack([self.rnea(q, zero, e) for e in np.eye(self.nv)])

    def momentum_matrix(self, q) -> np.ndarray:
        """H (6, nv): linear and angular momentum about the world origin per unit velocity."""
        place, S = self._kinematics(q)
        S0 = self._base_subspace(q)
        cols = []
        for e in np.eye(self.nv):
            V = {self.root: S0 @ e[:6]}
            i = 6
            for name, kind, parent, child, *_ in self.joints:
                if kind == "fixed":
                    V[child] = V[parent]
                else:
                    V[child] = V[parent] + S[name] * e[i]
                    i += 1
            cols.append(sum(self._inertia_times(link, place, V[link]) for link in self.links))
        return np.column_stack(cols)

    def frame_twist(self, q, v, link) -> np.ndarray:
        """(v, omega) of a link frame's origin, world axes."""
        place, S = self._kinematics(q)
        V = self._base_subspace(q) @ v[:6]
        chain, here = [], link
        while here != self.root:
            joint = next(j for j in self.joints if j[3] == here)
            chain.append(joint)
            here = joint[2]
        index = {j[0]: 6 + i for i, j in enumerate(self.movable)}
        for name, kind, *_ in chain:
            if kind != "fixed":
                V = V + S[name] * v[index[name]]
        p = place[link][1]
        return np.concatenate([V[:3] + np.cross(V[3:], p), V[3:]])
