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
from .actuation import ACTUATION_KEYS, ActuationSpec, parse_actuation
from .spec import (
    CONTROL_KEYS,
    PLAN_KEYS,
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
    parse_plan,
)
from .values import (
    as_choice,
    as_count,
    as_float,
    as_str,
    as_vector,
    check_inertia,
    check_tables,
    fail,
    read_toml,
    require,
    resolve_file,
    scalar_or_vector,
    unit_quaternion,
    velocity,
)

ROBOT_PREFIX = "example-robot-data:"
FLEXIBLE_MODELS = ("assumed-modes", "tip-lumped", "segments")
#: The assumed modes' chain must resolve its mode shapes (mode j has j - 1 nodes).
PIECES_PER_MODE = 4
FLEXIBLE_KEYS = ("model", "modes", "segments", "flexural_rigidity", "linear_density", "damping_ratio")
#: Bounds that keep a user's number from exhausting the machine (the message gives the bound).
MAX_MODES, MAX_SEGMENTS = 12, 200
#: Physical bounds of the [flexible] numbers. EI (N m^2): a thread's 1e-6 to a bridge girder's
#: 1e14 (the thesis's links 1.14e7); rho (kg/m): a thread's 1e-6 to a solid steel beam's 1e5 (the
#: thesis's 53.67); beyond, the frequency equation's tip ratios (4.55) and the modes leave floating
#: point (rho = 1e-300 never brackets a root). The modal damping ratio: 0 (none) to 10 (a mode
#: ten times overdamped is a drag, not a vibration; 1e300 overflowed the damping constants).
FLEXIBLE_BOUNDS = {"flexural_rigidity": (1e-6, 1e14), "linear_density": (1e-6, 1e5), "damping_ratio": (0.0, 10.0)}

PLANAR = {
    "base": set(ACTUATION_KEYS),  # the base's actuators (`config.actuation`); its body is the URDF's
    "vms": {"urdf", "ee_frame"},
    "satellite": {"urdf", "mass", "radius", "contact_angle"},
    "initial": {"vms_position", "vms_velocity", "satellite_velocity", "satellite_position"},
    "simulation": set(SIMULATION_KEYS),
    "control": set(CONTROL_KEYS),
    "flexible": set(FLEXIBLE_KEYS),
    "plan": set(PLAN_KEYS),
}
SPACE = {
    "base": {"mass", "size", "inertia", *ACTUATION_KEYS},
    "vms": {"urdf", "arm", "mount_frame", "mount", "ee_frame", "lock"},
    "satellite": {"urdf", "grapple_frame", "mass", "inertia"},
    "initial": {"base_pose", "base_twist", "arm_position", "arm_velocity", "satellite_twist"},
    "simulation": set(SIMULATION_KEYS),
    "control": set(CONTROL_KEYS),
    "plan": set(PLAN_KEYS),
}
#: Keys only the 3D schema has: any of them makes a file 3D.
_SPACE_ONLY = {section: keys - PLANAR.get(section, set()) for section, keys in SPACE.items()}


def is_3d(data: dict) -> bool:
    """A 3D scenario has a key only the 3D schema knows (a [base] body's `mass`, `size` or `inertia`,
    an `arm`, a `grapple_frame`, a `base_pose`, a `satellite_twist`, ...). A [base] key neither
    schema knows says nothing of the schema: it is a typo (`thruster_forc`), reported as one, not
    as every planar key the 3D schema refuses."""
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
    check_tables(path, data, PLANAR, own=("control", "flexible", "plan"))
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
        plan=None if "plan" not in data else parse_plan(data["plan"], path),
        flexible=None if "flexible" not in data else parse_flexible(data["flexible"], path),
        actuation=_actuation(path, data, True),
    )


def _actuation(path, data: dict, planar: bool) -> ActuationSpec:
    table = data.get("base", {})
    return parse_actuation({k: v for k, v in table.items() if k in ACTUATION_KEYS}, path, planar)


