"""What differs between the plane and space, as data: the kinematics descriptor.

The capture pipeline (impact, post-capture tree, control, integration, identification) is one
algorithm; only these facts change with the dimension:

- which rows of a 6D twist (v, omega) live in the world (`twist_rows`): (v_x, v_y, omega_z) in the
  plane, all six in space;
- which rows each physical capture model constrains (`constrained`): a weld fixes the relative
  twist, a hinge only its linear part;
- the joint a hinge adds after the capture (`hinge_joint`): a revolute z joint in the plane, a
  spherical (ball) joint in space;
- how a body's pose and velocity are coordinates: the planar chain x -> y -> theta gives
  (x, y, theta) and (x-dot, y-dot, theta-dot), a free-flyer (x, y, z, qx, qy, qz, qw) and the body
  frame's LOCAL (v, omega) -- Pinocchio's conventions, the quaternion's real part last.

Free-flyer conventions live here too, in numpy, rows of states at a time: the rotation of a unit
quaternion, the configuration rate q-dot = T(q) v, LOCAL <-> world-axis velocities.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

#: The three translation rows and the three rotation rows of a 6D twist (v, omega).
LINEAR, ANGULAR = (0, 1, 2), (3, 4, 5)


@dataclass(frozen=True)
class Kinematics:
    """The facts of one world: the plane of the thesis or 3D space."""

    name: str
    twist_rows: tuple[int, ...]
    constrained: dict = field(hash=False)
    hinge_joint: str  # "revolute_z" | "spherical"
    hinge_name: str  # the hinge's joint (and coordinate) name in the post-capture tree
    captures: tuple[str, ...]
    #: names of the satellite's pose coordinates and of its world-axis twist, for CSV columns
    satellite_pose_names: tuple[str, ...]
    satellite_twist_names: tuple[str, ...]

    @property
    def planar(self) -> bool:
        return self.name == "plane"

    @property
    def twist_size(self) -> int:
        return len(self.twist_rows)

    def pose(self, translation: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """A body's configuration coordinates from its placement: (x, y, theta) on the planar chain,
        (x, y, z, qx, qy, qz, qw) on a free-flyer."""
        if self.planar:
            return np.array([translation[0], translation[1], math.atan2(rotation[1, 0], rotation[0, 0])])
        return np.concatenate([translation, quaternion_of(rotation)])

    def poses(self, translations: np.ndarray, rotations: np.ndarray) -> np.ndarray:
        """`pose` of each row: translations (N, 3), rotations (N, 3, 3) -> (N, 3) or (N, 7)."""
        if self.planar:
            return np.column_stack([translations[:, 0], translations[:, 1],
                                    np.arctan2(rotations[:, 1, 0], rotations[:, 0, 0])])
        return np.column_stack([translations, [quaternion_of(R) for R in rotations]])

    def rotation(self, pose: np.ndarray) -> np.ndarray:
        """The rotation of a pose (planar: about z by theta)."""
        if self.planar:
            c, s = math.cos(pose[2]), math.sin(pose[2])
            return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
        return rotation_of(pose[3:7])


def _plane() -> Kinematics:
    return Kinematics(
        name="plane", twist_rows=(0, 1, 5), constrained={"weld": (0, 1, 5), "hinge": (0, 1)},
        hinge_joint="revolute_z", hinge_name="phi", captures=("pinv", "weld", "hinge"),
        satellite_pose_names=("x_O", "y_O", "theta_O"), satellite_twist_names=("x_O_dot", "y_O_dot", "theta_O_dot"))


def _space() -> Kinematics:
    return Kinematics(
        name="space", twist_rows=(0, 1, 2, 3, 4, 5), constrained={"weld": (0, 1, 2, 3, 4, 5), "hinge": (0, 1, 2)},
        hinge_joint="spherical", hinge_name="ball", captures=("weld", "hinge"),
        satellite_pose_names=("x_O", "y_O", "z_O", "qx_O", "qy_O", "qz_O", "qw_O"),
        satellite_twist_names=("vx_O", "vy_O", "vz_O", "wx_O", "wy_O", "wz_O"))


PLANE = _plane()
SPACE = _space()


# --- free-flyer conventions, vectorised over rows -----------------------------------------------


def rotation_of(quat: np.ndarray) -> np.ndarray:
    """Rotation matrices (..., 3, 3) of unit quaternions (..., 4) in (x, y, z, w) order."""
    q = np.asarray(quat, float)
    if q.ndim == 1:  # one quaternion in floats: the planner's and integrators' hot path
        x, y, z, w = q.tolist()
        return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                         [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                         [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    x, y, z, w = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    R = np.empty((*q.shape[:-1], 3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - z * w)
    R[..., 0, 2] = 2 * (x * z + y * w)
    R[..., 1, 0] = 2 * (x * y + z * w)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - x * w)
    R[..., 2, 0] = 2 * (x * z - y * w)
    R[..., 2, 1] = 2 * (y * z + x * w)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def quaternion_of(R: np.ndarray) -> np.ndarray:
    """The unit quaternion (x, y, z, w), w >= 0, of a rotation matrix (Shepperd's method)."""
    R = np.asarray(R, float)
    t = np.trace(R)
    if t > max(R[0, 0], R[1, 1], R[2, 2]):
        w = 0.5 * math.sqrt(1.0 + t)
        x, y, z = (R[2, 1] - R[1, 2]) / (4 * w), (R[0, 2] - R[2, 0]) / (4 * w), (R[1, 0] - R[0, 1]) / (4 * w)
    else:
        i = int(np.argmax(np.diag(R)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(max(1.0 + R[i, i] - R[j, j] - R[k, k], 0.0))
        v = np.empty(3)
        v[i] = 0.25 * s
        v[j] = (R[j, i] + R[i, j]) / s
        v[k] = (R[k, i] + R[i, k]) / s
        w = (R[k, j] - R[j, k]) / s
        x, y, z = v
    q = np.array([x, y, z, w])
    return q if w >= 0 else -q


def quaternion_rate(quat: np.ndarray, omega: np.ndarray) -> np.ndarray:
    """d/dt of quaternions (..., 4) under body-frame angular velocities (..., 3): 1/2 q (x) (omega, 0)."""
    xyz, w = quat[..., :3], quat[..., 3:4]
    return 0.5 * np.concatenate([w * omega + np.cross(xyz, omega), -np.sum(xyz * omega, axis=-1, keepdims=True)],
                                axis=-1)


def _quaternion_rate_one(x: float, y: float, z: float, w: float, ox: float, oy: float, oz: float) -> tuple:
    """`quaternion_rate` of one quaternion in floats: 1/2 q (x) (omega, 0)."""
    return (0.5 * (w * ox + y * oz - z * oy), 0.5 * (w * oy + z * ox - x * oz), 0.5 * (w * oz + x * oy - y * ox),
            -0.5 * (x * ox + y * oy + z * oz))


def _index(indices: tuple[int, ...]) -> slice | np.ndarray:
    """A run of consecutive indices as a slice (numpy's basic indexing, no copy of an index list);
    otherwise the index array."""
    if indices and list(indices) == list(range(indices[0], indices[0] + len(indices))):
        return slice(indices[0], indices[0] + len(indices))
    return np.array(indices, int)


@dataclass(frozen=True)
class JointLayout:
    """Where each joint of a model sits in q and v, by kind: what the configuration rate and the
    LOCAL <-> world velocity conversion need, without Pinocchio (so that batches of states convert
    in numpy)."""

    nq: int
    nv: int
    free_flyers: tuple[tuple[int, int], ...]  # (idx_q, idx_v) of each free-flyer joint
    spherical: tuple[tuple[int, int], ...]  # (idx_q, idx_v) of each spherical joint
    scalar_q: tuple[int, ...]  # idx_q of the one-degree-of-freedom joints
    scalar_v: tuple[int, ...]  # their idx_v
    # the same, as numpy indices built once (a slice where they run on): a state's configuration rate
    # is an integrator's inner loop, where rebuilding index lists per call cost more than the arithmetic
    _scalar_q: slice | np.ndarray = field(init=False, repr=False, compare=False)
    _scalar_v: slice | np.ndarray = field(init=False, repr=False, compare=False)
    _euclidean: bool = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        object.__setattr__(self, "_scalar_q", _index(self.scalar_q))
        object.__setattr__(self, "_scalar_v", _index(self.scalar_v))
        object.__setattr__(self, "_euclidean", not self.free_flyers and not self.spherical)

    @property
    def euclidean(self) -> bool:
        """q-dot = v: no quaternion anywhere."""
        return self._euclidean

    def configuration_rate(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """q-dot = T(q) v for one state (nq,) or rows (N, nq): a free-flyer's LOCAL linear velocity
        rotated into the world and its quaternion's rate, a ball's quaternion rate, v elsewhere."""
        if self._euclidean:
            return v
        if q.ndim == 1:
            return self._configuration_rate_one(q, v)
        out = np.empty((*q.shape[:-1], self.nq))
        out[..., self._scalar_q] = v[..., self._scalar_v]
        for iq, iv in self.free_flyers:
            quat = q[..., iq + 3: iq + 7]
            out[..., iq: iq + 3] = np.einsum("...ij,...j->...i", rotation_of(quat), v[..., iv: iv + 3])
            out[..., iq + 3: iq + 7] = quaternion_rate(quat, v[..., iv + 3: iv + 6])
        for iq, iv in self.spherical:
            out[..., iq: iq + 4] = quaternion_rate(q[..., iq: iq + 4], v[..., iv: iv + 3])
        return out

    def _configuration_rate_one(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """`configuration_rate` of one state written out in floats: an integrator's hot path, where
        numpy's small-array calls (einsum, cross, concatenate) cost more than the dynamics."""
        out = np.empty(self.nq)
        out[self._scalar_q] = v[self._scalar_v]
        for iq, iv in self.free_flyers:
            x, y, z, w = q[iq + 3: iq + 7].tolist()
            vx, vy, vz, ox, oy, oz = v[iv: iv + 6].tolist()
            # R(q) v_local (`rotation_of`'s entries), then 1/2 q (x) (omega, 0): one slice assignment
            out[iq: iq + 7] = ((1 - 2 * (y * y + z * z)) * vx + 2 * (x * y - z * w) * vy + 2 * (x * z + y * w) * vz,
                               2 * (x * y + z * w) * vx + (1 - 2 * (x * x + z * z)) * vy + 2 * (y * z - x * w) * vz,
                               2 * (x * z - y * w) * vx + 2 * (y * z + x * w) * vy + (1 - 2 * (x * x + y * y)) * vz,
                               *_quaternion_rate_one(x, y, z, w, ox, oy, oz))
        for iq, iv in self.spherical:
            out[iq: iq + 4] = _quaternion_rate_one(*q[iq: iq + 4].tolist(), *v[iv: iv + 3].tolist())
        return out

    def normalize(self, q: np.ndarray) -> np.ndarray:
        """The configuration(s) with every quaternion scaled to unit norm (a copy)."""
        q = np.array(q, float)
        for iq in [i + 3 for i, _ in self.free_flyers] + [i for i, _ in self.spherical]:
            q[..., iq: iq + 4] /= np.linalg.norm(q[..., iq: iq + 4], axis=-1, keepdims=True)
        return q

    def world_velocity(self, q: np.ndarray, v: np.ndarray) -> np.ndarray:
        """v with each free-flyer's LOCAL (v, omega) replaced by its frame origin's world-axis
        twist (R v, R omega): the one convention of vmscap's JSON and CSV output."""
        out = np.array(v, float)
        for iq, iv in self.free_flyers:
            R = rotation_of(q[..., iq + 3: iq + 7])
            out[..., iv: iv + 3] = np.einsum("...ij,...j->...i", R, v[..., iv: iv + 3])
            out[..., iv + 3: iv + 6] = np.einsum("...ij,...j->...i", R, v[..., iv + 3: iv + 6])
        return out

    def local_velocity(self, q: np.ndarray, w: np.ndarray) -> np.ndarray:
        """The inverse of `world_velocity`."""
        out = np.array(w, float)
        for iq, iv in self.free_flyers:
            Rt = np.swapaxes(rotation_of(q[..., iq + 3: iq + 7]), -1, -2)
            out[..., iv: iv + 3] = np.einsum("...ij,...j->...i", Rt, w[..., iv: iv + 3])
            out[..., iv + 3: iv + 6] = np.einsum("...ij,...j->...i", Rt, w[..., iv + 3: iv + 6])
        return out
