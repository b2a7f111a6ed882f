"""The case spec: one frozen value for a planar or a 3D capture case, whichever schema it came from.

Vector lengths that depend on the URDFs (the VMS's coordinates, the arm's joints) are checked when
the scenario is built (`vmscap.scenario`), with the same kind of message.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .actuation import ActuationSpec
from .values import as_choice, as_count, as_float, as_names, as_vector, fail, scalar_or_vector

CAPTURE_MODELS = ("pinv", "weld", "hinge")
#: The [simulation] keys and what each accepts.
SIMULATION_KEYS = ("capture", "restitution", "duration", "output_step", "rtol", "atol", "integrator")
#: Bounds where the physics (or floating point) has them; every message gives the bound.
#: Tolerances: looser than 1e-3 is no simulation (the motion's digits are gone), tighter than
#: 1e-14 below round-off. Samples: a 10 s run at 0.01 s holds 1001; a million is 80 MB of states.
RTOL = (1e-14, 1e-3)
ATOL_MAX = 1e-3
MAX_DURATION = 1e5  # s
MAX_SAMPLES = 1_000_000
#: The integrators `[simulation] integrator` names (`vmscap.stiff`): auto takes the implicit one for
#: stiff models.
INTEGRATORS = ("auto", "dop853", "radau", "bdf")


@dataclass(frozen=True)
class BaseSpec:
    """A 3D spacecraft base: a uniform box (or `inertia` about its centre) on a free-flyer."""

    mass: float
    inertia: tuple[tuple[float, ...], ...]  # (3, 3) about its centre, body axes
    size: tuple[float, float, float]


@dataclass(frozen=True)
class VmsSpec:
    """The VMS. Planar: `urdf` with its base's planar chain x_b -> y_b -> theta0 inside. 3D: a whole
    robot `urdf` whose root link is the spacecraft (loaded on a free-flyer), or an `arm` (a
    robot-data name or a URDF) mounted on a `base` box at `mount` in `mount_frame`."""

    urdf: Path | None = None
    ee_frame: str | None = "ee"  # None: the registry's default for a robot-data arm
    arm: str | None = None
    base: BaseSpec | None = None
    mount_frame: str = "spacecraft"
    mount: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0)
    lock: tuple[str, ...] | None = None  # 3D arm joints locked (default: those named *finger*)


@dataclass(frozen=True)
class SatelliteSpec:
    urdf: Path
    mass: float | None = None  # None: the URDF's mass; the inertia tensor scales with it
    radius: float | None = None  # planar: None = the radius of the URDF's disk
    contact_angle: float = 0.0  # planar: gamma, eq. (2.31)
    grapple_frame: str | None = None  # 3D: the frame that meets the end-effector's
    inertia: tuple[tuple[float, ...], ...] | None = None  # 3D: (3, 3) about the centre of mass


@dataclass(frozen=True)
class InitialSpec:
    """The state just before the impact. Planar: `vms_position` p (every coordinate, the base's
    included). 3D: `base_pose` and `arm_position`. Velocities of bodies are world-axis twists of
    their frame's origin: (x-dot, y-dot, theta-dot) in the plane, (v, omega) in space."""

    satellite_velocity: tuple[float, ...]
    vms_position: tuple[float, ...] | None = None
    vms_velocity: tuple[float, ...] | None = None  # planar: p-dot; None: at rest
    satellite_position: tuple[float, ...] | None = None  # planar: None = eq. (4.20), contact on the EE
    base_pose: tuple[float, ...] | None = None  # 3D: x, y, z, qx, qy, qz, qw
    base_twist: tuple[float, ...] | None = None  # 3D: (v, omega), world axes
    arm_position: tuple[float, ...] | None = None  # 3D: None = the robot's reference configuration
    arm_velocity: tuple[float, ...] | None = None  # 3D: None = at rest


@dataclass(frozen=True)
class SimulationSpec:
    capture: str = "weld"
    restitution: float = 0.0
    duration: float = 10.0
    output_step: float = 0.01
    rtol: float = 1e-10
    atol: float = 1e-12
    integrator: str = "auto"  # INTEGRATORS: auto takes the implicit one for stiff models


