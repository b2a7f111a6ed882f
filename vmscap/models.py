"""URDF -> Pinocchio models: the VMS, the satellite, the two side by side, the post-capture trees.

This module and `engine.py` are the only ones that hold Pinocchio objects. Everything here is
built once per scenario; nothing here integrates or solves.

Conventions (NOTES.md): the planar VMS's URDF is an explicit prismatic-x -> prismatic-y ->
revolute-z chain for the base, so Pinocchio's (q, v) are the thesis's (p, p-dot); the satellite
has the same chain, psi = (x_O, y_O, theta_O). Space has no gravity: every model gets g = 0.
"""

from __future__ import annotations

import math
import os
import sys
from contextlib import contextmanager
from dataclasses import dataclass, field, replace
from pathlib import Path
from xml.etree import ElementTree

import numpy as np
import pinocchio as pin

from .errors import ScenarioError, UserError
from .paths import allowed_roots, inside

PACKAGE_DIR = Path(__file__).resolve().parent


def models_dir() -> Path:
    """The folder holding the shipped URDFs and scenarios.

    A wheel carries them inside the package (`vmscap/models`); a source checkout has them at the
    repository's top level (`models/`), next to the package.
    """
    for candidate in (PACKAGE_DIR / "models", PACKAGE_DIR.parent / "models"):
        if (candidate / "vms_planar.urdf").is_file():
            return candidate
    raise FileNotFoundError("vmscap's models folder is missing from this installation")


def default_scenario() -> Path:
    """The thesis's Simulation 1, which the CLI runs when no scenario is given."""
    return models_dir() / "scenarios" / "thesis_sim1.toml"


def _zero_gravity(model: pin.Model) -> pin.Model:
    model.gravity = pin.Motion.Zero()
    return model


@contextmanager
def _native_stderr_silenced():
    """urdfdom prints its parse errors on the process's stderr; vmscap reports them in one line."""
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)


def load_urdf(path: Path, what: str, scenario: Path | None = None) -> tuple[pin.Model, pin.GeometryModel]:
    """Kinematic model and visual geometry of a URDF; a URDF Pinocchio cannot read is a user error,
    and so is one whose meshes lie outside the folders a scenario may use (`vmscap.paths`)."""
    try:
        tree = ElementTree.parse(path)
    except ElementTree.ParseError as exc:
        raise UserError(f"{path}: the {what} URDF is not well-formed XML ({exc})") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot read the {what} URDF ({exc.strerror})") from None
    _check_meshes(tree, path, scenario)
    try:
        with _native_stderr_silenced():
            model = pin.buildModelFromUrdf(str(path))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"{path}: cannot load the {what} URDF: {first}") from None
    if model.nq != model.nv:
        raise UserError(
            f"{path}: the {what} URDF has a joint whose configuration is not its velocity "
            f"(nq = {model.nq}, nv = {model.nv}); use type=\"revolute\" with wide limits, not \"continuous\""
        )
    try:
        with _native_stderr_silenced():
            visual = pin.buildGeomFromUrdf(model, str(path), pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip().startswith(("message:", "Could not"))]
        first = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
        detail = lines[0].removeprefix("message:").strip() if lines else first[:200]
        raise UserError(f"{path}: cannot load the {what} URDF's visual geometry: {detail}") from None
    return _zero_gravity(model), visual


def _check_meshes(tree: ElementTree.ElementTree, path: Path, scenario: Path | None) -> None:
    """Every <mesh filename=...> must lie in the folders a scenario may use, before anything reads it."""
    roots = (*allowed_roots(scenario), path.resolve().parent)
    for mesh in tree.iter("mesh"):
        name = (mesh.get("filename") or "").strip()
        if name.startswith("package://"):
            ok = ".." not in Path(name[len("package://"):]).parts  # resolved inside a package folder
        else:
            name_path = name[len("file://"):] if name.startswith("file://") else name
            ok = inside(path.parent / name_path, roots)
        if not ok:
            raise UserError(f"{path}: mesh filename = {name!r}: outside the URDF's and the scenario's folders, "
                            "vmscap's models and the robot-data packages: refused")


