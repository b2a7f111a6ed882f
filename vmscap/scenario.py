"""A capture case: the scenario file's data, the engine built from its URDFs, and the entry points.

    >>> sc = Scenario.load("models/scenarios/thesis_sim1.toml")
    >>> hit = sc.impact(capture="weld")
    >>> traj = sc.simulate(capture="weld", duration=10.0)
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from .capture import captured_dynamics
from .config import ControlSpec, ScenarioSpec, parse_scenario as parse_spec
from .control import ControlLoop, Gains, hold
from .engine import PlanarVMS, Satellite, System
from .errors import ScenarioError
from .impact import ImpactResult, impact
from .models import build_satellite, build_vms, default_scenario, with_mass
from .reduced import system_for
from .simulate import integrate, sample, time_grid
from .trajectory import Trajectory

#: How far the satellite's given contact point may be from the end-effector at capture (m).
CONTACT_TOLERANCE = 1e-6


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated capture case. `vms` and `satellite` answer M, C, J questions with numpy arrays;
    `p0`, `pdot0`, `psi0`, `psidot0` are the states just before the impact."""

    spec: ScenarioSpec
    vms: PlanarVMS
    satellite: Satellite
    system: System
    p0: np.ndarray
    pdot0: np.ndarray
    psi0: np.ndarray
    psidot0: np.ndarray
    _variants: dict = field(default_factory=dict, repr=False, compare=False)

    @classmethod
    def load(cls, path: str | Path | None = None):
        """Load a scenario file (default: the thesis's Simulation 1 shipped with vmscap). A 3D
        scenario (a [base] table, an `arm`) gives a `vmscap.space.Scenario3D`."""
        from .config import read_toml
        from .space.config import is_3d, parse_3d

        path = Path(default_scenario() if path is None else path)
        data = read_toml(path)
        if is_3d(data):
            from .space.scenario import Scenario3D

            return Scenario3D.from_spec(parse_3d(data, path))
        return cls.from_spec(parse_spec(data, path))

    @classmethod
    def from_spec(cls, spec: ScenarioSpec) -> "Scenario":
        vms = PlanarVMS(build_vms(spec.vms.urdf, spec.vms.ee_frame, spec.path))
        sat_spec = spec.satellite
        satellite = Satellite(build_satellite(sat_spec.urdf, sat_spec.mass, sat_spec.radius, sat_spec.contact_angle,
                                              spec.path))
        rigid_names = vms.coordinate_names
        if spec.flexible is not None:
            vms = flexible_vms(vms, satellite, spec.flexible, spec.path)
        ini, path = spec.initial, spec.path
        p0 = _vector(path, "initial.vms_position", ini.vms_position, vms, rigid_names)
        pdot0 = (np.zeros(vms.nv) if ini.vms_velocity is None
                 else _vector(path, "initial.vms_velocity", ini.vms_velocity, vms, rigid_names))
        psidot0 = np.array(ini.satellite_velocity, float)
        ee_pos, ee_rot = vms.frame_placement(vms.ee_frame, p0)
        if ini.satellite_position is None:
            psi0 = satellite.pose_at(ee_pos, ee_rot)  # eq. (4.20): contact point on the end-effector
        else:
            psi0 = np.array(ini.satellite_position, float)
            gap = np.linalg.norm(satellite.frame_placement(satellite.contact_frame, psi0)[0] - ee_pos)
            if gap > CONTACT_TOLERANCE:
                raise ScenarioError(path, "initial.satellite_position",
                                    f"the contact point is {gap:.3g} m from the end-effector; it must touch it",
                                    list(ini.satellite_position))
        return cls(spec, vms, satellite, system_for(vms, satellite), p0, pdot0, psi0, psidot0)

    SATELLITE_VELOCITY = ("x_O", "y_O", "theta_O")

    @property
    def velocity_names(self) -> tuple[str, ...]:
        return self.vms.coordinate_names

    def with_simulation(self, **changes) -> "Scenario":
        """The same case with simulation settings changed (capture, restitution, duration, ...)."""
        return self._replace_spec(self.spec.with_simulation(**changes))

    def impact(self, capture: str | None = None, restitution: float | None = None) -> ImpactResult:
        """The impact map of a capture model (default: the scenario's), eqs. (4.9)-(4.11) for pinv."""
        sim = self.spec.with_simulation(capture=capture, restitution=restitution).simulation
        return impact(self.system, self.p0, self.pdot0, self.psi0, self.psidot0, sim.capture, sim.restitution)

    def captured(self, capture: str | None = None):
        """The post-capture dynamics of a capture model, built at the capture configuration."""
        sim = self.spec.with_simulation(capture=capture).simulation
        return captured_dynamics(self.vms, self.satellite, self.p0, self.psi0, sim.capture)

    def with_control(self, **changes) -> "Scenario":
        """The same case with control settings changed (actuated, kp, damping_ratio, guess_mass, ...)."""
        return self._replace_spec(self.spec.with_control(**changes))

    def _replace_spec(self, spec: ScenarioSpec) -> "Scenario":
        return Scenario(spec, self.vms, self.satellite, self.system, self.p0, self.pdot0, self.psi0, self.psidot0,
                        self._variants)

    def controller(self, plant, control: ControlSpec | None = None, desired=None) -> ControlLoop:
        """The computed-torque loop of a [control] spec (default: the scenario's) around `plant`.

        desired(t) -> (q_d, q_d-dot, q_d-ddot) on the actuated coordinates; default: hold the
        capture configuration (or control.desired_position) at rest, as the thesis does."""
        control = control or self.spec.control
        path = self.spec.path
        vms_names = self.vms.coordinate_names
        unknown = [a for a in control.actuated if a not in vms_names]
        if unknown:
            raise ScenarioError(path, "control.actuated", f"{unknown[0]!r} is not a VMS coordinate; expected some of "
                                + ", ".join(vms_names), list(control.actuated))
        if set(control.actuated) == set(vms_names):
            raise ScenarioError(path, "control.actuated", "actuates every coordinate, but the base of a free-floating "
                                "VMS must stay free: leave at least x_b, y_b unactuated", list(control.actuated))
        k = len(control.actuated)
        for key in ("kp", "damping_ratio", "desired_position"):
            value = getattr(control, key)
            if isinstance(value, tuple) and len(value) != k:
                raise ScenarioError(path, f"control.{key}", f"expected one value per actuated coordinate ({k})", list(value))
        capture = control.model or plant.capture
        if control.guess_mass is None and capture == plant.capture:
            model = plant  # the exact model
        else:
            guess = self.with_satellite(mass=control.guess_mass)
            model = captured_dynamics(guess.vms, guess.satellite, self.p0, self.psi0, capture)
        index = [vms_names.index(a) for a in control.actuated]
        target = self.p0[index] if control.desired_position is None else np.array(control.desired_position)
        gains = Gains.from_damping(control.kp, control.damping_ratio, k)
        return ControlLoop(plant, model, control.actuated, gains, desired or hold(target))

    def at_configuration(self, vms_position) -> "Scenario":
        """The same case captured in another VMS configuration (the satellite placed by eq. 4.20)."""
        initial = replace(self.spec.initial, vms_position=tuple(map(float, vms_position)), satellite_position=None)
        return Scenario.from_spec(replace(self.spec, initial=initial))

    def with_satellite(self, mass: float | None = None, velocity=None) -> "Scenario":
        """The same case with another satellite mass (kg) and/or pre-impact velocity (x_O-dot, y_O-dot, theta_O-dot)."""
        sc = self
        if mass is not None and mass != self.satellite.mass:
            spec = self.spec.with_satellite_mass(mass)  # validates the mass
            built = self._variants.get(mass)
            if built is None:  # cached: a fit asks for the same masses again and again
                satellite = Satellite(with_mass(self.satellite.built, spec.satellite.mass))
                built = (satellite, system_for(self.vms, satellite))
                if len(self._variants) > 64:
                    self._variants.clear()
                self._variants[mass] = built
            # the cache holds the models of a mass; the settings are this scenario's, whatever
            # with_simulation / with_control copy asks
            sc = Scenario(spec, self.vms, *built, self.p0, self.pdot0, self.psi0, self.psidot0, self._variants)
        if velocity is not None:
            velocity = np.asarray(velocity, float)
            if velocity.shape != (3,) or not np.all(np.isfinite(velocity)):
                raise ValueError(f"satellite velocity must be 3 finite numbers, got {velocity!r}")
            sc = replace(sc, psidot0=velocity.copy())
        return sc

    def run(self, times=None, capture: str | None = None, restitution: float | None = None,
            control: ControlSpec | bool | None = None, progress=None, desired=None, **settings):
        """Impact and post-capture integration without post-processing: (hit, dynamics, loop, t, Q, V).

        Q, V are the post-capture model's coordinates and rates at `times` (default: every
        output_step up to duration). `simulate` turns them into a Trajectory.
        """
        sim = self.spec.with_simulation(capture=capture, restitution=restitution, **settings).simulation
        if control is None:
            control = self.spec.control
        hit = impact(self.system, self.p0, self.pdot0, self.psi0, self.psidot0, sim.capture, sim.restitution)
        dynamics = captured_dynamics(self.vms, self.satellite, self.p0, self.psi0, sim.capture)
        loop = self.controller(dynamics, control, desired) if control else None
        q0, v0 = dynamics.initial_state(hit)
        times = time_grid(sim.duration, sim.output_step) if times is None else times
        t, Q, V = integrate(dynamics, q0, v0, times, sim.rtol, sim.atol, torque=loop, progress=progress,
                            integrator=sim.integrator)
        return hit, dynamics, loop, t, Q, V

    def simulate(self, capture: str | None = None, duration: float | None = None,
                 restitution: float | None = None, control: ControlSpec | bool | None = None,
                 progress=None, desired=None, **settings) -> Trajectory:
        """Impact, then the post-capture motion over `duration` seconds.

        control: None runs the scenario's [control] if it has one (free motion otherwise); False
        runs free motion; a ControlSpec runs that controller. desired(t) -> (q_d, q_d-dot,
        q_d-ddot) makes it track a motion instead of holding the capture configuration.
        progress(t) hears the time reached.
        """
        hit, dynamics, loop, t, Q, V = self.run(capture=capture, duration=duration, restitution=restitution,
                                                control=control, progress=progress, desired=desired,
                                                **settings)
        if loop is None:
            return sample(dynamics, self.system, t, Q, V, hit=hit, psi0=self.psi0, scenario=self.spec.path)
        torque = np.array([loop.control(ti, q, v) for ti, q, v in zip(t, Q, V)])
        desired = np.array([loop.law.desired(ti)[0] for ti in t])
        return sample(dynamics, self.system, t, Q, V, hit=hit, psi0=self.psi0, actuated=loop.actuated,
                      torque=torque, desired=desired, scenario=self.spec.path)