@dataclass(frozen=True)
class ControlSpec:
    """Computed torque after the capture (eq. 4.30) on the `actuated` coordinates (None: the arm's
    joints, the base free)."""

    actuated: tuple[str, ...] | None = None
    kp: float | tuple[float, ...] = 1.0  # one value, or one per actuated coordinate
    damping_ratio: float | tuple[float, ...] = 1.0  # xi: K_d = 2 xi sqrt(K_p), eq. (4.34)
    guess_mass: float | None = None  # satellite mass inside the controller; None: the true mass
    model: str | None = None  # capture model inside the controller; None: the plant's
    desired_position: tuple[float, ...] | None = None  # None: hold the capture configuration
    limits: str = "ignore"  # LIMIT_MODES: the URDF's effort and velocity limits in the loop


@dataclass(frozen=True)
class PlanSpec:
    """Capture planning's defaults (`vmscap plan`, `Scenario.plan_capture`): the objective (a name of
    PLAN_OBJECTIVES or a weighted sum `impulse=1,base-rate=100`), the window of grasp instants (s
    from the scenario's t = 0), the self-motion search (None: when the arm is redundant), a soft
    capture, the grid's instants (None: about one per second)."""

    objective: str = "impulse"
    window: tuple[float, float] = (1.0, 20.0)
    self_motion: bool | None = None
    soft: bool = False
    samples: int | None = None


@dataclass(frozen=True)
class FlexibleSpec:
    """Euler-Bernoulli links (thesis §4.2): EI and rho per link (one value serves both)."""

    model: str = "assumed-modes"  # or "tip-lumped", "segments" (`vmscap.flexible`)
    modes: int = 1
    segments: int = 20  # pieces per link: the segments model's, and the chain the assumed modes constrain
    flexural_rigidity: tuple[float, ...] = (1.14e7,)  # EI, N m^2 (Table 4.4)
    linear_density: tuple[float, ...] = (53.67,)  # rho, kg/m (Table 4.4)
    damping_ratio: float = 0.0

    def per_link(self, key: str, link: int) -> float:
        values = getattr(self, key)
        return values[0] if len(values) == 1 else values[link]


@dataclass(frozen=True)
class ScenarioSpec:
    path: Path | None
    kinematics: str  # "plane" | "space"
    vms: VmsSpec
    satellite: SatelliteSpec
    initial: InitialSpec
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    control: ControlSpec | None = None
    flexible: FlexibleSpec | None = None
    plan: PlanSpec | None = None
    actuation: ActuationSpec = field(default_factory=ActuationSpec)  # the base's actuators ([base] actuation)

    @property
    def planar(self) -> bool:
        return self.kinematics == "plane"

    def with_simulation(self, labels: dict | None = None, **changes: Any) -> "ScenarioSpec":
        """The same scenario with some simulation settings changed, checked like the file's
        (`labels` names them in messages: command-line options, say)."""
        labels = labels or {}
        checked = {k: check_simulation_value(self.path, k, v, labels.get(k), self.planar)
                   for k, v in changes.items() if v is not None}
        simulation = replace(self.simulation, **checked)
        check_simulation(self.path, simulation, {k: v for k, v in labels.items() if k in checked})
        return replace(self, simulation=simulation)

    def with_control(self, labels: dict | None = None, **changes: Any) -> "ScenarioSpec":
        """The same scenario with control settings changed, checked like the file's; with no
        [control] table in the file, these make one."""
        changes = {k: v for k, v in changes.items() if v is not None}
        if not changes:
            return self
        base = {} if self.control is None else {f.name: getattr(self.control, f.name) for f in fields(ControlSpec)}
        base.update(changes)
        base = {k: v for k, v in base.items() if v is not None}
        return replace(self, control=parse_control(base, self.path, labels={**CLI_LABELS, **(labels or {})},
                                                   planar=self.planar))

    def with_satellite_mass(self, mass: float) -> "ScenarioSpec":
        mass = as_float(self.path, "satellite.mass", mass, positive=True)
        return replace(self, satellite=replace(self.satellite, mass=mass))


