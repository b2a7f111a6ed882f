"""Reading a URDF into Pinocchio: checked before the C++ parser sees it, its meshes confined on
the paths really opened, revolute joints without <limit> loadable, g = 0."""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path

import pinocchio as pin

from ..errors import ScenarioError, UserError
from ..paths import allowed_roots
from ..urdfcheck import check_geometry, check_urdf
from .checks import check_no_mimic
from .joints import continuous_as_revolute, joint_kind

#: Wide limits given to a revolute or prismatic joint that has none (SPART's URDFs have none;
#: urdfdom refuses a revolute joint without them): unlimited for the dynamics.
OPEN_LIMIT = {"lower": "-1e6", "upper": "1e6", "effort": "1e9", "velocity": "1e9"}


def zero_gravity(model: pin.Model) -> pin.Model:
    """Space has no gravity: every model of vmscap gets g = 0."""
    model.gravity = pin.Motion.Zero()
    return model


@contextmanager
def native_stderr_silenced():
    """urdfdom prints its parse errors on the process's stderr; vmscap reports them in one line."""
    import faulthandler

    sys.stderr.flush()
    saved = os.dup(2)
    # a crash in the parser still reports on the real stderr (if faulthandler is already on, it
    # writes to a descriptor of its own, which is not fd 2)
    crash = None if faulthandler.is_enabled() else os.fdopen(os.dup(saved), "w")
    if crash is not None:
        faulthandler.enable(crash)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        if crash is not None:
            faulthandler.disable()
            crash.close()


# --- reading a URDF ------------------------------------------------------------------------------


def _strip_namespaces(root: ET.Element) -> None:
    """urdfdom ignores XML namespaces; so does every check here (a namespaced <mesh> is a mesh)."""
    for element in root.iter():
        if isinstance(element.tag, str) and element.tag.startswith("{"):
            element.tag = element.tag.split("}", 1)[1]


def _with_open_limits(text: str) -> str:
    """The URDF's text, with open limits given to the revolute and prismatic joints that have
    none (the text unchanged when every joint has its own)."""
    root = ET.fromstring(text)
    _strip_namespaces(root)
    bare = [j for j in root.iter("joint") if j.get("type") in ("revolute", "prismatic") and j.find("limit") is None]
    if not bare:
        return text
    for joint in bare:
        ET.SubElement(joint, "limit", OPEN_LIMIT)
    return ET.tostring(root, encoding="unicode")


def _root_link(text: str) -> str:
    root = ET.fromstring(text)
    _strip_namespaces(root)
    children = {child.get("link") for j in root.iter("joint") if (child := j.find("child")) is not None}
    roots = [str(link.get("name")) for link in root.iter("link") if link.get("name") not in children]
    return roots[0] if roots else "root_joint"


def _unique_joint_frame(model: pin.Model, joint: int) -> None:
    """A free-flyer named after the root link gives a joint frame and a body frame of one name,
    which Pinocchio's appendModel cannot tell apart: the joint's frame gets a suffix (the joint,
    and so the coordinates' names, keep theirs)."""
    name = model.names[joint]
    for i, frame in enumerate(model.frames):
        if frame.name == name and frame.type == pin.FrameType.JOINT:
            frame.name = f"{name}_joint"
            model.frames[i] = frame


_SUFFIX = {pin.FrameType.JOINT: "joint", pin.FrameType.FIXED_JOINT: "joint", pin.FrameType.OP_FRAME: "frame",
           pin.FrameType.SENSOR: "sensor"}


def distinct_frame_names(model: pin.Model) -> pin.Model:
    """Frames that share a name with a link (a fixed joint named after its child link, as z1's
    `gripperStator`; a joint named after its link, as so100's `gripper`) get their kind as a
    suffix, the link keeps the name: Pinocchio's appendModel cannot tell them apart. Joints, and
    so the coordinates, keep their names. The model, renamed in place."""
    counts: dict[str, int] = {}
    for frame in model.frames:
        counts[frame.name] = counts.get(frame.name, 0) + 1
    taken = set(counts)
    for i, frame in enumerate(model.frames):
        if counts[frame.name] > 1 and frame.type != pin.FrameType.BODY and frame.type in _SUFFIX:
            name = f"{frame.name}_{_SUFFIX[frame.type]}"
            while name in taken:
                name += "_"
            taken.add(name)
            frame.name = name
            model.frames[i] = frame
    return model


