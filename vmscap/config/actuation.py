"""The base's actuators, `[base] actuation = "none" | "wheels" | "thrusters"`, plane and space alike.

- none: the base floats free; no joint torque changes the stack's angular momentum.
- wheels: reaction wheels on the base's axes (one, about z, in the plane; three, about the base's
  x, y, z, in space): `wheel_torque` (N m, per wheel), `wheel_capacity` (the most angular momentum a
  wheel holds, N m s), `wheel_inertia` (the rotor's axial inertia, kg m^2). The wheels' momentum is
  a state of the stack; body + wheels conserve angular momentum.
- thrusters: a force and a moment on the base, `thruster_force` (N, per base axis: x, y in the
  plane, x, y, z in space) and `thruster_torque` (N m: about z, or per base axis): an external
  impulse, reported as propellant-equivalent delta-v; `thruster_arm` (m) the lever of the couples
  that make the moment (each N m s of moment costs 1/arm N s of thrust).

Each limit is one number (every axis) or one per axis; every limit > 0 and finite.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ScenarioError
from .values import as_choice, as_float, fail, scalar_or_vector

ACTUATIONS = ("none", "wheels", "thrusters")
ACTUATION_KEYS = ("actuation", "wheel_torque", "wheel_capacity", "wheel_inertia", "thruster_force",
                  "thruster_torque", "thruster_arm")
#: What each kind needs, besides `actuation`.
REQUIRED = {"none": (), "wheels": ("wheel_torque", "wheel_capacity"), "thrusters": ("thruster_force", "thruster_torque")}
DEFAULT_WHEEL_INERTIA = 0.05  # kg m^2: a small spacecraft's wheel rotor
DEFAULT_THRUSTER_ARM = 1.0  # m
#: Physical ranges: a rotor's axial inertia from a CubeSat wheel's ~1e-5 kg m^2 to a station gyro's
#: ~10 (1e-300 left the stack's dynamics at t = 0, 1e300 overflowed its momentum); a couple's lever
#: from a millimetre to a kilometre (1e-300 made the propellant's measure overflow).
BOUNDS = {"wheel_inertia": (1e-6, 1e3), "thruster_arm": (1e-3, 1e3)}


def axes(planar: bool) -> dict[str, int]:
    """How many numbers a per-axis limit holds."""
    return ({"wheel_torque": 1, "wheel_capacity": 1, "thruster_force": 2, "thruster_torque": 1} if planar
            else {"wheel_torque": 3, "wheel_capacity": 3, "thruster_force": 3, "thruster_torque": 3})


@dataclass(frozen=True)
class ActuationSpec:
    """The base's actuators and their limits, per axis (tuples of the plane's or space's length)."""

    kind: str = "none"
    wheel_torque: tuple[float, ...] | None = None
    wheel_capacity: tuple[float, ...] | None = None
    wheel_inertia: float = DEFAULT_WHEEL_INERTIA
    thruster_force: tuple[float, ...] | None = None
    thruster_torque: tuple[float, ...] | None = None
    thruster_arm: float = DEFAULT_THRUSTER_ARM

    def to_dict(self) -> dict:
        out: dict = {"kind": self.kind}
        if self.kind == "wheels":
            out.update(wheel_torque=list(self.wheel_torque or ()), wheel_capacity=list(self.wheel_capacity or ()),
                       wheel_inertia=self.wheel_inertia)
        elif self.kind == "thrusters":
            out.update(thruster_force=list(self.thruster_force or ()), thruster_torque=list(self.thruster_torque or ()),
                       thruster_arm=self.thruster_arm)
        return out


def parse_actuation(table: dict, path, planar: bool, labels: dict | None = None) -> ActuationSpec:
    """Validate the actuation keys of a [base] table (or command-line overrides named by `labels`)."""
    labels = labels or {}
    key = lambda k: labels.get(k, f"base.{k}")  # noqa: E731
    kind = as_choice(path, key("actuation"), table.get("actuation", "none"), ACTUATIONS)
    for k in REQUIRED[kind]:
        if k not in table:
            raise ScenarioError(path, f"base.{k}", f"missing: actuation = {kind!r} needs "
                                + " and ".join(f"base.{r}" for r in REQUIRED[kind]))
    lengths = axes(planar)
    values: dict = {}
    for k, n in lengths.items():
        if k not in table:
            continue
        value = scalar_or_vector(path, key(k), table[k], positive=True)
        value = (value,) * n if isinstance(value, float) else value
        if len(value) != n:
            fail(path, key(k), list(value), f"expected one number or {n} (one per axis"
                 f"{': x, y' if n == 2 else ': x, y, z' if n == 3 else ''})")
        values[k] = value
    for k, default in (("wheel_inertia", DEFAULT_WHEEL_INERTIA), ("thruster_arm", DEFAULT_THRUSTER_ARM)):
        low, high = BOUNDS[k]
        values[k] = as_float(path, key(k), table.get(k, default), low=low, high=high)
    return ActuationSpec(kind=kind, **values)