def check_simulation_value(path, key: str, value, label: str | None = None, planar: bool = True):
    """Check one [simulation] value; `label` names it in the message (a command-line option, say)."""
    full = label or f"simulation.{key}"
    if key == "capture":
        if planar:
            return as_choice(path, full, value, CAPTURE_MODELS)
        return as_choice(path, full, value, ("weld", "hinge"),
                         why=" (pinv, the thesis's pseudo-inverse map, is planar only)")
    if key == "restitution":
        return as_float(path, full, value, low=0.0, high=1.0)
    if key == "rtol":
        return as_float(path, full, value, low=RTOL[0], high=RTOL[1])
    if key == "atol":
        value = as_float(path, full, value, positive=True)
        return as_float(path, full, value, high=ATOL_MAX)
    if key == "duration":
        value = as_float(path, full, value, positive=True)
        return as_float(path, full, value, high=MAX_DURATION)
    if key == "output_step":
        return as_float(path, full, value, positive=True)
    if key == "integrator":
        return as_choice(path, full, value, INTEGRATORS)
    raise ScenarioError(path, full, "unknown key")


def check_simulation(path, simulation: SimulationSpec, labels: dict | None = None) -> None:
    """Checks across keys of [simulation]."""
    labels = labels or {}
    samples = simulation.duration / simulation.output_step
    if samples > MAX_SAMPLES:
        key, value = (("duration", simulation.duration) if "duration" in labels else
                      ("output_step", simulation.output_step))
        raise ScenarioError(path, labels.get(key, f"simulation.{key}"),
                            f"{samples:.3g} samples ({simulation.duration:g} s every {simulation.output_step:g} s); "
                            f"expected at most {MAX_SAMPLES} (a coarser output_step or a shorter duration)", value)
    if simulation.capture == "pinv" and simulation.restitution != 0.0:
        raise ScenarioError(path, labels.get("restitution", "simulation.restitution"),
                            "the thesis's pinv map is plastic: expected 0", simulation.restitution)


CONTROL_KEYS = ("actuated", "kp", "damping_ratio", "guess_mass", "model", "desired_position", "limits")
CLI_LABELS = {"guess_mass": "--guess-mass", "damping_ratio": "--damping-ratio", "kp": "--kp", "actuated": "--actuated",
              "limits": "--limits"}
#: What `[control] limits` does with the URDF's effort and velocity limits: nothing (the thesis's
#: loop), a warning when the run exceeds them, or the torques clamped at the effort.
LIMIT_MODES = ("ignore", "warn", "saturate")


def parse_control(table: dict, path, labels: dict | None = None, planar: bool = True) -> ControlSpec:
    """Validate a [control] table (or command-line overrides, named by `labels`)."""
    labels = labels or {}
    key = lambda k: labels.get(k, f"control.{k}")  # noqa: E731
    for k in table:
        if k not in CONTROL_KEYS:
            raise ScenarioError(path, f"control.{k}", "unknown key; expected one of " + ", ".join(sorted(CONTROL_KEYS)))
    desired = table.get("desired_position")
    model = table.get("model")
    if model is not None:
        model = check_simulation_value(path, "capture", model, key("model"), planar)
    return ControlSpec(
        actuated=None if table.get("actuated") is None else as_names(path, key("actuated"), table["actuated"]),
        kp=scalar_or_vector(path, key("kp"), table.get("kp", 1.0), positive=True),
        damping_ratio=scalar_or_vector(path, key("damping_ratio"), table.get("damping_ratio", 1.0), nonnegative=True),
        guess_mass=None if table.get("guess_mass") is None else as_float(path, key("guess_mass"), table["guess_mass"],
                                                                         positive=True),
        model=model,
        desired_position=None if desired is None else as_vector(path, key("desired_position"), desired),
        limits=as_choice(path, key("limits"), table.get("limits", "ignore"), LIMIT_MODES),
    )