def load_urdf(path: Path, what: str, root_joint: str | None = None, text: str | None = None,
              root_name: str | None = None, label: str | None = None) -> tuple[pin.Model, pin.GeometryModel]:
    """Kinematic model and visual geometry of a URDF (the file at `path`, or `text` written for
    it, e.g. the flexible rewrite), on its own root (None) or on a free-flyer ("free-flyer", named
    `root_name`, by default after the URDF's root link).

    `urdfcheck` reads and checks it first (a loop, a chain too deep for the C++ parser, a negative
    mass, a mesh outside the URDF's folder tree, vmscap's models, the robot-data packages or
    --allow-path): Pinocchio then gets the checked text, not the path, with the URDF's folder as
    its first package folder, and the geometry it built is checked again on the paths it opened.
    Every problem is a one-line user error.
    """
    folder = Path(path).resolve().parent
    roots = (*allowed_roots(), folder)
    checked = check_urdf(Path(path) if text is None else text, what, roots, [folder], base=folder, label=label)
    xml = _with_open_limits(checked.text)
    where = label or str(path)
    check_no_mimic(xml, where, what)
    try:
        with native_stderr_silenced():
            if root_joint is None:
                model = pin.buildModelFromXML(xml)
            else:
                model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer(), root_name or _root_link(xml))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"{where}: cannot load the {what} URDF: {first}") from None
    if root_joint is not None:
        _unique_joint_frame(model, 1)
    _check_joint_kinds(model, where, what, first=1 if root_joint is None else 2)
    _check_limit_values(model, where, what, first=1 if root_joint is None else 2)
    model = distinct_frame_names(continuous_as_revolute(model))
    try:
        with native_stderr_silenced():
            visual = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.VISUAL, package_dirs=[str(folder)])
    except (RuntimeError, ValueError) as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip().startswith(("message:", "Could not"))]
        first = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
        detail = lines[0].removeprefix("message:").strip() if lines else first[:200]
        raise UserError(f"{where}: cannot load the {what} URDF's visual geometry: {detail}") from None
    check_geometry(visual, roots, where)
    return zero_gravity(model), visual


#: The joints a URDF may hold: one coordinate each (a continuous joint's is its angle).
URDF_JOINTS = ("revolute", "continuous", "prismatic")


def _check_joint_kinds(model: pin.Model, where: str, what: str, first: int) -> None:
    """Joints from `first` on (after vmscap's own free-flyer) must be one-coordinate joints: a
    URDF's floating or planar joint inside the tree has no place in vmscap's state."""
    for j in range(first, model.njoints):
        kind = joint_kind(model.joints[j])
        if kind not in URDF_JOINTS:
            raise UserError(f"{where}: the {what} URDF's joint {model.names[j]!r} is a {kind} joint; "
                            f"vmscap takes {', '.join(URDF_JOINTS)} and fixed joints")


def _check_limit_values(model: pin.Model, where: str, what: str, first: int) -> None:
    """A `<limit>` with lower above upper: urdfdom takes it as written (it refuses a negative or NaN
    velocity and effort itself), and the planner would then call every position "below its lower
    limit"."""
    for j in range(first, model.njoints):
        joint, name = model.joints[j], model.names[j]
        if joint.nq != 1:
            continue
        lower, upper = model.lowerPositionLimit[joint.idx_q], model.upperPositionLimit[joint.idx_q]
        if not lower <= upper:
            raise UserError(f"{where}: the {what} URDF's joint {name!r} has <limit lower=\"{lower:g}\"> above "
                            f"upper=\"{upper:g}\"")


#: Which of several frames of one name a name means: a link (or an added frame) before the
#: frame of the joint that carries it (z1's `gripperStator` is both a fixed joint and a link).
_FRAME_PREFERENCE = (pin.FrameType.BODY, pin.FrameType.OP_FRAME, pin.FrameType.FIXED_JOINT, pin.FrameType.JOINT,
                     pin.FrameType.SENSOR)


def find_frame(model: pin.Model, name: str) -> int | None:
    """The id of the frame a name means (by name, then by type: `_FRAME_PREFERENCE`); None if no
    frame has that name. Pinocchio's own `getFrameId(name)` fails on a name two types share."""
    ids = [i for i, f in enumerate(model.frames) if f.name == name]
    if not ids:
        return None
    return min(ids, key=lambda i: _FRAME_PREFERENCE.index(model.frames[i].type)
               if model.frames[i].type in _FRAME_PREFERENCE else len(_FRAME_PREFERENCE))


def frame_id(model: pin.Model, name: str, urdf, scenario: Path | None, key: str) -> int:
    frame = find_frame(model, name)
    if frame is None:
        names = ", ".join(f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME))
        where = f"in {Path(urdf).name}" if urdf else "in the model"
        raise ScenarioError(scenario, key, f"no such frame {where}; its frames: {names}", name)
    if model.frames[frame].parentJoint == 0:  # `universe`, or a link welded to it: no body's frame
        raise ScenarioError(scenario, key, "is fixed in the world (the inertial frame), not a frame of a body of "
                            "the free-floating robot", name)
    return frame


def same_frame(model: pin.Model, frame: pin.Frame) -> int:
    """The id in `model` of a frame of another model it holds (appendModel's result): by name and
    type, so that a name two types share is no ambiguity."""
    return model.getFrameId(frame.name, frame.type)
