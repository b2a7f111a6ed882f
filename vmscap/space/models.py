"""3D models: a free-flying spacecraft base carrying a real arm, and a tumbling satellite.

The base is a free-flyer joint carrying a uniform box (mass and inertia from the scenario). The
arm is loaded through `example_robot_data` (or from a URDF), its gripper fingers locked with
`pin.buildReducedModel`, and mounted on the base with `pin.appendModel`. The satellite is a URDF on
a free-flyer joint. Like `vmscap.models`, this module holds Pinocchio objects; nothing here solves.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ScenarioError, UserError
from ..models import _native_stderr_silenced, _zero_gravity, load_urdf
from .config import ROBOT_PREFIX, Spec3D


@dataclass(frozen=True)
class Vms3D:
    model: pin.Model
    visual: pin.GeometryModel
    ee_frame: int
    arm_reference: np.ndarray  # the arm's reference joint angles (after locking)
    arm_joints: tuple[str, ...]


@dataclass(frozen=True)
class Satellite3D:
    model: pin.Model
    visual: pin.GeometryModel
    grapple_frame: int
    mass: float


def se3(pose) -> pin.SE3:
    """x, y, z, qx, qy, qz, qw -> SE3."""
    return pin.XYZQUATToSE3(np.asarray(pose, float))


def _arm(spec: Spec3D) -> tuple[pin.Model, pin.GeometryModel, np.ndarray]:
    if spec.arm.startswith(ROBOT_PREFIX):
        name = spec.arm[len(ROBOT_PREFIX):]
        import example_robot_data

        try:
            with _native_stderr_silenced():
                robot = example_robot_data.load(name)
        except (ValueError, KeyError, ImportError, OSError, RuntimeError):
            known = "panda, ur5, ur10, iiwa, kinova (see example_robot_data.robots_loader)"
            raise ScenarioError(spec.path, "vms.arm", f"no such robot in example-robot-data; e.g. {known}",
                                spec.arm) from None
        model, visual = robot.model, robot.visual_model
        from ..paths import robot_data_roots
        from ..urdfcheck import check_geometry

        check_geometry(visual, robot_data_roots(), spec.arm)  # the meshes a replay embeds
        q_ref = np.array(getattr(robot, "q0", pin.neutral(model)), float)
    else:
        model, visual = load_urdf(Path(spec.arm), "arm", spec.path)
        q_ref = pin.neutral(model)
    if model.nq != model.nv:
        raise ScenarioError(spec.path, "vms.arm", "the arm has a joint whose configuration is not its velocity "
                            "(a continuous joint); vmscap needs revolute or prismatic joints", spec.arm)
    names = [model.names[i] for i in range(1, model.njoints)]
    lock = spec.lock if spec.lock is not None else tuple(n for n in names if "finger" in n)
    unknown = [n for n in lock if n not in names]
    if unknown:
        raise ScenarioError(spec.path, "vms.lock", f"no joint {unknown[0]!r} in the arm; its joints: {', '.join(names)}",
                            list(lock))
    if lock:
        ids = [model.getJointId(n) for n in lock]
        model, visual = pin.buildReducedModel(model, visual, ids, q_ref)
        kept = [i for i, n in enumerate(names) if n not in lock]
        q_ref = q_ref[kept]
    return model, visual, q_ref


def _base(spec: Spec3D) -> tuple[pin.Model, pin.GeometryModel]:
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "spacecraft")
    model.appendBodyToJoint(joint, pin.Inertia(spec.base_mass, np.zeros(3), spec.base_inertia), pin.SE3.Identity())
    model.addFrame(pin.Frame("spacecraft", joint, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    visual = pin.GeometryModel()
    try:
        import coal as fcl
    except ImportError:  # Pinocchio before 3.4 names it hppfcl
        import hppfcl as fcl

    box = pin.GeometryObject("spacecraft_box", joint, pin.SE3.Identity(), fcl.Box(*spec.base_size))
    box.meshColor = np.array([0.7, 0.7, 0.75, 1.0])
    visual.addGeometryObject(box)
    return model, visual


def build_vms3d(spec: Spec3D) -> Vms3D:
    """The base with the arm mounted at `mount` in `mount_frame`."""
    base, base_visual = _base(spec)
    arm, arm_visual, q_ref = _arm(spec)
    if not base.existFrame(spec.mount_frame):
        names = ", ".join(f.name for f in base.frames if f.name != "universe")
        raise ScenarioError(spec.path, "vms.mount_frame", f"no such frame on the base; its frames: {names}",
                            spec.mount_frame)
    model, visual = pin.appendModel(base, arm, base_visual, arm_visual, base.getFrameId(spec.mount_frame), se3(spec.mount))
    if not model.existFrame(spec.ee_frame):
        raise ScenarioError(spec.path, "vms.ee_frame", "no such frame in the arm", spec.ee_frame)
    joints = tuple(arm.names[i] for i in range(1, arm.njoints))
    return Vms3D(_zero_gravity(model), visual, model.getFrameId(spec.ee_frame), q_ref, joints)


def build_satellite3d(spec: Spec3D) -> Satellite3D:
    """The satellite URDF on a free-flyer; mass and inertia overridden if the scenario gives them."""
    from ..paths import allowed_roots
    from ..urdfcheck import check_geometry, check_urdf

    folder = spec.satellite_urdf.resolve().parent
    roots = (*allowed_roots(spec.path), folder)
    checked = check_urdf(spec.satellite_urdf, "satellite", roots, [folder])  # Pinocchio gets the checked text
    try:
        with _native_stderr_silenced():
            model = pin.buildModelFromXML(checked.text, pin.JointModelFreeFlyer())
            visual = pin.buildGeomFromUrdfString(model, checked.text, pin.GeometryType.VISUAL,
                                                 package_dirs=[str(folder)])
    except (RuntimeError, ValueError) as exc:
        raise UserError(f"{spec.satellite_urdf}: cannot load the satellite URDF: {str(exc).strip()[:200]}") from None
    check_geometry(visual, roots, str(spec.satellite_urdf))
    if model.njoints != 2:
        raise UserError(f"{spec.satellite_urdf}: the satellite must be one rigid body (it has {model.njoints - 2} joints)")
    inertia = model.inertias[1]
    mass = inertia.mass if spec.satellite_mass is None else spec.satellite_mass
    rot = inertia.inertia * (mass / inertia.mass) if spec.satellite_inertia is None else spec.satellite_inertia
    model.inertias[1] = pin.Inertia(mass, inertia.lever, rot)
    if not model.existFrame(spec.grapple_frame):
        raise ScenarioError(spec.path, "satellite.grapple_frame", f"no such frame in {spec.satellite_urdf.name}",
                            spec.grapple_frame)
    return Satellite3D(_zero_gravity(model), visual, model.getFrameId(spec.grapple_frame), float(mass))


def combined3d(vms: Vms3D, sat: Satellite3D) -> tuple[pin.Model, pin.GeometryModel, int, int]:
    """VMS and satellite side by side, q = (q_vms, q_sat): the model of the impact."""
    model, visual = pin.appendModel(vms.model, sat.model, vms.visual, sat.visual, 0, pin.SE3.Identity())
    ee = model.getFrameId(vms.model.frames[vms.ee_frame].name)
    grapple = model.getFrameId(sat.model.frames[sat.grapple_frame].name)
    return _zero_gravity(model), visual, ee, grapple