PLAN_KEYS = ("objective", "window", "self_motion", "soft", "samples")
#: The objectives capture planning minimises (`vmscap.plan.grasp.OBJECTIVES` says what each measures).
PLAN_OBJECTIVES = ("impulse", "base-rate", "joint-rate", "energy")


#: The longest window a plan searches (s), and the grid's fewest and most instants.
MAX_PLAN_WINDOW = 600.0
PLAN_SAMPLES = (2, 10_000)


def plan_objective(path, key: str, text) -> tuple[tuple[str, float], ...]:
    """`impulse`, or a weighted sum `impulse=1,base-rate=100`: names of PLAN_OBJECTIVES, each once,
    weights finite and >= 0, not all zero (a sum of nothing ranks every grasp alike). The scenario's
    [plan] objective and the command line's --objective, by the same rules."""
    expected = "; expected one of " + ", ".join(PLAN_OBJECTIVES) + " or a weighted sum such as impulse=1,base-rate=100"
    if not isinstance(text, str):
        fail(path, key, text, "expected a string naming" + expected[len("; expected"):])
    weights: list[tuple[str, float]] = []
    for part in text.split(","):
        name, sep, w = (x.strip() for x in part.partition("="))
        if name not in PLAN_OBJECTIVES:
            fail(path, key, text, f"unknown objective {name!r}" + expected)
        if any(name == n for n, _ in weights):
            fail(path, key, text, f"{name} appears twice; expected each objective once")
        try:
            weight = float(w) if sep else 1.0
        except ValueError:
            weight = math.nan
        if not (math.isfinite(weight) and weight >= 0):
            fail(path, key, text, f"weight {w!r} of {name}: expected a number >= 0")
        weights.append((name, weight))
    if not any(w > 0 for _, w in weights):
        fail(path, key, text, "every weight is 0: expected at least one > 0")
    return tuple(weights)


def plan_window(path, key: str, value) -> tuple[float, float]:
    """Grasp instants [T0, T1], s from the scenario's t = 0: 0 < T0 < T1, T1 - T0 <= MAX_PLAN_WINDOW."""
    t0, t1 = as_vector(path, key, value, 2, " (T0, T1: s)")
    if not (0 < t0 < t1 and t1 - t0 <= MAX_PLAN_WINDOW):
        fail(path, key, [t0, t1], "expected 0 < T0 < T1 (s from the scenario's capture instant: the approach needs "
             f"time) and a window of at most {MAX_PLAN_WINDOW:g} s")
    return t0, t1


def plan_samples(path, key: str, value) -> int:
    return as_count(path, key, value, *PLAN_SAMPLES)


def parse_plan(table: dict, path) -> PlanSpec:
    """Validate a [plan] table."""
    for k in table:
        if k not in PLAN_KEYS:
            raise ScenarioError(path, f"plan.{k}", "unknown key; expected one of " + ", ".join(sorted(PLAN_KEYS)))
    default = PlanSpec()
    objective = table.get("objective", default.objective)
    plan_objective(path, "plan.objective", objective)
    window = plan_window(path, "plan.window", table.get("window", list(default.window)))
    flags = {}
    for k in ("self_motion", "soft"):
        if k in table and not isinstance(table[k], bool):
            fail(path, f"plan.{k}", table[k], "expected true or false")
        flags[k] = table.get(k, getattr(default, k))
    samples = table.get("samples")
    if samples is not None:
        plan_samples(path, "plan.samples", samples)
    return PlanSpec(objective, window, flags["self_motion"], flags["soft"], samples)


def check_control_lengths(path, control: ControlSpec, k: int) -> None:
    """Per-coordinate values of [control] must come one per actuated coordinate."""
    for name in ("kp", "damping_ratio", "desired_position"):
        value = getattr(control, name)
        if isinstance(value, tuple) and len(value) != k:
            fail(path, f"control.{name}", list(value), f"expected one value per actuated coordinate ({k})")
