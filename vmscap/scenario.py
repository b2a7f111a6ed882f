"""A capture case: the scenario file's data, the engine built from its URDFs, and the entry points.

    >>> sc = Scenario.load("models/scenarios/thesis_sim1.toml")      # or panda_capture.toml: 3D
    >>> hit = sc.impact(capture="weld")
    >>> traj = sc.simulate(capture="weld", duration=10.0)

One type for the plane and space: what differs is the scenario's `kinematics` (`vmscap.kinematics`)
and the models its URDFs give; every entry point runs the same code.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .capture import PostCapture, captured_dynamics
from .config import ControlSpec, ScenarioSpec, check_control_lengths, load_spec
from .config.spec import CLI_LABELS, MAX_DURATION, MAX_SAMPLES
from .config.values import as_array, as_callable, as_count, as_file_name, as_float, as_times, fail, unit_quaternion
from .config.values import velocity as speeds
from .control import ControlLoop, Gains, hold
from .engine import VMS, Satellite, System
from .errors import LimitWarning, ScenarioError, VmscapError
from .impact import ImpactResult, impact
from .inertia import BodyInertia
from .kinematics import PLANE, SPACE, Kinematics
from .model import build_flexible_vms, build_satellite, build_vms, with_inertia
from .modes import link_beams, modes
from .paths import default_scenario, using_roots
from .reduced import ReducedVMS, system_for
from .simulate import integrate, sample, time_grid
from .trajectory import Trajectory, check_column_names

#: How far the satellite's given contact point may be from the end-effector at capture (m).
CONTACT_TOLERANCE = 1e-6
#: The satellite's mass (and a controller's guess of it) within this factor of the VMS's: beyond,
#: the impact's and the dynamics' sums lose every digit of the lighter body (a satellite of
#: 1e308 kg or 1e-308 kg gives NaN, not a capture).
MASS_RATIO = 1e18


def check_mass(path, key: str, mass: float, vms_mass: float) -> None:
    if not vms_mass / MASS_RATIO <= mass <= vms_mass * MASS_RATIO:
        raise ScenarioError(path, key, f"expected a mass within {MASS_RATIO:g} times the VMS's ({vms_mass:.6g} kg) "
                            "either way: beyond, the dynamics leave floating point", mass)
#: Satellite variants (masses, inertias) a scenario keeps built: a fit asks for the same ones
#: again and again.
VARIANTS = 64


class Run(NamedTuple):
    """An impact and the integration after it, before post-processing: the post-capture model's
    coordinates q, v (T, nq), (T, nv) at the times t; `loop` the controller (None: free motion)."""

    impact: ImpactResult
    model: PostCapture
    loop: ControlLoop | None
    t: np.ndarray
    q: np.ndarray
    v: np.ndarray


@dataclass(frozen=True, eq=False)
class Scenario:
    """A validated capture case. `vms` and `satellite` answer M, C, J questions with numpy arrays;
    `q0`, `v0` are the combined model's configuration and generalized velocity just before the
    impact (VMS first), `p0`, `pdot0`, `psi0`, `psidot0` their VMS and satellite parts."""

    spec: ScenarioSpec
    kinematics: Kinematics
    vms: VMS
    satellite: Satellite
    system: System
    q0: np.ndarray
    v0: np.ndarray
    #: the scenario file's satellite: the shape a guessed mass scales (the controller's model),
    #: whatever satellite `with_satellite` puts in the plant
    nominal: BodyInertia | None = None
    _variants: dict = field(default_factory=dict, repr=False, compare=False)

    # --- loading ---

    @classmethod
    def load(cls, path: str | Path | None = None) -> "Scenario":
        """Load a scenario file, planar or 3D (default: the thesis's Simulation 1 shipped with vmscap)."""
        return cls.from_spec(load_spec(default_scenario() if path is None else as_file_name(None, "path", path)))

    @classmethod
    def from_spec(cls, spec: ScenarioSpec) -> "Scenario":
        """The scenario of a spec; the meshes its URDFs name may also lie in the scenario's folder
        (as the README and the refusal's message say)."""
        with using_roots(() if spec.path is None else (Path(spec.path).resolve().parent,)):
            return cls._built(spec)

    @classmethod
    def _built(cls, spec: ScenarioSpec) -> "Scenario":
        kin = PLANE if spec.planar else SPACE
        path = spec.path
        vms = VMS(build_vms(spec.vms, kin, path), kin)
        satellite = Satellite(build_satellite(spec.satellite, kin, path), kin)
        _check_ee_frame(vms, spec)
        check_column_names(vms, kin, spec.vms.urdf or spec.vms.arm)
        check_mass(path, "satellite.mass", satellite.mass, vms.total_mass)
        if spec.control is not None and spec.control.guess_mass is not None:
            check_mass(path, "control.guess_mass", spec.control.guess_mass, vms.total_mass)
        if spec.flexible is not None:
            vms = flexible_vms(vms, satellite, spec.flexible, path)
        q_vms, v_vms = _vms_state(vms, spec)
        ee_pos, ee_rot = vms.frame_placement(vms.ee_frame, q_vms)
        ini = spec.initial
        if ini.satellite_position is None:
            q_sat = satellite.pose_at(ee_pos, ee_rot)  # eq. (4.20): the contact frame on the end-effector's
        else:
            q_sat = np.array(ini.satellite_position, float)
            gap = np.linalg.norm(satellite.frame_placement(satellite.contact_frame, q_sat)[0] - ee_pos)
            if gap > CONTACT_TOLERANCE:
                raise ScenarioError(path, "initial.satellite_position",
                                    f"the contact point is {gap:.3g} m from the end-effector; it must touch it",
                                    list(ini.satellite_position))
        v_sat = satellite.local_velocity(q_sat, np.array(ini.satellite_velocity, float))
        return cls(spec, kin, vms, satellite, system_for(vms, satellite), np.concatenate([q_vms, q_sat]),
                   np.concatenate([v_vms, v_sat]), satellite.inertia)

    # --- the state before the impact ---

    @property
    def p0(self) -> np.ndarray:
        """The VMS's configuration at the capture (in the plane p = (x_b, y_b, theta0, q1, q2))."""
        return self.q0[: self.vms.nq]

    @property
    def psi0(self) -> np.ndarray:
        """The satellite's configuration at the capture (in the plane psi = (x_O, y_O, theta_O))."""
        return self.q0[self.vms.nq:]

    @property
    def pdot0(self) -> np.ndarray:
        """The VMS's generalized velocity before the impact (a free-flyer's LOCAL one in space)."""
        return self.v0[: self.vms.nv]

    @property
    def psidot0(self) -> np.ndarray:
        """The satellite's generalized velocity before the impact (in the plane its twist)."""
        return self.v0[self.vms.nv:]

    @property
    def satellite_twist(self) -> np.ndarray:
        """The satellite's world-axis twist before the impact, as the scenario gives it."""
        return self.satellite.world_velocity(self.psi0, self.psidot0)

    @property
    def velocity_names(self) -> tuple[str, ...]:
        """The names of the VMS's velocity coordinates, in order."""
        return self.vms.velocity_names

    @property
    def satellite_velocity_names(self) -> tuple[str, ...]:
        """The names of the satellite twist's components (x_O_dot, ... in the plane)."""
        return self.kinematics.satellite_twist_names

    # --- variants ---

    def with_simulation(self, labels: dict | None = None, **changes) -> "Scenario":
        """The same case with simulation settings changed (capture, restitution, duration, ...)."""
        return replace(self, spec=self.spec.with_simulation(_labels(labels), **changes))

    def with_control(self, labels: dict | None = None, **changes) -> "Scenario":
        """The same case with control settings changed (actuated, kp, damping_ratio, guess_mass, ...)."""
        spec = self.spec.with_control(_labels(labels), **changes)
        if changes.get("guess_mass") is not None:
            key = {**CLI_LABELS, **(labels or {})}.get("guess_mass", "control.guess_mass")
            check_mass(self.spec.path, key, float(changes["guess_mass"]), self.vms.total_mass)
        return replace(self, spec=spec)

    def at_configuration(self, vms_position) -> "Scenario":
        """The same case captured in another VMS configuration (the satellite placed by eq. 4.20,
        its contact frame on the end-effector's)."""
        q_vms = self.vms_configuration("vms_position", vms_position)
        ee_pos, ee_rot = self.vms.frame_placement(self.vms.ee_frame, q_vms)
        q_sat = self.satellite.pose_at(ee_pos, ee_rot)
        twist = self.satellite_twist
        v_sat = self.satellite.local_velocity(q_sat, twist)
        initial = replace(self.spec.initial, satellite_position=None)
        if self.kinematics.planar:
            initial = replace(initial, vms_position=tuple(map(float, q_vms)))
        return replace(self, spec=replace(self.spec, initial=initial), q0=np.concatenate([q_vms, q_sat]),
                       v0=np.concatenate([self.pdot0, v_sat]), _variants={})

    def at_state(self, q, v, tolerance: float = CONTACT_TOLERANCE) -> "Scenario":
        """The same case at another instant: the combined model's configuration q and velocity v
        just before the impact (VMS first, Pinocchio's velocities), the satellite's contact frame
        within `tolerance` (m) of the end-effector (a planned capture's state, `vmscap.plan`)."""
        q = as_array(None, "q", q, self.q0.shape, " (the combined model's configuration, VMS first)")
        v = as_array(None, "v", v, self.v0.shape, " (the combined model's velocity, VMS first)")
        tolerance = as_float(None, "tolerance", tolerance, positive=True)
        q_vms, q_sat = q[: self.vms.nq], q[self.vms.nq:]
        gap = np.linalg.norm(self.satellite.frame_placement(self.satellite.contact_frame, q_sat)[0]
                             - self.vms.frame_placement(self.vms.ee_frame, q_vms)[0])
        if not gap <= tolerance:
            fail(None, "q", q.tolist(), f"the satellite's contact point is {gap:.3g} m from the end-effector; it "
                 "must touch it")
        initial = replace(self.spec.initial, satellite_position=None)
        if self.kinematics.planar:
            initial = replace(initial, vms_position=tuple(map(float, q_vms)))
        return replace(self, spec=replace(self.spec, initial=initial), q0=q, v0=v, _variants={})

    def plan_capture(self, objective: str | None = None, window=None, **options):
        """Choose when and in which configuration to grasp the satellite (`vmscap.plan.plan_capture`:
        objective, window (s), capture, restitution, measurements, noise, self_motion, soft,
        samples, simulate); what is not given comes from the scenario's [plan] table. A `CapturePlan`."""
        from .config import PlanSpec
        from .plan.planner import plan_capture

        spec = self.spec.plan or PlanSpec()
        for key in ("self_motion", "soft", "samples"):
            if options.get(key) is None:
                options[key] = getattr(spec, key)
        # an empty objective is an error, not the [plan] default (`--objective=`)
        return plan_capture(self, spec.objective if objective is None else objective,
                            spec.window if window is None else window, **options)

    def with_satellite(self, mass: float | None = None, velocity=None, inertia: BodyInertia | None = None
                       ) -> "Scenario":
        """The same case with another satellite: a mass (kg; the inertia tensor scales with it), or a
        whole inertia (`BodyInertia` in the satellite's body frame), and/or a pre-impact twist
        (world axes: (x_O-dot, y_O-dot, theta_O-dot) in the plane, (v, omega) in space)."""
        if inertia is not None:
            if not isinstance(inertia, BodyInertia):
                fail(None, "inertia", inertia, "expected a BodyInertia")
            inertia.check_physical()
            check_mass(self.spec.path, "inertia.mass", inertia.mass, self.vms.total_mass)
        if velocity is not None:
            names = self.kinematics.satellite_twist_names
            velocity = speeds(None, "velocity", velocity, len(names), f" ({', '.join(names)})")
        return self.trial_satellite(mass, velocity, inertia)

    def trial_satellite(self, mass: float | None = None, velocity=None, inertia: BodyInertia | None = None
                        ) -> "Scenario":
        """`with_satellite` for a fit's trial steps: the inertia need not be a rigid body's (a step
        may pass through inertias none has, `identify.parameters`) and the twist is only finite (a
        runaway trial may spin faster than a scenario may ask); the mass is checked as there."""
        sc = self
        if mass is not None and inertia is None and mass != self.satellite.mass:
            checked = self.spec.with_satellite_mass(mass).satellite.mass  # validates the mass
            check_mass(self.spec.path, "satellite.mass", float(mass), self.vms.total_mass)
            inertia = self.satellite.inertia.scaled_to(float(mass if checked is None else checked))
        if inertia is not None:
            if not isinstance(inertia, BodyInertia):
                fail(None, "inertia", inertia, "expected a BodyInertia")
            key = tuple(inertia.dynamic_parameters())
            built = self._variants.get(key)
            if built is None:
                satellite = Satellite(with_inertia(self.satellite.built, inertia), self.kinematics)
                built = (satellite, system_for(self.vms, satellite))
                if len(self._variants) > VARIANTS:
                    self._variants.clear()
                self._variants[key] = built
            # the cache holds models; the settings stay this scenario's, whatever copy asks
            spec = replace(self.spec, satellite=replace(self.spec.satellite, mass=inertia.mass))
            sc = replace(sc, spec=spec, satellite=built[0], system=built[1])
        if velocity is not None:
            velocity = as_array(None, "velocity", velocity, (self.kinematics.twist_size,))
            v_sat = self.satellite.local_velocity(self.psi0, velocity)
            sc = replace(sc, v0=np.concatenate([self.pdot0, v_sat]))
        return sc

    def guessed(self, mass: float) -> BodyInertia:
        """The controller's satellite for a guessed mass: the scenario's satellite shape (centre of
        mass, inertia per kg) at that mass."""
        mass = as_float(None, "mass", mass, positive=True)
        check_mass(self.spec.path, "guess_mass", mass, self.vms.total_mass)
        return (self.nominal or self.satellite.inertia).scaled_to(mass)

    # --- the entry points ---

    def check_joint_limits(self) -> None:
        """The arm's configuration at the capture within its URDF's position limits (`<limit lower
        upper>`): a `ScenarioError` naming the joint, its value and the limit. The impact is
        impulsive, so this is also the configuration the motion after it starts from."""
        found = self._variants.get("joint limits")
        if found is None:  # Pinocchio's lookups cost a millisecond; a fit checks at every run
            limits = self.vms.joint_limits()
            found = self._variants["joint limits"] = (limits, [self.vms.joint_index(n)[0] for n in limits.names])
        limits, index = found
        beyond = limits.outside(self.p0[index])
        if beyond is None:
            return
        j, side, bound = beyond
        key = "initial.vms_position" if self.kinematics.planar else "initial.arm_position"
        offset = 0 if self.kinematics.planar else self.vms.base_q.stop
        word = "below its lower" if side == "lower" else "above its upper"
        raise ScenarioError(self.spec.path, f"{key}[{index[j] - offset}]", f"joint {limits.names[j]!r} is {word} "
                            f"limit {bound:.6g} (the URDF's <limit {side}>)", float(self.p0[index[j]]))

    def impact(self, capture: str | None = None, restitution: float | None = None) -> ImpactResult:
        """The impact map of a capture model (default: the scenario's), eqs. (4.9)-(4.11) for pinv."""
        self.check_joint_limits()
        sim = self.spec.with_simulation(capture=capture, restitution=restitution).simulation
        return impact(self.system, self.q0, self.v0, sim.capture, sim.restitution)

    def captured(self, capture: str | None = None) -> PostCapture:
        """The post-capture dynamics of a capture model, built at the capture configuration (within
        the joints' limits: `check_joint_limits`)."""
        self.check_joint_limits()
        sim = self.spec.with_simulation(capture=capture).simulation
        return captured_dynamics(self.vms, self.satellite, self.p0, self.psi0, sim.capture)

    def actuated(self, control: ControlSpec) -> tuple[str, ...]:
        """The coordinates a [control] actuates (default: the arm's joints), checked."""
        path = self.spec.path
        if not isinstance(control, ControlSpec):
            fail(None, "control", control, "expected a ControlSpec")
        joints = tuple(n for n in self.vms.velocity_names if n in self.vms.joint_names)
        names = control.actuated if control.actuated is not None else self.vms.arm_joints
        unknown = [a for a in names if a not in joints]
        if unknown:
            raise ScenarioError(path, "control.actuated", f"{unknown[0]!r} is not a VMS joint; expected some of "
                                + ", ".join(joints), list(names))
        if set(names) == set(self.vms.velocity_names):
            free = ", ".join(self.vms.base_names[:2])
            raise ScenarioError(path, "control.actuated", "actuates every coordinate, but the base of a free-floating "
                                f"VMS must stay free: leave at least {free} unactuated", list(names))
        check_control_lengths(path, control, len(names))
        return tuple(names)

    def controller(self, plant: PostCapture, control: ControlSpec | None = None, desired=None) -> ControlLoop:
        """The computed-torque loop of a [control] spec (default: the scenario's) around `plant`.

        desired(t) -> (q_d, q_d-dot, q_d-ddot) on the actuated coordinates; default: hold the
        capture configuration (or control.desired_position) at rest, as the thesis does."""
        if not all(hasattr(plant, a) for a in ("capture", "actuated_inverse_dynamics", "initial_state")):
            fail(None, "plant", plant, "expected a post-capture model (Scenario.captured)")
        control = control or self.spec.control or ControlSpec()
        names = self.actuated(control)
        capture = control.model or plant.capture
        if control.guess_mass is None and capture == plant.capture:
            model = plant  # the exact model
        else:
            guess = self if control.guess_mass is None else self.with_satellite(inertia=self.guessed(control.guess_mass))
            model = captured_dynamics(guess.vms, guess.satellite, self.p0, self.psi0, capture)
        target = (np.array([self.p0[self.vms.joint_index(n)[0]] for n in names])
                  if control.desired_position is None else np.array(control.desired_position))
        gains = Gains.from_damping(control.kp, control.damping_ratio, len(names))
        if desired is not None:
            check_desired(desired, len(names))
        return ControlLoop(plant, model, names, gains, desired or hold(target), self.vms.joint_limits(names).effort,
                           control.limits)

    def run(self, times=None, capture: str | None = None, restitution: float | None = None,
            control: ControlSpec | bool | None = None, progress=None, desired=None, budget: int | None = None,
            **settings) -> Run:
        """Impact and post-capture integration without post-processing (`simulate` makes a
        Trajectory of it). times: default every output_step up to duration. budget: as `integrate`'s."""
        sim = self.spec.with_simulation(capture=capture, restitution=restitution, **settings).simulation
        if times is not None:
            times = as_times(None, "times", times, MAX_DURATION, MAX_SAMPLES + 1)
        if budget is not None:
            budget = as_count(None, "budget", budget, 1)
        if progress is not None:
            as_callable(None, "progress", progress, "progress(t) of the time reached")
        if control is not None and not isinstance(control, (bool, ControlSpec)):
            fail(None, "control", control, "expected None, True, False or a ControlSpec")
        if desired is not None and not control and not (control is None and self.spec.control):
            fail(None, "desired", desired, "is a controller's motion, but no controller runs (control=True)")
        if control is None:
            control = self.spec.control
        self.check_joint_limits()
        hit = impact(self.system, self.q0, self.v0, sim.capture, sim.restitution)
        dynamics = captured_dynamics(self.vms, self.satellite, self.p0, self.psi0, sim.capture)
        loop = self.controller(dynamics, None if control is True else control, desired) if control else None
        q0, v0 = dynamics.initial_state(hit)
        times = time_grid(sim.duration, sim.output_step) if times is None else times
        t, Q, V = integrate(dynamics, q0, v0, times, sim.rtol, sim.atol, torque=loop, progress=progress,
                            integrator=sim.integrator, budget=budget)
        return Run(hit, dynamics, loop, t, Q, V)

    def simulate(self, capture: str | None = None, duration: float | None = None,
                 restitution: float | None = None, control: ControlSpec | bool | None = None,
                 progress=None, desired=None, **settings) -> Trajectory:
        """Impact, then the post-capture motion over `duration` seconds.

        control: None runs the scenario's [control] if it has one (free motion otherwise); False
        runs free motion; True the scenario's [control] or the default (the arm held); a ControlSpec
        runs that controller. desired(t) -> (q_d, q_d-dot, q_d-ddot) makes it track a motion
        instead of holding the capture configuration. progress(t) hears the time reached.
        """
        hit, dynamics, loop, t, Q, V = self.run(capture=capture, duration=duration, restitution=restitution,
                                                control=control, progress=progress, desired=desired, **settings)
        if loop is None:
            return sample(dynamics, self.system, self.vms, t, Q, V, hit=hit, psi0=self.psi0, scenario=self.spec.path)
        desired_q = loop.law.desired_positions(t)
        traj = sample(dynamics, self.system, self.vms, t, Q, V, hit=hit, psi0=self.psi0, scenario=self.spec.path,
                      actuated=loop.actuated, torques=lambda: loop.control_many(t, Q, V), desired=desired_q,
                      limit_mode=loop.limits, torque_index=loop.torque_index)
        if loop.limits == "warn":
            text = traj.limit_warning()
            if text is not None:
                warnings.warn(text, LimitWarning, stacklevel=2)
        return traj

    def detumble(self, law: str = "qp", **options):
        """Stop the captured satellite within the hardware's limits (`vmscap.detumble.detumble`):
        a frozen `Detumble` with to_dict(), plot(), replay()."""
        from .detumble import detumble

        return detumble(self, law, **options)

    def generalized_jacobian(self, q_vms=None) -> np.ndarray:
        """Umetani-Yoshida's generalized Jacobian of the end-effector (twist rows x arm joints)."""
        return self.vms.generalized_jacobian_at(self.p0 if q_vms is None else self.vms_configuration("q_vms", q_vms))

    def vms_configuration(self, key: str, value) -> np.ndarray:
        """A VMS configuration given through the API, checked before Pinocchio sees it: one finite
        number per coordinate, and in space the base's quaternion of unit norm."""
        names = self.vms.coordinate_names
        what = f" (one per VMS coordinate: {', '.join(names)})" if len(names) <= 12 else " (one per VMS coordinate)"
        q = as_array(None, key, value, (self.vms.nq,), what)
        if not self.kinematics.planar:
            unit_quaternion(None, key, q[self.vms.base_q][3:7].tolist(), q[self.vms.base_q][3:7])
        return q


def _labels(labels) -> dict | None:
    """The names settings go by in messages (a command line's options): a dict of strings."""
    if labels is not None and (not isinstance(labels, dict) or not all(isinstance(v, str) for v in labels.values())):
        fail(None, "labels", labels, "expected a dict of setting -> the name its messages use")
    return labels


def check_desired(desired, k: int) -> None:
    """desired(t) -> (q_d, q_d-dot, q_d-ddot), each k finite numbers: asked once at t = 0, before
    the integration would fail on it deep inside the controller."""
    as_callable(None, "desired", desired, "desired(t) -> (q_d, q_d-dot, q_d-ddot)")
    try:
        values = desired(0.0)
        parts = list(values)
    except VmscapError:
        raise
    except Exception as exc:  # the user's function: whatever it raises is their argument's fault
        fail(None, "desired", desired, f"desired(0.0) failed: {type(exc).__name__}: {exc}")
    if len(parts) != 3:
        fail(None, "desired(0.0)", values, "expected three vectors (q_d, q_d-dot, q_d-ddot)")
    for name, part in zip(("q_d", "q_d-dot", "q_d-ddot"), parts):
        as_array(None, f"desired(0.0) {name}", part, (k,), " (one per actuated coordinate)")


def _check_ee_frame(vms: VMS, spec: ScenarioSpec) -> None:
    """The end-effector is a frame of the arm beyond its first joint: a frame on the base (or the
    world) would make a capture that the arm's joints cannot feel."""
    model = vms.pinocchio_model
    frame = model.frames[vms.ee_frame]
    first_arm_joint = next((j for j in range(1, model.njoints) if model.joints[j].idx_v >= vms.base_v.stop), None)
    if first_arm_joint is None or frame.parentJoint < first_arm_joint:
        where = "the world" if frame.parentJoint == 0 else f"joint {model.names[frame.parentJoint]!r} of the base"
        raise ScenarioError(spec.path, "vms.ee_frame", f"is attached to {where}; expected a frame of the arm, beyond "
                            "its first joint", spec.vms.ee_frame)


def _vms_state(vms: VMS, spec: ScenarioSpec) -> tuple[np.ndarray, np.ndarray]:
    """q and v of the VMS before the impact, from either schema."""
    ini, path = spec.initial, spec.path
    if spec.planar:
        rigid = tuple(n for n in vms.coordinate_names if n not in vms.built.elastic)
        q = _vector(path, "initial.vms_position", ini.vms_position, vms.coordinate_names, rigid)
        v = (np.zeros(vms.nv) if ini.vms_velocity is None
             else _vector(path, "initial.vms_velocity", ini.vms_velocity, vms.coordinate_names, rigid))
        return q, v
    n_arm = vms.nv - vms.base_v.stop
    q = vms.reference_configuration()
    q[vms.base_q] = ini.base_pose
    for key, value in (("initial.arm_position", ini.arm_position), ("initial.arm_velocity", ini.arm_velocity)):
        if value is not None and len(value) != n_arm:
            raise ScenarioError(path, key, f"expected {n_arm} numbers (one per arm joint: "
                                f"{', '.join(vms.velocity_names[vms.base_v.stop:])}), got {len(value)}", list(value))
    if ini.arm_position is not None:
        q[vms.base_q.stop:] = ini.arm_position
    w = np.zeros(vms.nv)
    w[vms.base_v] = ini.base_twist
    if ini.arm_velocity is not None:
        w[vms.base_v.stop:] = ini.arm_velocity
    return q, vms.local_velocity(q, w)


def _vector(path, key, values, names, rigid_names) -> np.ndarray:
    """One number per VMS coordinate; with flexible links the rigid ones alone will do (the
    elastic coordinates then start at 0)."""
    if len(values) == len(names):
        return np.array(values, float)
    if len(values) == len(rigid_names) and len(rigid_names) < len(names):
        out = np.zeros(len(names))
        out[[names.index(n) for n in rigid_names]] = values
        return out
    expected = f"{len(names)}" if len(rigid_names) == len(names) else f"{len(rigid_names)} or {len(names)}"
    raise ScenarioError(path, key, f"expected {expected} numbers (one per VMS coordinate: {', '.join(names)}), "
                        f"got {len(values)}", list(values))


def flexible_vms(rigid: VMS, satellite: Satellite, flexible, path) -> VMS:
    """The VMS with the [flexible] table's links: their modes from the captured arm's boundary data;
    assumed modes in the reduced coordinates of their chain (`vmscap.reduced`)."""
    check_density(rigid, flexible, path)
    mode_sets = None
    if flexible.model in ("assumed-modes", "tip-lumped"):
        mode_sets = [modes(beam, flexible.modes) for beam in link_beams(rigid, satellite, flexible)]
    built = build_flexible_vms(rigid.built, flexible, mode_sets, path)
    return VMS(built, rigid.kinematics) if built.reduction is None else ReducedVMS(built, rigid.kinematics)


#: How far rho l may differ from the URDF link's mass (relative): Table 4.4's 53.67 kg/m over
#: 5.59 m is 300.02 kg for the URDF's 300 kg (7e-5).
DENSITY_TOLERANCE = 1e-3


def check_density(rigid: VMS, flexible, path) -> None:
    """The [flexible] linear density and the URDF say the same thing twice: rho l is the link's
    mass. They must agree, or the mode shapes come from one beam and the masses from another."""
    links = rigid.arm_links()
    if len(links) != 2:
        return  # the flexible model refuses this arm itself, by name (`modes.link_beams`)
    for i, (length, mass, _) in enumerate(links):
        rho = flexible.per_link("linear_density", i)
        if abs(rho * length - mass) > DENSITY_TOLERANCE * mass:
            key = "flexible.linear_density" if len(flexible.linear_density) == 1 else f"flexible.linear_density[{i}]"
            raise ScenarioError(path, key, f"rho l = {rho * length:.6g} kg, but the URDF's link {i + 1} has "
                                f"{mass:.6g} kg over {length:.6g} m: expected rho = m / l = {mass / length:.6g} kg/m "
                                f"(within {DENSITY_TOLERANCE:.1%})", rho)