def quaternion_pose(path, key, value) -> tuple[float, ...]:
    """x, y, z, qx, qy, qz, qw with a unit quaternion (to 1e-9: a pose, not a direction)."""
    pose = as_vector(path, key, value, 7, " (x, y, z, qx, qy, qz, qw)")
    unit_quaternion(path, key, list(value), pose[3:])
    return pose


def inertia_matrix(path, key, value) -> tuple[tuple[float, ...], ...]:
    """A 3x3 inertia about the centre of mass: symmetric, positive definite, and a rigid body's
    (each principal moment at most the sum of the other two)."""
    if not isinstance(value, list) or len(value) != 3:
        fail(path, key, value, "expected a 3x3 matrix [[Ixx, Ixy, Ixz], [Ixy, Iyy, Iyz], [Ixz, Iyz, Izz]]")
    I = np.array([as_vector(path, f"{key}[{i}]", row, 3) for i, row in enumerate(value)])
    check_inertia(path, key, value, I)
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
    check_tables(path, data, SPACE, own=("control", "plan"),
                 why={"flexible": "flexible links are planar only (the thesis's §4.2 beams): remove [flexible]"})
    vms_t, sat_t, ini_t = (data.get(s, {}) for s in ("vms", "satellite", "initial"))
    # a robot-data arm of the registry has a default end-effector frame (`model.registry`)
    robot_arm = isinstance(vms_t.get("arm"), str) and vms_t["arm"].startswith(ROBOT_PREFIX)
    require(path, data, (("satellite", "urdf"),) if robot_arm else (("vms", "ee_frame"), ("satellite", "urdf")))
    if ("urdf" in vms_t) == ("arm" in vms_t):
        raise ScenarioError(path, "vms", "expected one of vms.urdf (a whole robot, its root link the spacecraft) "
                            "and vms.arm (an arm on the [base] box)")
    body = set(data.get("base", {})) - set(ACTUATION_KEYS)  # the [base] box's keys, not its actuators'
    if "arm" in vms_t and not body:
        raise ScenarioError(path, "base", "missing: vms.arm needs a [base] table (the spacecraft the arm is mounted on)")
    if "urdf" in vms_t and body:
        raise ScenarioError(path, "base", "a whole-robot vms.urdf carries its own spacecraft: keep only the "
                            "actuation keys in [base]")
    if body:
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
            arm=arm, base=None if not body else _base(path, data["base"]),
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
        plan=None if "plan" not in data else parse_plan(data["plan"], path),
        actuation=_actuation(path, data, False),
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
        low, high = FLEXIBLE_BOUNDS[k]
        value = scalar_or_vector(path, key(k), table.get(k, getattr(default, k)[0]), positive=True, low=low, high=high)
        per_link[k] = value if isinstance(value, tuple) else (value,)
        if len(per_link[k]) not in (1, 2):
            fail(path, key(k), list(per_link[k]), "expected one value, or one per link (2)")
    spec = FlexibleSpec(
        model=as_choice(path, key("model"), table.get("model", default.model), FLEXIBLE_MODELS),
        modes=as_count(path, key("modes"), table.get("modes", default.modes), 1, MAX_MODES),
        segments=as_count(path, key("segments"), table.get("segments", default.segments), 2, MAX_SEGMENTS),
        damping_ratio=as_float(path, key("damping_ratio"), table.get("damping_ratio", default.damping_ratio),
                               low=0.0, high=FLEXIBLE_BOUNDS["damping_ratio"][1]),
        **per_link,
    )
    if spec.model == "assumed-modes" and spec.segments < PIECES_PER_MODE * spec.modes:
        fail(path, key("segments"), spec.segments, f"the chain under {spec.modes} modes needs at least "
             f"{PIECES_PER_MODE} pieces per mode: expected >= {PIECES_PER_MODE * spec.modes}")
    return spec
