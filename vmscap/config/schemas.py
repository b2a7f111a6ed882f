"""The two TOML schemas of a scenario, read into one `ScenarioSpec`.

Planar (the thesis's): `[vms] urdf` holds the base's planar chain; `[satellite]` a disk with
`radius` and `contact_angle`; `[initial] vms_position`, `satellite_velocity` (x_O-dot, y_O-dot,
theta_O-dot). 3D: a spacecraft on a free-flyer -- a whole-robot `[vms] urdf`, or an `arm` on a
`[base]` box --, a satellite URDF with a `grapple_frame`, `[initial] base_pose`, `arm_position`,
`satellite_twist` (v, omega of the satellite frame's origin, world axes). A file is 3D when it has
any key only the 3D schema knows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ScenarioError
from .spec import (
    CONTROL_KEYS,
    SIMULATION_KEYS,
    BaseSpec,
    FlexibleSpec,
    InitialSpec,
    SatelliteSpec,
    ScenarioSpec,
    SimulationSpec,
    VmsSpec,
    check_simulation,
    check_simulation_value,
    parse_control,
)
from .values import (
    as_choice,
    as_count,
    as_float,
    as_str,
    as_vector,
    check_tables,
    fail,
    read_toml,
    require,
    resolve_file,
    scalar_or_vector,
)

ROBOT_PREFIX = "example-robot-data:"
FLEXIBLE_MODELS = ("assumed-modes", "tip-lumped", "segments")
#: The assumed modes' chain must resolve its mode shapes (mode j has j - 1 nodes).
PIECES_PER_MODE = 4
FLEXIBLE_KEYS = ("model", "modes", "segments", "flexural_rigidity", "linear_density", "damping_ratio")
#: Bounds that keep a user's number from exhausting the machine (the message gives the bound).
MAX_MODES, MAX_SEGMENTS = 12, 200
#: The largest speed (m/s) or spin (rad/s) a scenario may give a body: far above a capture's (a few
#: m/s, the thesis's 1 m/s), far below what leaves floating point in the energies.
MAX_SPEED = 1e4


def velocity(path, key, value, length: int | None = None, what: str = "") -> tuple[float, ...]:
    """A vector of speeds and spins, each within MAX_SPEED."""
    out = as_vector(path, key, value, length, what)
    for i, x in enumerate(out):
        if abs(x) > MAX_SPEED:
            fail(path, f"{key}[{i}]", x, f"expected |value| <= {MAX_SPEED:g} (m/s, rad/s)")
    return out

PLANAR = {
    "vms": {"urdf", "ee_frame"},
    "satellite": {"urdf", "mass", "radius", "contact_angle"},
    "initial": {"vms_position", "vms_velocity", "satellite_velocity", "satellite_position"},
    "simulation": set(SIMULATION_KEYS),
    "control": set(CONTROL_KEYS),
    "flexible": set(FLEXIBLE_KEYS),
}
SPACE = {
    "base": {"mass", "size", "inertia"},
    "vms": {"urdf", "arm", "mount_frame", "mount", "ee_frame", "lock"},
    "satellite": {"urdf", "grapple_frame", "mass", "inertia"},
    "initial": {"base_pose", "base_twist", "arm_position", "arm_velocity", "satellite_twist"},
    "simulation": set(SIMULATION_KEYS),
    "control": set(CONTROL_KEYS),
}
#: Keys only the 3D schema has: any of them makes a file 3D.
_SPACE_ONLY = {section: keys - PLANAR.get(section, set()) for section, keys in SPACE.items()}


def is_3d(data: dict) -> bool:
    """A 3D scenario has a [base] table or a key only the 3D schema knows (an `arm`, a
    `grapple_frame`, a `base_pose`, a `satellite_twist`, ...)."""
    if "base" in data:
        return True
    return any(isinstance(data.get(s), dict) and set(data[s]) & keys for s, keys in _SPACE_ONLY.items())


def parse_scenario(data: dict, path: Path) -> ScenarioSpec:
    """Validate the parsed TOML of a scenario (keys, types, ranges) into a ScenarioSpec."""
    return (_parse_space if is_3d(data) else _parse_plane)(data, path)


def load_spec(path: str | Path) -> ScenarioSpec:
    path = Path(path)
    return parse_scenario(read_toml(path), path)


def _simulation(path, table: dict, planar: bool) -> SimulationSpec:
    simulation = SimulationSpec(**{k: check_simulation_value(path, k, v, planar=planar) for k, v in table.items()})
    check_simulation(path, simulation)
    return simulation


def _parse_plane(data: dict, path: Path) -> ScenarioSpec:
    check_tables(path, data, PLANAR, own=("control", "flexible"))
    require(path, data, (("vms", "urdf"), ("satellite", "urdf"), ("initial", "vms_position"),
                         ("initial", "satellite_velocity")))
    vms_t, sat_t, ini_t = data["vms"], data["satellite"], data["initial"]
    opt = lambda t, k, key, **kw: None if k not in t else as_float(path, key, t[k], **kw)  # noqa: E731
    vec = lambda k, n=None: None if k not in ini_t else as_vector(path, f"initial.{k}", ini_t[k], n)  # noqa: E731
    return ScenarioSpec(
        path=path, kinematics="plane",
        vms=VmsSpec(urdf=resolve_file(path, "vms.urdf", vms_t["urdf"]),
                    ee_frame=as_str(path, "vms.ee_frame", vms_t.get("ee_frame", "ee"))),
        satellite=SatelliteSpec(
            urdf=resolve_file(path, "satellite.urdf", sat_t["urdf"]),
            mass=opt(sat_t, "mass", "satellite.mass", positive=True),
            radius=opt(sat_t, "radius", "satellite.radius", positive=True),
            contact_angle=as_float(path, "satellite.contact_angle", sat_t.get("contact_angle", 0.0))),
        initial=InitialSpec(satellite_velocity=velocity(path, "initial.satellite_velocity", ini_t["satellite_velocity"], 3),
                            vms_position=vec("vms_position"),
                            vms_velocity=None if "vms_velocity" not in ini_t else
                            velocity(path, "initial.vms_velocity", ini_t["vms_velocity"]),
                            satellite_position=vec("satellite_position", 3)),
        simulation=_simulation(path, data.get("simulation", {}), True),
        control=None if "control" not in data else parse_control(data["control"], path),
        flexible=None if "flexible" not in data else parse_flexible(data["flexible"], path),
    )


def quaternion_pose(path, key, value) -> tuple[float, ...]:
    """x, y, z, qx, qy, qz, qw with a unit quaternion (to 1e-9: a pose, not a direction)."""
    pose = as_vector(path, key, value, 7, " (x, y, z, qx, qy, qz, qw)")
    norm = float(np.linalg.norm(pose[3:]))
    if abs(norm - 1.0) > 1e-9:
        fail(path, key, list(value), f"the quaternion (qx, qy, qz, qw) has norm {norm:.9g}; expected a unit quaternion")
    return pose


def inertia_matrix(path, key, value) -> tuple[tuple[float, ...], ...]:
    """A 3x3 inertia about the centre of mass: symmetric, positive definite, and a rigid body's
    (each principal moment at most the sum of the other two)."""
    if not isinstance(value, list) or len(value) != 3:
        fail(path, key, value, "expected a 3x3 matrix [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]")
    I = np.array([as_vector(path, f"{key}[{i}]", row, 3) for i, row in enumerate(value)])
    if not np.allclose(I, I.T, rtol=1e-12, atol=1e-12 * np.abs(I).max()):
        fail(path, key, value, "not symmetric")
    eig = np.linalg.eigvalsh(I)
    if eig[0] <= 0:
        fail(path, key, value, f"not positive definite (eigenvalues {', '.join(f'{e:.4g}' for e in eig)})")
    if eig[2] > eig[0] + eig[1] + 1e-9 * eig[2]:
        fail(path, key, value, "violates the triangle inequality of a rigid body's principal moments")
    return tuple(tuple(float(x) for x in row) for row in I)


def _base(path, table: dict) -> BaseSpec:
    mass = as_float(path, "base.mass", table["mass"], positive=True)
    size = as_vector(path, "base.size", table.get("size", [1.0, 1.0, 1.0]), 3)
    if min(size) <= 0:
        fail(path, "base.size", list(size), "expected three lengths > 0")
    a, b, c = size
    if "inertia" in table:
        inertia = inertia_matrix(path, "base.inertia", table["inertia"])
    else:
        inertia = tuple(tuple(row) for row in (mass / 12 * np.diag([b * b + c * c, a * a + c * c, a * a + b * b])).tolist())
    return BaseSpec(mass, inertia, (a, b, c))


def _parse_space(data: dict, path: Path) -> ScenarioSpec:
    check_tables(path, data, SPACE, own=("control",),
                 why={"flexible": "flexible links are planar only (the thesis's §4.2 beams): remove [flexible]"})
    vms_t, sat_t, ini_t = (data.get(s, {}) for s in ("vms", "satellite", "initial"))
    # a robot-data arm of the registry has a default end-effector frame (`model.registry`)
    robot_arm = isinstance(vms_t.get("arm"), str) and vms_t["arm"].startswith(ROBOT_PREFIX)
    require(path, data, (("satellite", "urdf"),) if robot_arm else (("vms", "ee_frame"), ("satellite", "urdf")))
    if ("urdf" in vms_t) == ("arm" in vms_t):
        raise ScenarioError(path, "vms", "expected one of vms.urdf (a whole robot, its root link the spacecraft) "
                            "and vms.arm (an arm on the [base] box)")
    if "arm" in vms_t and "base" not in data:
        raise ScenarioError(path, "base", "missing: vms.arm needs a [base] table (the spacecraft the arm is mounted on)")
    if "urdf" in vms_t and "base" in data:
        raise ScenarioError(path, "base", "a whole-robot vms.urdf carries its own spacecraft: remove [base]")
    if "base" in data:
        require(path, data, (("base", "mass"),))
    arm = None
    if "arm" in vms_t:
        arm = as_str(path, "vms.arm", vms_t["arm"])
        if not arm.startswith(ROBOT_PREFIX):
            arm = str(resolve_file(path, "vms.arm", arm))
    lock = vms_t.get("lock")
    if lock is not None and (not isinstance(lock, list) or not all(isinstance(x, str) for x in lock)):
        fail(path, "vms.lock", lock, "expected a list of joint names")
    opt_vec = lambda k, n=None: None if k not in ini_t else as_vector(path, f"initial.{k}", ini_t[k], n)  # noqa: E731
    return ScenarioSpec(
        path=path, kinematics="space",
        vms=VmsSpec(
            urdf=None if "urdf" not in vms_t else resolve_file(path, "vms.urdf", vms_t["urdf"]),
            ee_frame=None if "ee_frame" not in vms_t else as_str(path, "vms.ee_frame", vms_t["ee_frame"]),
            arm=arm, base=None if "base" not in data else _base(path, data["base"]),
            mount_frame=as_str(path, "vms.mount_frame", vms_t.get("mount_frame", "spacecraft")),
            mount=quaternion_pose(path, "vms.mount", vms_t.get("mount", [0, 0, 0, 0, 0, 0, 1])),
            lock=None if lock is None else tuple(lock)),
        satellite=SatelliteSpec(
            urdf=resolve_file(path, "satellite.urdf", sat_t["urdf"]),
            grapple_frame=as_str(path, "satellite.grapple_frame", sat_t.get("grapple_frame", "grapple")),
            mass=None if "mass" not in sat_t else as_float(path, "satellite.mass", sat_t["mass"], positive=True),
            inertia=None if "inertia" not in sat_t else inertia_matrix(path, "satellite.inertia", sat_t["inertia"])),
        initial=InitialSpec(
            satellite_velocity=velocity(path, "initial.satellite_twist", ini_t.get("satellite_twist", [0.0] * 6), 6,
                                        " (v, omega: world axes)"),
            base_pose=quaternion_pose(path, "initial.base_pose", ini_t.get("base_pose", [0, 0, 0, 0, 0, 0, 1])),
            base_twist=velocity(path, "initial.base_twist", ini_t.get("base_twist", [0.0] * 6), 6,
                                " (v, omega: world axes)"),
            arm_position=opt_vec("arm_position"),
            arm_velocity=None if "arm_velocity" not in ini_t else velocity(path, "initial.arm_velocity", ini_t["arm_velocity"])),
        simulation=_simulation(path, data.get("simulation", {}), False),
        control=None if "control" not in data else parse_control(data["control"], path, planar=False),
    )


def parse_flexible(table: dict, path, labels: dict | None = None) -> FlexibleSpec:
    """Validate a [flexible] table (or command-line overrides, named by `labels`)."""
    labels = labels or {}
    key = lambda k: labels.get(k, f"flexible.{k}")  # noqa: E731
    for k in table:
        if k not in FLEXIBLE_KEYS:
            raise ScenarioError(path, f"flexible.{k}", "unknown key; expected one of " + ", ".join(sorted(FLEXIBLE_KEYS)))
    default = FlexibleSpec()
    per_link = {}
    for k in ("flexural_rigidity", "linear_density"):
        value = scalar_or_vector(path, key(k), table.get(k, getattr(default, k)[0]), positive=True)
        per_link[k] = value if isinstance(value, tuple) else (value,)
        if len(per_link[k]) not in (1, 2):
            fail(path, key(k), list(per_link[k]), "expected one value, or one per link (2)")
    spec = FlexibleSpec(
        model=as_choice(path, key("model"), table.get("model", default.model), FLEXIBLE_MODELS),
        modes=as_count(path, key("modes"), table.get("modes", default.modes), 1, MAX_MODES),
        segments=as_count(path, key("segments"), table.get("segments", default.segments), 2, MAX_SEGMENTS),
        damping_ratio=as_float(path, key("damping_ratio"), table.get("damping_ratio", default.damping_ratio),
                               nonnegative=True),
        **per_link,
    )
    if spec.model == "assumed-modes" and spec.segments < PIECES_PER_MODE * spec.modes:
        fail(path, key("segments"), spec.segments, f"the chain under {spec.modes} modes needs at least "
             f"{PIECES_PER_MODE} pieces per mode: expected >= {PIECES_PER_MODE * spec.modes}")
    return spec
