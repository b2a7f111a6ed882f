"""What a robot must be for its dynamics to exist, checked on the model before any integration.

- No `<mimic>` joint: Pinocchio's URDF parser loads one as an independent joint (its coupling
  silently dropped); vmscap refuses it by name rather than move a finger the file says follows
  another.
- Mass where the dynamics need it: the diagonal block of the mass matrix M at a joint is the
  composite inertia of the joint's subtree seen through its motion subspace, S^T I_c S, the same
  at every configuration. A zero block (a massless link at the end of a chain, a massless
  spacecraft root carrying a massless arm) makes M singular, and forward dynamics NaN; the link
  that carries the empty subtree is named. A massless body between joints can also leave every
  block positive and M singular (a massless spacecraft turning against the arm's first joint
  moves nothing): M itself is checked too, and the massless link named.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ..errors import UserError

#: A subtree's inertia seen by its joint below this, relative to the largest block, is none: a
#: body of 1e-15 of the robot's mass is a modelling slip, not a part (round-off is 1e-16).
MASSLESS = 1e-15


def mimic_joints(text: str) -> list[tuple[str, str]]:
    """(joint, the joint it mimics) of each `<mimic>` of a movable joint in a URDF's text (on a
    fixed joint, as Talos' fingers have them, it means nothing)."""
    root = ET.fromstring(text)
    out = []
    for joint in root.iter():
        if isinstance(joint.tag, str) and joint.tag.rsplit("}", 1)[-1] == "joint" and joint.get("type") != "fixed":
            mimic = next((c for c in joint if isinstance(c.tag, str) and c.tag.rsplit("}", 1)[-1] == "mimic"), None)
            if mimic is not None:
                out.append((str(joint.get("name")), str(mimic.get("joint"))))
    return out


def check_no_mimic(text: str, where: str, what: str, locked=(),
                   remedy: str = "make it fixed, or a joint of its own without <mimic>") -> None:
    """No movable joint but those `locked` mimics another, else a one-line error naming it."""
    mimics = [(joint, leader) for joint, leader in mimic_joints(text) if joint not in locked]
    if mimics:
        joint, leader = mimics[0]
        raise UserError(f"{where}: the {what} URDF's joint {joint!r} mimics {leader!r} (<mimic>): vmscap does not "
                        f"model mimic joints; {remedy}")


def _child_link(model: pin.Model, joint: int) -> str:
    """The link a joint carries: its first body frame."""
    for frame in model.frames:
        if frame.parentJoint == joint and frame.type == pin.FrameType.BODY:
            return frame.name
    return model.names[joint]


def check_masses(model: pin.Model, where: str) -> None:
    """Every joint's subtree has inertia along the joint's motion (the module's docstring), else a
    one-line error naming the link the joint carries."""
    M = pin.crba(model, model.createData(), pin.neutral(model))
    scale = float(np.abs(np.diag(M)).max()) if model.nv else 0.0
    if not scale > 0:
        raise UserError(f"{where}: the robot has no mass at all")
    for j in range(1, model.njoints):
        joint = model.joints[j]
        block = M[joint.idx_v: joint.idx_v + joint.nv, joint.idx_v: joint.idx_v + joint.nv]
        if np.linalg.eigvalsh(0.5 * (block + block.T)).min() <= MASSLESS * scale:
            link = _child_link(model, j)
            raise UserError(f"{where}: link {link!r} and the links it carries have no mass or inertia about joint "
                            f"{model.names[j]!r}: the dynamics need some (an <inertial> with mass > 0 and a "
                            "positive definite inertia)")
    if np.linalg.eigvalsh(M).min() <= MASSLESS * scale:
        # every joint moves some inertia, yet a combination moves none: a massless body between
        # joints whose motions it can absorb (a massless spacecraft turning against joint 1)
        empty = [_child_link(model, j) for j in range(1, model.njoints) if not model.inertias[j].mass > 0]
        culprit = f"link {empty[0]!r} has no mass" if empty else "check the links' <inertial>s"
        raise UserError(f"{where}: the mass matrix is singular (a motion with no kinetic energy): {culprit}; "
                        "the dynamics need its mass and inertia")
