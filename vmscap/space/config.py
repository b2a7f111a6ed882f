"""3D scenario files: a spacecraft base on a free-flyer joint, a real arm, a tumbling 3D satellite.

    [base]                         # the spacecraft: a uniform box (or `inertia` about its centre)
    mass = 2000.0                  # kg
    size = [2.0, 2.0, 2.0]         # box edges, m
    [vms]
    arm = "example-robot-data:panda"   # or a URDF file, relative to this file
    mount_frame = "spacecraft"     # where on the base the arm's root goes
    mount = [0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]   # x, y, z, qx, qy, qz, qw in the mount frame
    ee_frame = "panda_hand_tcp"
    lock = ["panda_finger_joint1", "panda_finger_joint2"]   # default: the joints named *finger*
    [satellite]
    urdf = "../satellite_box.urdf"
    grapple_frame = "grapple"
    [initial]
    base_pose = [0, 0, 0, 0, 0, 0, 1]          # x, y, z, qx, qy, qz, qw: Pinocchio's free-flyer order
    arm_position = [...]                       # default: the robot's reference configuration
    satellite_twist = [vx, vy, vz, wx, wy, wz] # of the satellite's frame origin, world axes
    [simulation]
    capture = "weld"                           # or "hinge"
    restitution = 0.0
    duration = 10.0
    [control]                                  # optional: computed torque on the arm, the base free
    kp = 1.0
    damping_ratio = 1.0
    guess_mass = 300.0                         # the controller's satellite mass (inertia scaled with it)

Conventions (users get them wrong): a free-flyer's configuration is (position, quaternion x, y, z,
w) and its velocity is LOCAL: the body frame's linear and angular velocity in body axes. The
scenario's twists are in world axes and are converted.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..config import (_fail, as_choice, as_float, as_str, as_vector, check_simulation_value, check_tables,
                      read_toml, resolve_file)
from ..errors import ScenarioError

ROBOT_PREFIX = "example-robot-data:"
CAPTURES = ("weld", "hinge")
_KEYS = {
    "base": {"mass", "size", "inertia"},
    "vms": {"arm", "mount_frame", "mount", "ee_frame", "lock"},
    "satellite": {"urdf", "grapple_frame", "mass", "inertia"},
    "initial": {"base_pose", "base_twist", "arm_position", "arm_velocity", "satellite_twist"},
    "simulation": {"capture", "restitution", "duration", "output_step", "rtol", "atol"},
    "control": {"kp", "damping_ratio", "guess_mass"},
}


@dataclass(frozen=True)
class Spec3D:
    path: Path
    base_mass: float
    base_inertia: np.ndarray  # (3, 3) about the base's centre, body axes
    base_size: tuple[float, float, float]
    arm: str  # a robot name of example-robot-data, or a URDF path
    mount_frame: str
    mount: tuple[float, ...]  # x, y, z, qx, qy, qz, qw
    ee_frame: str
    lock: tuple[str, ...] | None
    satellite_urdf: Path
    grapple_frame: str
    satellite_mass: float | None
    satellite_inertia: np.ndarray | None
    base_pose: tuple[float, ...] = (0, 0, 0, 0, 0, 0, 1)
    base_twist: tuple[float, ...] = (0,) * 6
    arm_position: tuple[float, ...] | None = None
    arm_velocity: tuple[float, ...] | None = None
    satellite_twist: tuple[float, ...] = (0,) * 6
    capture: str = "weld"
    restitution: float = 0.0
    simulation: dict = field(default_factory=dict)  # duration, output_step, rtol, atol (checked)
    control: dict | None = None  # kp, damping_ratio, guess_mass: the arm held, the base free


def is_3d(data: dict) -> bool:
    """A 3D scenario has a [base] table or an `arm`; the planar ones have neither."""
    return "base" in data or "arm" in data.get("vms", {})


def quaternion(path, key, value) -> tuple[float, ...]:
    """x, y, z, qx, qy, qz, qw with a unit quaternion (to 1e-9: a pose, not a direction)."""
    pose = as_vector(path, key, value, 7)
    norm = float(np.linalg.norm(pose[3:]))
    if abs(norm - 1.0) > 1e-9:
        _fail(path, key, list(value), f"the quaternion (qx, qy, qz, qw) has norm {norm:.9g}; expected a unit quaternion")
    return pose


def inertia_matrix(path, key, value) -> np.ndarray:
    """A 3x3 inertia about the centre of mass: symmetric, positive definite, and a rigid body's
    (each principal moment at most the sum of the other two)."""
    if not isinstance(value, list) or len(value) != 3:
        _fail(path, key, value, "expected a 3x3 matrix [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]")
    I = np.array([as_vector(path, f"{key}[{i}]", row, 3) for i, row in enumerate(value)])
    if not np.allclose(I, I.T, rtol=1e-12, atol=1e-12):
        _fail(path, key, value, "not symmetric")
    eig = np.linalg.eigvalsh(I)
    if eig[0] <= 0:
        _fail(path, key, value, f"not positive definite (eigenvalues {', '.join(f'{e:.4g}' for e in eig)})")
    if eig[2] > eig[0] + eig[1] + 1e-9 * eig[2]:
        _fail(path, key, value, "violates the triangle inequality of a rigid body's principal moments")
    return I


def parse_3d(data: dict, path: Path) -> Spec3D:
    check_tables(path, data, _KEYS)
    base, vms, sat = data.get("base", {}), data.get("vms", {}), data.get("satellite", {})
    ini, sim = data.get("initial", {}), data.get("simulation", {})
    for section, key in (("base", "mass"), ("vms", "arm"), ("vms", "ee_frame"), ("satellite", "urdf")):
        if key not in data.get(section, {}):
            raise ScenarioError(path, f"{section}.{key}", "missing")
    mass = as_float(path, "base.mass", base["mass"], positive=True)
    size = tuple(as_vector(path, "base.size", base.get("size", [1.0, 1.0, 1.0]), 3))
    if min(size) <= 0:
        _fail(path, "base.size", list(size), "expected three lengths > 0")
    a, b, c = size
    inertia = (inertia_matrix(path, "base.inertia", base["inertia"]) if "inertia" in base
               else mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b]))
    arm = as_str(path, "vms.arm", vms["arm"])
    if not arm.startswith(ROBOT_PREFIX):
        arm = str(resolve_file(path, "vms.arm", arm))
    lock = vms.get("lock")
    if lock is not None and (not isinstance(lock, list) or not all(isinstance(x, str) for x in lock)):
        _fail(path, "vms.lock", lock, "expected a list of joint names")
    opt_vec = lambda t, k, key, n=None: None if k not in t else tuple(as_vector(path, key, t[k], n))  # noqa: E731
    return Spec3D(
        path=path, base_mass=mass, base_inertia=inertia, base_size=size, arm=arm,
        mount_frame=as_str(path, "vms.mount_frame", vms.get("mount_frame", "spacecraft")),
        mount=quaternion(path, "vms.mount", vms.get("mount", [0, 0, 0, 0, 0, 0, 1])),
        ee_frame=as_str(path, "vms.ee_frame", vms["ee_frame"]),
        lock=None if lock is None else tuple(lock),
        satellite_urdf=resolve_file(path, "satellite.urdf", sat["urdf"]),
        grapple_frame=as_str(path, "satellite.grapple_frame", sat.get("grapple_frame", "grapple")),
        satellite_mass=None if "mass" not in sat else as_float(path, "satellite.mass", sat["mass"], positive=True),
        satellite_inertia=None if "inertia" not in sat else inertia_matrix(path, "satellite.inertia", sat["inertia"]),
        base_pose=quaternion(path, "initial.base_pose", ini.get("base_pose", [0, 0, 0, 0, 0, 0, 1])),
        base_twist=tuple(as_vector(path, "initial.base_twist", ini.get("base_twist", [0.0] * 6), 6)),
        arm_position=opt_vec(ini, "arm_position", "initial.arm_position"),
        arm_velocity=opt_vec(ini, "arm_velocity", "initial.arm_velocity"),
        satellite_twist=tuple(as_vector(path, "initial.satellite_twist", ini.get("satellite_twist", [0.0] * 6), 6)),
        capture=as_choice(path, "simulation.capture", sim.get("capture", "weld"), CAPTURES),
        restitution=as_float(path, "simulation.restitution", sim.get("restitution", 0.0), low=0.0, high=1.0),
        simulation={k: check_simulation_value(path, k, v) for k, v in sim.items() if k not in ("capture", "restitution")},
        control=None if "control" not in data else {
            "kp": as_float(path, "control.kp", data["control"].get("kp", 1.0), positive=True),
            "damping_ratio": as_float(path, "control.damping_ratio", data["control"].get("damping_ratio", 1.0),
                                      nonnegative=True),
            "guess_mass": None if "guess_mass" not in data["control"]
            else as_float(path, "control.guess_mass", data["control"]["guess_mass"], positive=True)},
    )


def load_3d(path: str | Path) -> Spec3D:
    path = Path(path)
    return parse_3d(read_toml(path), path)