def _frame_id(model: pin.Model, name: str, urdf: Path, scenario: Path | None, key: str) -> int:
    if not model.existFrame(name):
        names = ", ".join(f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME))
        raise ScenarioError(scenario, key, f"no such frame in {urdf.name}; its frames: {names}", name)
    return model.getFrameId(name)


@dataclass(frozen=True)
class VmsModel:
    model: pin.Model
    visual: pin.GeometryModel
    ee_frame: int
    urdf: Path
    springs: dict = field(default_factory=dict)  # joint name -> (stiffness, damping): flexible links
    elastic: tuple[str, ...] = ()  # the elastic coordinates' names
    urdf_text: str | None = None  # the generated URDF of a flexible VMS
    reduction: object | None = None  # a `reduced.Reduction` (assumed modes: q = T r), else None


@dataclass(frozen=True)
class SatelliteModel:
    model: pin.Model
    visual: pin.GeometryModel
    body_joint: int  # the joint that carries the satellite's inertia
    contact_frame: int
    mass: float
    radius: float
    contact_angle: float
    urdf: Path


def build_vms(urdf: Path, ee_frame: str, scenario: Path | None = None) -> VmsModel:
    """The VMS of a URDF; `scenario` names the file that asked for it, for error messages."""
    model, visual = load_urdf(urdf, "VMS", scenario)
    return VmsModel(model, visual, _frame_id(model, ee_frame, urdf, scenario, "vms.ee_frame"), urdf)


def build_flexible_vms(rigid: VmsModel, spec, mode_sets, scenario: Path | None = None) -> VmsModel:
    """The VMS with flexible arm links (`vmscap.flexible`): its URDF rewritten, loaded from memory;
    for assumed modes, the chain and the map from the modal coordinates to its angles."""
    from .flexible import flexible_urdf, modal_reduction

    ee_name = rigid.model.frames[rigid.ee_frame].name
    flex = flexible_urdf(rigid.urdf, ee_name, spec, mode_sets)
    with _native_stderr_silenced():
        model = pin.buildModelFromXML(flex.text)
        visual = pin.buildGeomFromUrdfString(model, flex.text, pin.GeometryType.VISUAL)
    reduction = None
    if flex.entries is not None:
        reduction = modal_reduction([model.names[j] for j in range(1, model.njoints)], flex.entries)
    return VmsModel(_zero_gravity(model), visual, model.getFrameId(ee_name), rigid.urdf, flex.springs,
                    tuple(flex.elastic), flex.urdf, reduction)


def _disk_radius(visual: pin.GeometryModel, joint: int) -> float | None:
    for obj in visual.geometryObjects:
        if obj.parentJoint == joint and hasattr(obj.geometry, "radius"):
            return float(obj.geometry.radius)
    return None


def build_satellite(urdf: Path, mass: float | None, radius: float | None, contact_angle: float,
                    scenario: Path | None = None) -> SatelliteModel:
    """The satellite with the scenario's mass, radius and contact point applied.

    The satellite is the last joint's body. Its mass overrides the URDF's and its inertia tensor
    scales with the mass; if the radius differs from the URDF disk's, the rotational inertia scales
    with its square too (the body stays a uniform disk) and so does the visual disk. The contact
    frame sits on the rim at angle gamma, r (cos gamma, sin gamma) in the satellite frame (eq. 2.31),
    with its x axis pointing into the disk, so that at capture it coincides with the end-effector
    frame (x along link 2): that is eq. (4.20), theta_O = theta_EE + pi - gamma.
    """
    model, visual = load_urdf(urdf, "satellite", scenario)
    joint = model.njoints - 1
    inertia = model.inertias[joint]
    if inertia.mass <= 0:
        raise UserError(f"{urdf}: the satellite's last link has no mass")
    urdf_radius = _disk_radius(visual, joint)
    if radius is None:
        if urdf_radius is None:
            raise UserError(f"{urdf}: the satellite URDF has no disk (cylinder) to take the radius from; set satellite.radius")
        radius = urdf_radius
    mass = float(inertia.mass) if mass is None else mass
    scale = mass / inertia.mass
    rot_scale = scale if urdf_radius is None else scale * (radius / urdf_radius) ** 2
    model.inertias[joint] = pin.Inertia(mass, inertia.lever, inertia.inertia * rot_scale)
    if urdf_radius is not None and radius != urdf_radius:
        for obj in visual.geometryObjects:
            if obj.parentJoint == joint and hasattr(obj.geometry, "radius"):
                obj.geometry.radius = radius
    placement = pin.SE3(
        pin.utils.rotate("z", contact_angle + math.pi),
        np.array([radius * math.cos(contact_angle), radius * math.sin(contact_angle), 0.0]),
    )
    frame = model.addFrame(pin.Frame("contact", joint, placement, pin.FrameType.OP_FRAME), False)
    return SatelliteModel(model, visual, joint, frame, mass, radius, contact_angle, urdf)


