"""Scenario files: TOML in, validated frozen dataclasses out.

Every check names the file, the key and the value, so that a user can fix a scenario from the
message alone. The file is data: it is parsed with a TOML parser and never evaluated.

Vector lengths depend on the URDF (nv of the VMS), so they are checked when the scenario is built
(`vmscap.scenario`), with the same kind of message.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from .errors import ScenarioError

CAPTURE_MODELS = ("pinv", "weld", "hinge")


@dataclass(frozen=True)
class VmsSpec:
    urdf: Path
    ee_frame: str = "ee"


@dataclass(frozen=True)
class SatelliteSpec:
    urdf: Path
    mass: float | None = None  # None: the URDF's mass
    radius: float | None = None  # None: the radius of the URDF's disk
    contact_angle: float = 0.0  # gamma, eq. (2.31)


@dataclass(frozen=True)
class InitialSpec:
    vms_position: tuple[float, ...]
    satellite_velocity: tuple[float, ...]
    vms_velocity: tuple[float, ...] | None = None  # None: at rest
    satellite_position: tuple[float, ...] | None = None  # None: eq. (4.20) and contact on the EE


@dataclass(frozen=True)
class SimulationSpec:
    capture: str = "weld"
    restitution: float = 0.0
    duration: float = 10.0
    output_step: float = 0.01
    rtol: float = 1e-10
    atol: float = 1e-12
    integrator: str = "auto"  # `stiff.INTEGRATORS`: auto takes the implicit one for stiff models


@dataclass(frozen=True)
class ControlSpec:
    """Computed torque after the capture (eq. 4.30) on the `actuated` coordinates."""

    actuated: tuple[str, ...]
    kp: float | tuple[float, ...] = 1.0  # one value, or one per actuated coordinate
    damping_ratio: float | tuple[float, ...] = 1.0  # xi: K_d = 2 xi sqrt(K_p), eq. (4.34)
    guess_mass: float | None = None  # satellite mass inside the controller; None: the true mass
    model: str | None = None  # capture model inside the controller; None: the plant's
    desired_position: tuple[float, ...] | None = None  # None: hold the capture configuration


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
    vms: VmsSpec
    satellite: SatelliteSpec
    initial: InitialSpec
    simulation: SimulationSpec = field(default_factory=SimulationSpec)
    control: ControlSpec | None = None
    flexible: FlexibleSpec | None = None

    def with_simulation(self, **changes: Any) -> "ScenarioSpec":
        """The same scenario with some simulation settings changed (validated like the file)."""
        checked = {k: check_simulation_value(self.path, k, v) for k, v in changes.items() if v is not None}
        simulation = replace(self.simulation, **checked)
        check_simulation(self.path, simulation)
        return replace(self, simulation=simulation)

    def with_control(self, **changes: Any) -> "ScenarioSpec":
        """The same scenario with control settings changed (validated like the file's).

        With no [control] table in the file, `actuated` must be among the changes."""
        changes = {k: v for k, v in changes.items() if v is not None}
        if not changes:
            return self
        base = {} if self.control is None else {
            f: getattr(self.control, f) for f in ControlSpec.__dataclass_fields__}
        base.update(changes)
        return replace(self, control=parse_control(base, self.path, labels=_CLI_LABELS))

    def with_satellite_mass(self, mass: float) -> "ScenarioSpec":
        return replace(self, satellite=replace(self.satellite, mass=as_float(self.path, "satellite.mass", mass, positive=True)))


# --- value checks, shared by the file parser and the command-line overrides --------------------


def _fail(path, key, value, expected):
    raise ScenarioError(path, key, expected, value)


def as_float(path, key, value, *, positive=False, nonnegative=False, low=None, high=None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        _fail(path, key, value, "expected a number")
    value = float(value)
    if not math.isfinite(value):
        _fail(path, key, value, "expected a finite number")
    if positive and value <= 0:
        _fail(path, key, value, "expected a number > 0")
    if nonnegative and value < 0:
        _fail(path, key, value, "expected a number >= 0")
    if low is not None and high is not None and not low <= value <= high:
        _fail(path, key, value, f"expected a number in [{low:g}, {high:g}]")
    return value


def as_vector(path, key, value, length: int | None = None) -> tuple[float, ...]:
    if not isinstance(value, list):
        _fail(path, key, value, "expected a list of numbers")
    out = tuple(as_float(path, f"{key}[{i}]", x) for i, x in enumerate(value))
    if length is not None and len(out) != length:
        _fail(path, key, value, f"expected {length} numbers, got {len(out)}")
    return out


def as_str(path, key, value) -> str:
    if not isinstance(value, str) or not value:
        _fail(path, key, value, "expected a non-empty string")
    return value


def as_choice(path, key, value, choices) -> str:
    if value not in choices:
        _fail(path, key, value, "expected one of " + ", ".join(repr(c) for c in choices))
    return value


def check_simulation_value(path, key: str, value, label: str | None = None):
    """Check one [simulation] value; `label` names it in the message (a command-line option, say)."""
    full = label or f"simulation.{key}"
    if key == "capture":
        return as_choice(path, full, value, CAPTURE_MODELS)
    if key == "restitution":
        return as_float(path, full, value, low=0.0, high=1.0)
    if key in ("duration", "output_step", "rtol", "atol"):
        return as_float(path, full, value, positive=True)
    if key == "integrator":
        from .stiff import INTEGRATORS

        return as_choice(path, full, value, INTEGRATORS)
    raise ScenarioError(path, full, "unknown key")


def check_simulation(path, simulation: SimulationSpec) -> None:
    """Checks across keys of [simulation]."""
    if simulation.capture == "pinv" and simulation.restitution != 0.0:
        raise ScenarioError(
            path, "simulation.restitution", "the thesis's pinv map is plastic: expected 0", simulation.restitution
        )


# --- the file -------------------------------------------------------------------------------

_CONTROL_KEYS = {"actuated", "kp", "damping_ratio", "guess_mass", "model", "desired_position"}
_CLI_LABELS = {"guess_mass": "--guess-mass", "damping_ratio": "--damping-ratio", "kp": "--kp", "actuated": "--actuated"}


def _scalar_or_vector(path, key, value, **checks) -> float | tuple[float, ...]:
    if isinstance(value, (list, tuple)):
        if not value:
            _fail(path, key, value, "expected a number or a non-empty list of numbers")
        return tuple(as_float(path, f"{key}[{i}]", x, **checks) for i, x in enumerate(value))
    return as_float(path, key, value, **checks)


def parse_control(table: dict, path, labels: dict | None = None) -> ControlSpec:
    """Validate a [control] table (or command-line overrides, named by `labels`)."""
    labels = labels or {}
    key = lambda k: labels.get(k, f"control.{k}")  # noqa: E731
    for k in table:
        if k not in _CONTROL_KEYS:
            raise ScenarioError(path, f"control.{k}", "unknown key; expected one of " + ", ".join(sorted(_CONTROL_KEYS)))
    if "actuated" not in table:
        raise ScenarioError(path, key("actuated"), "missing: name the actuated coordinates, e.g. [\"theta0\", \"q1\", \"q2\"]")
    actuated = table["actuated"]
    if (not isinstance(actuated, (list, tuple)) or not actuated
            or not all(isinstance(a, str) and a for a in actuated)):
        _fail(path, key("actuated"), actuated, "expected a non-empty list of coordinate names")
    if len(set(actuated)) != len(actuated):
        _fail(path, key("actuated"), list(actuated), "names a coordinate twice")
    desired = table.get("desired_position")
    return ControlSpec(
        actuated=tuple(actuated),
        kp=_scalar_or_vector(path, key("kp"), table.get("kp", 1.0), positive=True),
        damping_ratio=_scalar_or_vector(path, key("damping_ratio"), table.get("damping_ratio", 1.0), nonnegative=True),
        guess_mass=None if table.get("guess_mass") is None else as_float(path, key("guess_mass"), table["guess_mass"], positive=True),
        model=None if table.get("model") is None else as_choice(path, key("model"), table["model"], CAPTURE_MODELS),
        desired_position=None if desired is None else as_vector(path, key("desired_position"), list(desired)),
    )


_SECTIONS = {
    "vms": {"urdf", "ee_frame"},
    "satellite": {"urdf", "mass", "radius", "contact_angle"},
    "initial": {"vms_position", "vms_velocity", "satellite_velocity", "satellite_position"},
    "simulation": {"capture", "restitution", "duration", "output_step", "rtol", "atol", "integrator"},
    "control": _CONTROL_KEYS,
    "flexible": {"model", "modes", "segments", "flexural_rigidity", "linear_density", "damping_ratio"},
}
FLEXIBLE_MODELS = ("assumed-modes", "tip-lumped", "segments")
#: The assumed modes' chain must resolve its mode shapes (mode j has j - 1 nodes).
PIECES_PER_MODE = 4
_REQUIRED = {
    "vms": {"urdf"},
    "satellite": {"urdf"},
    "initial": {"vms_position", "satellite_velocity"},
    "simulation": set(),
}


def read_toml(path: Path) -> dict:
    """Parse a TOML file; an unreadable or malformed file is a user error naming the file."""
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise ScenarioError(path, None, "no such file") from None
    except IsADirectoryError:
        raise ScenarioError(path, None, "is a directory, expected a TOML file") from None
    except PermissionError:
        raise ScenarioError(path, None, "cannot be read (permission denied)") from None
    except UnicodeDecodeError:
        raise ScenarioError(path, None, "is not UTF-8 text") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, None, f"invalid TOML: {exc}") from None


def resolve_file(path: Path, key: str, value) -> Path:
    """A file named in the scenario, relative to the scenario's folder, and confined to the
    folders a scenario may use (`vmscap.paths`)."""
    from .paths import allowed_roots, inside

    text = as_str(path, key, value)
    target = (path.parent / text).resolve()
    if not inside(target, allowed_roots(path)):
        _fail(path, key, value, "outside the scenario's folder, vmscap's models and the robot-data packages: refused")
    if not target.is_file():
        _fail(path, key, value, f"no such file ({target})")
    return target


def check_tables(path, data: dict, sections: dict, own=()) -> None:
    """Every top-level name a known section holding a table, every key a known one (but in the
    sections of `own`, whose parsers check their keys with their own messages)."""
    for name, value in data.items():
        if name not in sections:
            raise ScenarioError(path, name, "unknown section; expected one of " + ", ".join(sections))
        if not isinstance(value, dict):
            _fail(path, name, value, "expected a table")
        if name in own:
            continue
        for key in value:
            if key not in sections[name]:
                raise ScenarioError(path, f"{name}.{key}", "unknown key; expected one of " + ", ".join(sorted(sections[name])))


def parse_scenario(data: dict, path: Path) -> ScenarioSpec:
    """Validate the parsed TOML of a scenario (keys, types, ranges) into a ScenarioSpec."""
    check_tables(path, data, _SECTIONS, own=("control", "flexible"))  # those two: their parsers' messages
    tables = {}
    for name in _SECTIONS:
        if name in ("control", "flexible"):
            continue
        table = data.get(name, {})
        for key in _REQUIRED[name]:
            if key not in table:
                raise ScenarioError(path, f"{name}.{key}", "missing")
        tables[name] = table

    vms_t, sat_t, ini_t, sim_t = (tables[n] for n in ("vms", "satellite", "initial", "simulation"))
    vms = VmsSpec(
        urdf=resolve_file(path, "vms.urdf", vms_t["urdf"]),
        ee_frame=as_str(path, "vms.ee_frame", vms_t.get("ee_frame", "ee")),
    )
    opt = lambda t, k, key, **kw: None if k not in t else as_float(path, key, t[k], **kw)  # noqa: E731
    satellite = SatelliteSpec(
        urdf=resolve_file(path, "satellite.urdf", sat_t["urdf"]),
        mass=opt(sat_t, "mass", "satellite.mass", positive=True),
        radius=opt(sat_t, "radius", "satellite.radius", positive=True),
        contact_angle=as_float(path, "satellite.contact_angle", sat_t.get("contact_angle", 0.0)),
    )
    vec = lambda k: None if k not in ini_t else as_vector(path, f"initial.{k}", ini_t[k])  # noqa: E731
    initial = InitialSpec(
        vms_position=vec("vms_position"),
        vms_velocity=vec("vms_velocity"),
        satellite_velocity=as_vector(path, "initial.satellite_velocity", ini_t["satellite_velocity"], 3),
        satellite_position=None
        if "satellite_position" not in ini_t
        else as_vector(path, "initial.satellite_position", ini_t["satellite_position"], 3),
    )
    simulation = SimulationSpec(**{k: check_simulation_value(path, k, v) for k, v in sim_t.items()})
    check_simulation(path, simulation)
    control = None if "control" not in data else parse_control(data["control"], path)
    flexible = None if "flexible" not in data else parse_flexible(data["flexible"], path)
    return ScenarioSpec(path=path, vms=vms, satellite=satellite, initial=initial, simulation=simulation, control=control,
                        flexible=flexible)


def as_count(path, key, value, minimum: int) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        _fail(path, key, value, f"expected an integer >= {minimum}")
    return value


def parse_flexible(table: dict, path, labels: dict | None = None) -> FlexibleSpec:
    """Validate a [flexible] table (or command-line overrides, named by `labels`)."""
    labels = labels or {}
    key = lambda k: labels.get(k, f"flexible.{k}")  # noqa: E731
    for k in table:
        if k not in _SECTIONS["flexible"]:
            raise ScenarioError(path, f"flexible.{k}", "unknown key; expected one of " + ", ".join(sorted(_SECTIONS["flexible"])))
    default = FlexibleSpec()
    per_link = {}
    for k in ("flexural_rigidity", "linear_density"):
        value = _scalar_or_vector(path, key(k), table.get(k, getattr(default, k)[0]), positive=True)
        per_link[k] = value if isinstance(value, tuple) else (value,)
        if len(per_link[k]) not in (1, 2):
            _fail(path, key(k), list(per_link[k]), "expected one value, or one per link (2)")
    spec = FlexibleSpec(
        model=as_choice(path, key("model"), table.get("model", default.model), FLEXIBLE_MODELS),
        modes=as_count(path, key("modes"), table.get("modes", default.modes), 1),
        segments=as_count(path, key("segments"), table.get("segments", default.segments), 2),
        damping_ratio=as_float(path, key("damping_ratio"), table.get("damping_ratio", default.damping_ratio),
                               nonnegative=True),
        **per_link,
    )
    if spec.model == "assumed-modes" and spec.segments < PIECES_PER_MODE * spec.modes:
        _fail(path, key("segments"), spec.segments, f"the chain under {spec.modes} modes needs at least "
              f"{PIECES_PER_MODE} pieces per mode: expected >= {PIECES_PER_MODE * spec.modes}")
    return spec


def load_spec(path: str | Path) -> ScenarioSpec:
    path = Path(path)
    return parse_scenario(read_toml(path), path)
