"""The models of a capture case: the VMS, the satellite, the two side by side, the post-capture trees.

One builder serves the plane and space; the root joint is the parameter (as robot_descriptions'
`load_robot_description(..., root_joint=...)`):
- the plane's URDFs carry their own root, an explicit prismatic-x -> prismatic-y -> revolute-z chain
  (the VMS's base, the satellite), so that Pinocchio's (q, v) are the thesis's (p, p-dot) and
  (psi, psi-dot) and CRBA gives Appendix A's M;
- in space the root is a free-flyer: a whole-robot URDF (its root link the spacecraft), the
  satellite, or the spacecraft box of `model.robots` that carries a mounted arm.
This package and `engine.py` are the only ones that hold Pinocchio objects; nothing here solves.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..config import ROBOT_PREFIX
from ..errors import UserError
from ..inertia import BodyInertia
from ..kinematics import Kinematics
from .checks import check_masses
from .robots import arm_on_base, ee_frame_name
from .urdf import frame_id, load_urdf, same_frame, zero_gravity


@dataclass(frozen=True)
class VmsModel:
    model: pin.Model
    visual: pin.GeometryModel
    ee_frame: int
    urdf: Path | None
    reference: np.ndarray | None = None  # q of the arm's reference configuration (3D arms), None: neutral
    springs: dict = field(default_factory=dict)  # joint name -> (stiffness, damping): flexible links
    elastic: tuple[str, ...] = ()  # the elastic coordinates' names
    urdf_text: str | None = None  # the flexible VMS as a plain URDF (`vmscap modes --urdf`)
    reduction: object | None = None  # a `reduced.Reduction` (assumed modes: q = T r), else None


@dataclass(frozen=True)
class SatelliteModel:
    model: pin.Model
    visual: pin.GeometryModel
    body_joint: int  # the joint that carries the satellite's inertia
    contact_frame: int  # the frame that meets the end-effector's at capture
    inertia: BodyInertia
    urdf: Path
    radius: float | None = None  # the plane's disk: its contact radius
    contact_angle: float = 0.0

    @property
    def mass(self) -> float:
        return self.inertia.mass


def build_vms(spec, kinematics: Kinematics, scenario: Path | None = None) -> VmsModel:
    """The VMS of a scenario's [vms] (a `config.VmsSpec`); `scenario` names the file, for messages."""
    if spec.arm is not None:
        model, visual, reference = arm_on_base(spec, scenario)
        urdf = None if spec.arm.startswith(ROBOT_PREFIX) else Path(spec.arm)
    else:
        model, visual = load_urdf(spec.urdf, "VMS", None if kinematics.planar else "free-flyer")
        reference, urdf = None, spec.urdf
    ee = frame_id(model, ee_frame_name(spec, scenario), urdf, scenario, "vms.ee_frame")
    check_masses(model, str(urdf or spec.arm))
    return VmsModel(zero_gravity(model), visual, ee, urdf, reference)


def build_flexible_vms(rigid: VmsModel, spec, mode_sets, scenario: Path | None = None) -> VmsModel:
    """The VMS with flexible arm links (`vmscap.flexible`): its URDF rewritten, loaded from memory;
    for assumed modes, the chain and the map from the modal coordinates to its angles."""
    from ..flexible import flexible_urdf, modal_reduction

    if rigid.urdf is None:
        raise UserError("flexible links rewrite the VMS's URDF: this VMS has none")
    ee_name = rigid.model.frames[rigid.ee_frame].name
    flex = flexible_urdf(rigid.urdf, ee_name, spec, mode_sets)
    detail = f"flexible.segments = {spec.segments}" if spec.model == "segments" else f"flexible.modes = {spec.modes}"
    # the rewrite may be too large for the C++ parser: the check says which key sized it
    model, visual = load_urdf(rigid.urdf, "flexible VMS", text=flex.text,
                              label=f"{rigid.urdf}: the flexible VMS ({spec.model}, {detail})")
    reduction = None
    if flex.entries is not None:
        reduction = modal_reduction([model.names[j] for j in range(1, model.njoints)], flex.entries)
    ee = model.getFrameId(ee_name, rigid.model.frames[rigid.ee_frame].type)
    return VmsModel(model, visual, ee, rigid.urdf, None, flex.springs, tuple(flex.elastic),
                    flex.urdf, reduction)


