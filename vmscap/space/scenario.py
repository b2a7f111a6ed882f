"""A 3D capture case: the spacecraft with its arm, the satellite at the grapple, the impact.

    >>> sc = Scenario3D.load("models/scenarios/panda_capture.toml")
    >>> hit = sc.impact()                      # weld: 6 constraints; hinge: 3 (a ball contact)
    >>> Jg = sc.generalized_jacobian()         # Umetani-Yoshida: end-effector twist from joint rates

States: q = (base x, y, z, qx, qy, qz, qw, arm joints), v = (base LOCAL linear, angular velocity,
arm joint rates) -- Pinocchio's free-flyer conventions; the satellite likewise, 7 + 6 numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..engine import Multibody
from ..impact import ImpactResult, BeforeAfter
from .config import Spec3D, load_3d
from .models import Satellite3D, Vms3D, build_satellite3d, build_vms3d, combined3d

#: Rows of the relative twist (v, omega), world-aligned at the grapple point, each capture constrains.
ROWS = {"weld": (0, 1, 2, 3, 4, 5), "hinge": (0, 1, 2)}


def local_velocity(pose: np.ndarray, twist_world: np.ndarray) -> np.ndarray:
    """A free-flyer's LOCAL velocity from its frame origin's twist (v, omega) in world axes."""
    R = pin.XYZQUATToSE3(pose).rotation
    return np.concatenate([R.T @ twist_world[:3], R.T @ twist_world[3:]])


class System3D(Multibody):
    """VMS and satellite side by side: the constraint Jacobians, energies and momenta of the impact."""

    def __init__(self, vms: Vms3D, sat: Satellite3D):
        model, visual, ee, grapple = combined3d(vms, sat)
        super().__init__(model)
        self.visual, self.ee_frame, self.grapple_frame = visual, ee, grapple
        self.nq_vms, self.nv_vms = vms.model.nq, vms.model.nv

    def constraint_jacobian(self, q, rows) -> np.ndarray:
        """Relative twist of end-effector and grapple frames (coincident at capture), world axes."""
        return self.frame_jacobian(self.ee_frame, q, rows) - self.frame_jacobian(self.grapple_frame, q, rows)


@dataclass(frozen=True, eq=False)
class Scenario3D:
    spec: Spec3D
    vms: Multibody
    vms_model: Vms3D
    satellite: Satellite3D
    system: System3D
    q0: np.ndarray  # (q_vms, q_sat) at capture
    v0: np.ndarray  # (v_vms, v_sat) just before the impact

    #: what the command line prints beside the velocities (LOCAL: body axes)
    SATELLITE_VELOCITY = ("v_x", "v_y", "v_z", "omega_x", "omega_y", "omega_z")

    @property
    def velocity_names(self) -> tuple[str, ...]:
        return (*(f"spacecraft {n}" for n in self.SATELLITE_VELOCITY), *self.vms_model.arm_joints)

    @classmethod
    def load(cls, path: str | Path) -> "Scenario3D":
        return cls.from_spec(load_3d(path))

    @classmethod
    def from_spec(cls, spec: Spec3D) -> "Scenario3D":
        from ..errors import ScenarioError

        vms_model, sat = build_vms3d(spec), build_satellite3d(spec)
        vms = Multibody(vms_model.model)
        n_arm = vms_model.model.nv - 6
        arm = vms_model.arm_reference if spec.arm_position is None else np.array(spec.arm_position)
        if len(arm) != n_arm:
            raise ScenarioError(spec.path, "initial.arm_position", f"expected {n_arm} joint angles", list(arm))
        arm_rate = np.zeros(n_arm) if spec.arm_velocity is None else np.array(spec.arm_velocity)
        if len(arm_rate) != n_arm:
            raise ScenarioError(spec.path, "initial.arm_velocity", f"expected {n_arm} joint rates", list(arm_rate))
        q_vms = np.concatenate([spec.base_pose, arm])
        v_vms = np.concatenate([local_velocity(np.array(spec.base_pose), np.array(spec.base_twist)), arm_rate])
        # the satellite placed so that its grapple frame is the end-effector frame
        pos, rot = vms.frame_placement(vms_model.ee_frame, q_vms)
        oMsat = pin.SE3(rot, pos) * sat.model.frames[sat.grapple_frame].placement.inverse()
        q_sat = pin.SE3ToXYZQUAT(oMsat)
        v_sat = local_velocity(q_sat, np.array(spec.satellite_twist))
        system = System3D(vms_model, sat)
        return cls(spec, vms, vms_model, sat, system, np.concatenate([q_vms, q_sat]), np.concatenate([v_vms, v_sat]))

    def with_satellite(self, inertia: pin.Inertia | None = None, twist=None) -> "Scenario3D":
        """The same case with another satellite inertia (mass, centre of mass, tensor: a
        pin.Inertia in its body frame) and/or pre-impact twist (world axes), models reused."""
        from dataclasses import replace

        sc = self
        if inertia is not None:
            model = self.satellite.model.copy()
            model.inertias[1] = inertia
            sat = replace(self.satellite, model=model, mass=float(inertia.mass))
            sc = replace(sc, satellite=sat, system=System3D(self.vms_model, sat))
        if twist is not None:
            nq, nv = self.system.nq_vms, self.system.nv_vms
            v_sat = local_velocity(self.q0[nq:], np.asarray(twist, float))
            sc = replace(sc, v0=np.concatenate([self.v0[:nv], v_sat]))
        return sc

    @property
    def satellite_twist(self) -> np.ndarray:
        """The satellite's pre-impact twist (v, omega) in world axes."""
        R = pin.XYZQUATToSE3(self.q0[self.system.nq_vms:]).rotation
        v = self.v0[self.system.nv_vms:]
        return np.concatenate([R @ v[:3], R @ v[3:]])

    def impact(self, capture: str | None = None, restitution: float | None = None) -> ImpactResult:
        """The capture as an impulsive constraint, by Pinocchio's impulse dynamics: momentum kept,
        energy lost unless the restitution is 1."""
        capture = capture or self.spec.capture
        restitution = self.spec.restitution if restitution is None else restitution
        if capture not in ROWS:
            raise ValueError(f"a 3D capture is weld or hinge, not {capture!r}")
        system, q, v = self.system, self.q0, self.v0
        J = system.constraint_jacobian(q, ROWS[capture])
        v_after, impulse = system.impulse_dynamics(q, v, J, restitution)
        nq, nv = system.nq_vms, system.nv_vms
        momenta = [system.momentum(q, x) for x in (v, v_after)]
        return ImpactResult(
            capture=capture, restitution=float(restitution),
            vms_position=q[:nq].copy(), satellite_position=q[nq:].copy(),
            vms_velocity_before=v[:nv].copy(), satellite_velocity_before=v[nv:].copy(),
            vms_velocity=v_after[:nv], satellite_velocity=v_after[nv:], impulse=impulse,
            kinetic_energy=BeforeAfter(system.kinetic_energy(q, v), system.kinetic_energy(q, v_after)),
            linear_momentum=BeforeAfter(momenta[0][0], momenta[1][0]),
            angular_momentum=BeforeAfter(momenta[0][1], momenta[1][1]),
        )

    def generalized_jacobian(self, q_vms=None) -> np.ndarray:
        """Umetani-Yoshida's generalized Jacobian of the end-effector (6 x n_arm, world axes)."""
        q = self.q0[: self.system.nq_vms] if q_vms is None else q_vms
        return self.vms.generalized_jacobian(q, self.vms_model.ee_frame, slice(0, 6))