def with_mass(sat: SatelliteModel, mass: float) -> SatelliteModel:
    """The same satellite with another mass: its inertia tensor scales with it (shape unchanged)."""
    model = sat.model.copy()
    inertia = model.inertias[sat.body_joint]
    scale = mass / inertia.mass
    model.inertias[sat.body_joint] = pin.Inertia(mass, inertia.lever, inertia.inertia * scale)
    return replace(sat, model=model, mass=float(mass))


def combined_model(vms: VmsModel, sat: SatelliteModel) -> tuple[pin.Model, pin.GeometryModel, int, int]:
    """VMS and satellite side by side in one model, q = (p, psi): the impact and every energy and
    momentum are computed on it. Returns the model, its visual geometry and the ids of the
    end-effector and contact frames in it."""
    sat_model = sat.model.copy()
    taken = {f.name for f in vms.model.frames}
    for i, frame in enumerate(sat_model.frames):
        if frame.name in taken:
            frame.name = f"satellite/{frame.name}"
            sat_model.frames[i] = frame
    sat_visual = sat.visual.copy()
    model, visual = pin.appendModel(vms.model, sat_model, vms.visual, sat_visual, 0, pin.SE3.Identity())
    model = _zero_gravity(model)
    ee = model.getFrameId(vms.model.frames[vms.ee_frame].name)
    contact = model.getFrameId(sat_model.frames[sat.contact_frame].name)
    return model, visual, ee, contact


def _placements(vms: VmsModel, sat: SatelliteModel, p: np.ndarray, psi: np.ndarray):
    vdata, sdata = vms.model.createData(), sat.model.createData()
    pin.framesForwardKinematics(vms.model, vdata, p)
    pin.forwardKinematics(sat.model, sdata, psi)
    return vdata, sdata.oMi[sat.body_joint]


def captured_tree(vms: VmsModel, sat: SatelliteModel, p: np.ndarray, psi: np.ndarray, capture: str) -> tuple[pin.Model, int]:
    """The VMS with the captured satellite as one Pinocchio tree, built at the capture configuration.

    - weld: the satellite's inertia merged into the end-effector's link (`appendBodyToJoint`): the
      rigid grasp. q = p.
    - hinge: a revolute-z joint at the grasp point carries the satellite, which keeps its freedom
      to spin (no moment through the contact, the thesis's assumption 2). q = (p, phi), phi the
      satellite's rotation relative to the end-effector, zero at capture.
    Returns the model and the id of a frame `satellite` at the satellite body's joint frame.
    """
    model = vms.model.copy()
    vdata, oMs = _placements(vms, sat, p, psi)
    ee = vms.model.frames[vms.ee_frame]
    if capture == "weld":
        joint = ee.parentJoint
        placement = vdata.oMi[joint].actInv(oMs)
    elif capture == "hinge":
        parent = ee.parentJoint
        joint = model.addJoint(parent, pin.JointModelRZ(), ee.placement, "phi")
        placement = vdata.oMf[vms.ee_frame].actInv(oMs)
    else:
        raise ValueError(f"no Pinocchio tree for capture model {capture!r}")
    model.appendBodyToJoint(joint, sat.model.inertias[sat.body_joint], placement)
    frame = model.addFrame(pin.Frame("satellite", joint, placement, pin.FrameType.OP_FRAME), False)
    return _zero_gravity(model), frame
