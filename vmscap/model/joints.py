"""Joints by kind, in words, and continuous joints as the revolute joints they are.

Pinocchio loads a URDF `type="continuous"` joint as a revolute joint without bounds whose
configuration is the point (cos theta, sin theta) of the circle (JointModelRUBX/RUBY/RUBZ, or
RevoluteUnboundedUnaligned): nq = 2, nv = 1. Its motion subspace, and so every mass matrix,
bias force, Jacobian and impulse, is a revolute joint's about the same axis; only the chart of the
configuration differs. vmscap's coordinates are angles: a continuous joint becomes the revolute
joint about its axis with no position limit, its angle theta in R (the circle's universal cover).
Integrating theta-dot = omega on R and mapping it to (cos theta, sin theta) is exactly the
integration on the circle (`pin.integrate` rotates (cos, sin) by omega dt), so states, trajectory
columns, identification and replay see one number per joint, and the angle keeps its turns.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

#: Pinocchio's joint model names -> the kind a user reads (URDF's words where URDF has one).
_KINDS = {
    "JointModelRX": "revolute", "JointModelRY": "revolute", "JointModelRZ": "revolute",
    "JointModelRevoluteUnaligned": "revolute",
    "JointModelRUBX": "continuous", "JointModelRUBY": "continuous", "JointModelRUBZ": "continuous",
    "JointModelRevoluteUnboundedUnaligned": "continuous",
    "JointModelPX": "prismatic", "JointModelPY": "prismatic", "JointModelPZ": "prismatic",
    "JointModelPrismaticUnaligned": "prismatic",
    "JointModelFreeFlyer": "free-flyer", "JointModelSpherical": "spherical",
    "JointModelSphericalZYX": "spherical (ZYX angles)", "JointModelPlanar": "planar",
    "JointModelTranslation": "translation", "JointModelUniversal": "universal",
    "JointModelHelicalX": "helical", "JointModelHelicalY": "helical", "JointModelHelicalZ": "helical",
    "JointModelHelicalUnaligned": "helical", "JointModelMimic": "mimic", "JointModelComposite": "composite",
}
_ALIGNED = {"JointModelRUBX": pin.JointModelRX, "JointModelRUBY": pin.JointModelRY, "JointModelRUBZ": pin.JointModelRZ}
#: The position limits of a joint that has none (Pinocchio's own default for unbounded joints).
_NO_LIMIT = np.finfo(float).max


def joint_kind(joint) -> str:
    """A Pinocchio joint model's kind in words: "revolute", "continuous", "prismatic", ..."""
    name = joint.shortname()
    return _KINDS.get(name, name.removeprefix("JointModel").lower())


def joint_kinds(model: pin.Model) -> dict[str, str]:
    """{joint name: kind} of every joint of a model, in tree order (the universe left out)."""
    return {model.names[j]: joint_kind(model.joints[j]) for j in range(1, model.njoints)}


def has_continuous(model: pin.Model) -> bool:
    return any(joint_kind(model.joints[j]) == "continuous" for j in range(1, model.njoints))


def _axis(model: pin.Model, joint: int) -> np.ndarray:
    """A revolute joint's axis in its own frame: the angular part of its motion subspace, the
    joint's LOCAL Jacobian column (the unaligned unbounded joint does not expose its axis)."""
    data = model.createData()
    J = pin.computeJointJacobian(model, data, pin.neutral(model), joint)
    return J[3:, model.joints[joint].idx_v].copy()


def _revolute(model: pin.Model, joint: int):
    name = model.joints[joint].shortname()
    if name in _ALIGNED:
        return _ALIGNED[name]()
    return pin.JointModelRevoluteUnaligned(_axis(model, joint))


def continuous_as_revolute(model: pin.Model) -> pin.Model:
    """The same model with every continuous joint the revolute joint about its axis, without
    position limits (the module's docstring); the model itself when it has none. Joint ids, names,
    placements, inertias, frames (so a geometry model's parents) and the other joints' limits stay
    as they were."""
    if not has_continuous(model):
        return model
    out = pin.Model()
    out.name = model.name
    for j in range(1, model.njoints):
        joint = model.joints[j]
        q, v = slice(joint.idx_q, joint.idx_q + joint.nq), slice(joint.idx_v, joint.idx_v + joint.nv)
        if joint_kind(joint) == "continuous":
            new, lower, upper, margin = _revolute(model, j), np.array([-_NO_LIMIT]), np.array([_NO_LIMIT]), np.zeros(1)
        else:
            new, lower, upper, margin = joint, model.lowerPositionLimit[q], model.upperPositionLimit[q], \
                model.positionLimitMargin[q]
        added = out.addJoint(model.parents[j], new, model.jointPlacements[j], model.names[j],
                             model.lowerEffortLimit[v], model.upperEffortLimit[v], model.lowerVelocityLimit[v],
                             model.upperVelocityLimit[v], lower, upper, margin, model.lowerDryFrictionLimit[v],
                             model.upperDryFrictionLimit[v], model.damping[v])
        assert added == j  # the tree's order is kept: the geometry's parent joints stay valid
        out.inertias[j] = model.inertias[j]
    for name in ("armature", "rotorInertia", "rotorGearRatio"):
        setattr(out, name, getattr(model, name).copy())  # per velocity coordinate: the same layout
    for frame in list(model.frames)[1:]:
        out.addFrame(frame, False)  # the inertias are the joints' already
    out.gravity = model.gravity
    return out


def angles_of(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """A configuration of `model` in the coordinates of `continuous_as_revolute(model)`: each
    continuous joint's (cos, sin) as its angle atan2(sin, cos)."""
    out = []
    for j in range(1, model.njoints):
        joint = model.joints[j]
        part = np.asarray(q[joint.idx_q: joint.idx_q + joint.nq], float)
        out.append(np.array([np.arctan2(part[1], part[0])]) if joint_kind(joint) == "continuous" else part)
    return np.concatenate(out) if out else np.zeros(0)