def _vector(path, key, values, vms: PlanarVMS, rigid_names) -> np.ndarray:
    """One number per VMS coordinate; with flexible links the rigid ones alone will do (the
    elastic coordinates then start at 0)."""
    names = vms.coordinate_names
    if len(values) == len(names):
        return np.array(values, float)
    if len(values) == len(rigid_names) and len(rigid_names) < len(names):
        out = np.zeros(len(names))
        out[[names.index(n) for n in rigid_names]] = values
        return out
    expected = f"{len(names)}" if len(rigid_names) == len(names) else f"{len(rigid_names)} or {len(names)}"
    raise ScenarioError(path, key, f"expected {expected} numbers (one per VMS coordinate), got {len(values)}", list(values))


def flexible_vms(rigid: PlanarVMS, satellite: Satellite, flexible, path) -> PlanarVMS:
    """The VMS with the [flexible] table's links: their modes from the captured arm's boundary data;
    assumed modes in the reduced coordinates of their chain (`vmscap.reduced`)."""
    from .models import build_flexible_vms
    from .modes import link_beams, modes
    from .reduced import ReducedVMS

    mode_sets = None
    if flexible.model in ("assumed-modes", "tip-lumped"):
        mode_sets = [modes(beam, flexible.modes) for beam in link_beams(rigid, satellite, flexible)]
    built = build_flexible_vms(rigid.built, flexible, mode_sets, path)
    return PlanarVMS(built) if built.reduction is None else ReducedVMS(built)
