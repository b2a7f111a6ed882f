"""What is truly 3D: a spacecraft box on a free-flyer, real arms from example-robot-data, mounts.

A 3D VMS is either a whole-robot URDF whose root link is the spacecraft (SPART's and SpaceDyn's
style, loaded on a free-flyer by `models.build_vms`), or an arm mounted on a spacecraft box built
here: the box a free-flyer joint carrying a uniform inertia (or the scenario's), the arm loaded
through `example_robot_data` (or from a URDF), its gripper's fingers locked with
`pin.buildReducedModel`, and attached with `pin.appendModel` at `mount` in `mount_frame`.

Free-flyer conventions (Pinocchio's; users get them wrong): a configuration is (x, y, z, qx, qy,
qz, qw) -- the quaternion's real part last -- and a velocity is LOCAL: the body frame's linear and
angular velocity in body axes. Scenarios and every output give world-axis twists (v, omega) of a
frame's origin instead; `kinematics.JointLayout` converts.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from ..config import ROBOT_PREFIX
from ..errors import ScenarioError
from ..paths import robot_data_roots
from ..urdfcheck import check_geometry
from .checks import check_no_mimic
from .joints import angles_of, continuous_as_revolute, joint_kind
from .registry import robot_entry, working_arms
from .urdf import URDF_JOINTS, distinct_frame_names, load_urdf, native_stderr_silenced, zero_gravity


def _robot_data(spec, scenario: Path | None):
    """The robot-data arm a `vms.arm` names (a refused one refused with its reason) and its
    registry entry (None for a robot the registry has not checked)."""
    name = spec.arm[len(ROBOT_PREFIX):]
    entry = robot_entry(name)
    if entry is not None and not entry.ok:
        where = f" ({entry.urdf})" if entry.urdf else ""
        raise ScenarioError(scenario, "vms.arm", f"{entry.status}{where}; arms that work: {', '.join(working_arms())}",
                            spec.arm)
    try:
        with native_stderr_silenced():
            robot = _load_robot_data(name)
    except (ValueError, KeyError, ImportError, OSError, RuntimeError, AttributeError):
        raise ScenarioError(scenario, "vms.arm", f"no such robot in example-robot-data; arms that work: "
                            f"{', '.join(working_arms())}", spec.arm) from None
    return robot, entry


def _load_robot_data(name: str) -> tuple[pin.Model, pin.GeometryModel, np.ndarray]:
    """A robot-data robot's model, visual geometry and reference configuration, as
    `example_robot_data.load` builds them but without the collision geometry vmscap never uses
    (half of the loading time: every mesh parsed twice). A loader of its own making (an `__init__`
    of its own, an SDF file) goes through `example_robot_data.load`."""
    from os.path import join

    from example_robot_data.robots_loader import ROBOTS
    from example_robot_data.utils import RobotLoader, getModelPath, readParamsFromSrdf

    loader = ROBOTS[name]
    if loader.__init__ is not RobotLoader.__init__ or not loader.urdf_filename:
        import example_robot_data

        robot = example_robot_data.load(name)
        return robot.model, robot.visual_model, np.array(robot.q0, float)
    relative = join(loader.path, loader.urdf_subpath, loader.urdf_filename)
    root = loader.model_path or getModelPath(relative)
    urdf = join(root, relative)
    model = pin.buildModelFromUrdf(urdf, pin.JointModelFreeFlyer()) if loader.free_flyer else pin.buildModelFromUrdf(urdf)
    visual = pin.buildGeomFromUrdf(model, urdf, pin.GeometryType.VISUAL, package_dirs=[join(root, "../..")])
    if loader.srdf_filename:
        srdf = join(root, loader.path, loader.srdf_subpath, loader.srdf_filename)
        q0 = readParamsFromSrdf(model, srdf, False, loader.has_rotor_parameters, loader.ref_posture)
    else:
        q0 = pin.neutral(model)
    return model, visual, np.array(q0, float)


def ee_frame_name(spec, scenario: Path | None = None) -> str:
    """The VMS's end-effector frame: the scenario's `vms.ee_frame`, else the registry's default
    for its robot-data arm."""
    if spec.ee_frame is not None:
        return spec.ee_frame
    entry = robot_entry(spec.arm[len(ROBOT_PREFIX):]) if spec.arm and spec.arm.startswith(ROBOT_PREFIX) else None
    if entry is None or not entry.ok:
        raise ScenarioError(scenario, "vms.ee_frame", "missing: only an arm of vmscap's registry "
                            f"({', '.join(working_arms())}) has a default end-effector frame")
    return entry.ee_frame


def _arm(spec, scenario: Path | None) -> tuple[pin.Model, pin.GeometryModel, np.ndarray]:
    entry = None
    if spec.arm.startswith(ROBOT_PREFIX):
        (loaded, visual, q0), entry = _robot_data(spec, scenario)
        check_geometry(visual, robot_data_roots(), spec.arm)  # the meshes a replay embeds
        q_ref = angles_of(loaded, q0)
        model = distinct_frame_names(continuous_as_revolute(loaded))
    else:
        model, visual = load_urdf(Path(spec.arm), "arm")
        q_ref = pin.neutral(model)
    names = [model.names[i] for i in range(1, model.njoints)]
    if spec.lock is not None:
        lock = spec.lock
    elif entry is not None and entry.lock is not None:
        lock = entry.lock
    else:
        lock = tuple(n for n in names if "finger" in n)
    unknown = [n for n in lock if n not in names]
    if unknown:
        raise ScenarioError(scenario, "vms.lock", f"no joint {unknown[0]!r} in the arm; its joints: {', '.join(names)}",
                            list(lock))
    if entry is not None:  # robot-data's loader drops a <mimic>: the file says which joints follow others
        urdf = next((root / entry.urdf for root in robot_data_roots() if (root / entry.urdf).is_file()), None)
        if urdf is not None:
            check_no_mimic(urdf.read_text(), f"{spec.arm} ({entry.urdf})", "arm", lock, "lock it with vms.lock")
    if lock:
        ids = [model.getJointId(n) for n in lock]
        kept = [model.joints[j] for j in range(1, model.njoints) if model.names[j] not in lock]
        model, visual = pin.buildReducedModel(model, visual, ids, q_ref)
        q_ref = np.concatenate([q_ref[j.idx_q: j.idx_q + j.nq] for j in kept]) if kept else np.zeros(0)
    for j in range(1, model.njoints):
        kind = joint_kind(model.joints[j])
        if kind not in URDF_JOINTS:
            raise ScenarioError(scenario, "vms.arm", f"the arm's joint {model.names[j]!r} is a {kind} joint "
                                "(robot-data may load an arm on a base of its own): lock it with vms.lock", spec.arm)
    return model, visual, q_ref


def spacecraft_box(base) -> tuple[pin.Model, pin.GeometryModel]:
    """A free-flyer joint `spacecraft` carrying a uniform box (a `config.BaseSpec`)."""
    model = pin.Model()
    joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "spacecraft")
    model.appendBodyToJoint(joint, pin.Inertia(base.mass, np.zeros(3), np.array(base.inertia)), pin.SE3.Identity())
    model.addFrame(pin.Frame("spacecraft", joint, 0, pin.SE3.Identity(), pin.FrameType.BODY))
    visual = pin.GeometryModel()
    try:
        import coal as fcl
    except ImportError:  # Pinocchio before 3.4 names it hppfcl
        import hppfcl as fcl

    box = pin.GeometryObject("spacecraft_box", joint, pin.SE3.Identity(), fcl.Box(*base.size))
    box.meshColor = np.array([0.7, 0.7, 0.75, 1.0])
    visual.addGeometryObject(box)
    return model, visual


def arm_on_base(spec, scenario: Path | None = None) -> tuple[pin.Model, pin.GeometryModel, np.ndarray]:
    """The [base] box with the [vms] arm mounted at `mount` in `mount_frame`; the arm's reference
    joint angles (after locking)."""
    base, base_visual = spacecraft_box(spec.base)
    arm, arm_visual, q_ref = _arm(spec, scenario)
    names = ", ".join(f.name for f in base.frames if f.parentJoint != 0)
    if not base.existFrame(spec.mount_frame):
        raise ScenarioError(scenario, "vms.mount_frame", f"no such frame on the base; its frames: {names}",
                            spec.mount_frame)
    frame = base.getFrameId(spec.mount_frame)
    if base.frames[frame].parentJoint == 0:  # the arm would be bolted to inertial space
        raise ScenarioError(scenario, "vms.mount_frame", "is fixed in the world, not a body of the free-floating "
                            f"base; its frames: {names}", spec.mount_frame)
    clash = sorted({f.name for f in base.frames[1:]} & {f.name for f in arm.frames[1:]}
                   | set(base.names[1:]) & set(arm.names[1:]))
    if clash:
        raise ScenarioError(scenario, "vms.arm", f"the arm's {clash[0]!r} is a name of the base box's: rename it",
                            spec.arm)
    mount = pin.XYZQUATToSE3(np.asarray(spec.mount, float))
    model, visual = pin.appendModel(base, arm, base_visual, arm_visual, frame, mount)
    return zero_gravity(model), visual, q_ref