def _disk_radius(visual: pin.GeometryModel, joint: int) -> float | None:
    for obj in visual.geometryObjects:
        if obj.parentJoint == joint and hasattr(obj.geometry, "radius"):
            return float(obj.geometry.radius)
    return None


def _body_inertia(inertia: pin.Inertia) -> BodyInertia:
    return BodyInertia(float(inertia.mass), inertia.lever.copy(), inertia.inertia.copy())


def _pin_inertia(inertia: BodyInertia) -> pin.Inertia:
    # from the dynamic parameters: a fit's intermediate inertia need not be positive definite
    return pin.Inertia.FromDynamicParameters(inertia.dynamic_parameters())


def build_satellite(spec, kinematics: Kinematics, scenario: Path | None = None) -> SatelliteModel:
    """The satellite of a scenario's [satellite] (a `config.SatelliteSpec`): one rigid body on its
    root (the plane's chain, or a free-flyer), its mass (the inertia tensor scaled with it) and
    inertia overridden as the scenario says.

    The plane's disk: if the radius differs from the URDF disk's, the rotational inertia scales with
    its square too (the body stays a uniform disk) and so does the visual disk; the contact frame
    sits on the rim at angle gamma, r (cos gamma, sin gamma) in the satellite frame (eq. 2.31), its
    x axis pointing into the disk, so that at capture it coincides with the end-effector frame (x
    along link 2): that is eq. (4.20), theta_O = theta_EE + pi - gamma. In space the contact frame
    is the URDF's `grapple_frame`.
    """
    model, visual = load_urdf(spec.urdf, "satellite", None if kinematics.planar else "free-flyer",
                              root_name="satellite_root")
    joint = model.njoints - 1
    if not kinematics.planar and model.njoints != 2:
        raise UserError(f"{spec.urdf}: the satellite must be one rigid body (it has {model.njoints - 2} joints)")
    urdf_inertia = model.inertias[joint]
    if not urdf_inertia.mass > 0:
        raise UserError(f"{spec.urdf}: the satellite's body has no mass (mass = {urdf_inertia.mass:g})")
    mass = float(urdf_inertia.mass) if spec.mass is None else spec.mass
    rotational = urdf_inertia.inertia * (mass / urdf_inertia.mass)
    radius = None
    if kinematics.planar:
        urdf_radius = _disk_radius(visual, joint)
        radius = spec.radius if spec.radius is not None else urdf_radius
        if radius is None:
            raise UserError(f"{spec.urdf}: the satellite URDF has no disk (cylinder) to take the radius from; "
                            "set satellite.radius")
        if urdf_radius is not None and radius != urdf_radius:
            rotational = rotational * (radius / urdf_radius) ** 2
            for obj in visual.geometryObjects:
                if obj.parentJoint == joint and hasattr(obj.geometry, "radius"):
                    obj.geometry.radius = radius
        placement = pin.SE3(pin.utils.rotate("z", spec.contact_angle + math.pi),
                            np.array([radius * math.cos(spec.contact_angle), radius * math.sin(spec.contact_angle), 0.0]))
        contact = model.addFrame(pin.Frame("contact", joint, placement, pin.FrameType.OP_FRAME), False)
    else:
        if spec.inertia is not None:
            rotational = np.array(spec.inertia, float)
        contact = frame_id(model, spec.grapple_frame, spec.urdf, scenario, "satellite.grapple_frame")
    inertia = BodyInertia(mass, urdf_inertia.lever.copy(), rotational)
    model.inertias[joint] = _pin_inertia(inertia)
    check_masses(model, str(spec.urdf))
    return SatelliteModel(zero_gravity(model), visual, joint, contact, inertia, spec.urdf, radius,
                          float(spec.contact_angle))


def with_inertia(sat: SatelliteModel, inertia: BodyInertia) -> SatelliteModel:
    """The same satellite with another inertia (mass, centre of mass, tensor), geometry shared."""
    model = sat.model.copy()
    model.inertias[sat.body_joint] = _pin_inertia(inertia)
    return replace(sat, model=model, inertia=inertia)


def combined_model(vms: VmsModel, sat: SatelliteModel) -> tuple[pin.Model, pin.GeometryModel, int, int]:
    """VMS and satellite side by side in one model, q = (q_vms, q_sat): the impact and every energy
    and momentum are computed on it. Returns the model, its visual geometry and the ids of the
    end-effector and contact frames in it."""
    sat_model = sat.model.copy()
    clash = sorted(set(vms.model.names[1:]) & set(sat_model.names[1:]))
    if clash:
        raise UserError(f"{vms.urdf or 'the VMS'}: joint {clash[0]!r}: the name is the satellite's joint's "
                        "(vmscap's own); rename the joint")
    taken = {f.name for f in vms.model.frames}
    for i, frame in enumerate(sat_model.frames):
        if frame.name in taken:
            frame.name = f"satellite/{frame.name}"
            sat_model.frames[i] = frame
    model, visual = pin.appendModel(vms.model, sat_model, vms.visual, sat.visual.copy(), 0, pin.SE3.Identity())
    ee, contact = same_frame(model, vms.model.frames[vms.ee_frame]), same_frame(model, sat_model.frames[sat.contact_frame])
    return zero_gravity(model), visual, ee, contact


def captured_tree(vms: VmsModel, sat: SatelliteModel, q_vms: np.ndarray, q_sat: np.ndarray, capture: str,
                  kinematics: Kinematics) -> tuple[pin.Model, int]:
    """The VMS with the captured satellite as one Pinocchio tree, built at the capture configuration.

    - weld: the satellite's inertia merged into the end-effector's link (`appendBodyToJoint`): the
      rigid grasp. q = q_vms.
    - hinge: a joint at the grasp point carries the satellite, which keeps its freedom to turn (no
      moment through the contact, the thesis's assumption 2): revolute z in the plane (coordinate
      `phi`), spherical in space (`ball`, a quaternion); identity at capture.
    Returns the model and the id of a frame `satellite` at the satellite body's joint frame.
    """
    model = vms.model.copy()
    vdata, sdata = vms.model.createData(), sat.model.createData()
    pin.framesForwardKinematics(vms.model, vdata, np.asarray(q_vms, float))
    pin.forwardKinematics(sat.model, sdata, np.asarray(q_sat, float))
    oMs = sdata.oMi[sat.body_joint]
    ee = vms.model.frames[vms.ee_frame]
    if capture == "weld":
        joint = ee.parentJoint
        placement = vdata.oMi[joint].actInv(oMs)
    elif capture == "hinge":
        if model.existJointName(kinematics.hinge_name):  # two joints of one name: coordinates ambiguous
            raise UserError(f"{vms.urdf or 'the VMS'}: joint {kinematics.hinge_name!r}: the name is the hinge's "
                            "(the grasp joint a hinge capture adds); rename the joint")
        hinge = pin.JointModelRZ() if kinematics.hinge_joint == "revolute_z" else pin.JointModelSpherical()
        joint = model.addJoint(ee.parentJoint, hinge, ee.placement, kinematics.hinge_name)
        placement = vdata.oMf[vms.ee_frame].actInv(oMs)
    else:
        raise ValueError(f"no Pinocchio tree for capture model {capture!r}")
    model.appendBodyToJoint(joint, sat.model.inertias[sat.body_joint], placement)
    frame = model.addFrame(pin.Frame("satellite", joint, placement, pin.FrameType.OP_FRAME), False)
    return zero_gravity(model), frame
