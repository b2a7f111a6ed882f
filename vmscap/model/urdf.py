"""Reading a URDF into Pinocchio: well-formed, its meshes confined, its joints loadable, g = 0.

The text is parsed here first (namespaces stripped, as urdfdom ignores them), each mesh reference
resolved to the absolute path that will be opened and checked against the folders a URDF may use
(`vmscap.paths`), revolute joints without <limit> given open ones; then Pinocchio loads that text
from memory, so that what was checked is what is opened.
"""

from __future__ import annotations

import os
import sys
import xml.etree.ElementTree as ET
from contextlib import contextmanager
from pathlib import Path

import pinocchio as pin

from ..errors import ScenarioError, UserError
from ..paths import allowed_roots, inside
from ..safeio import read_input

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
    sys.stderr.flush()
    saved = os.dup(2)
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 2)
            yield
    finally:
        os.dup2(saved, 2)
        os.close(saved)




def _strip_namespaces(root: ET.Element) -> None:
    """urdfdom ignores XML namespaces; so does every check here (a namespaced <mesh> is a mesh)."""
    for element in root.iter():
        if isinstance(element.tag, str) and element.tag.startswith("{"):
            element.tag = element.tag.split("}", 1)[1]


def urdf_tree(path: Path, what: str, text: str | None = None) -> ET.Element:
    """The URDF's XML root, namespaces stripped; malformed XML is a user error naming the file."""
    text = read_input(path, f"the {what} URDF") if text is None else text
    try:
        root = ET.fromstring(text)
    except ET.ParseError as exc:
        raise UserError(f"{path}: the {what} URDF is not well-formed XML ({exc})") from None
    _strip_namespaces(root)
    if root.tag != "robot":
        raise UserError(f"{path}: the {what} URDF's root element is <{root.tag}>, expected <robot>")
    return root


def _open_limits(root: ET.Element) -> None:
    for joint in root.iter("joint"):
        if joint.get("type") in ("revolute", "prismatic") and joint.find("limit") is None:
            ET.SubElement(joint, "limit", OPEN_LIMIT)


def _resolve_meshes(root: ET.Element, path: Path, what: str, roots) -> None:
    """Every <mesh filename=...> resolved to the absolute path that will be opened, and confined to
    `roots`, before anything reads it; the URDF is then loaded from memory with those paths."""
    for mesh in root.iter("mesh"):
        name = (mesh.get("filename") or "").strip()
        if name.startswith("package://"):
            ok = ".." not in Path(name[len("package://"):]).parts  # resolved inside a package folder
            target = None
        else:
            plain = name[len("file://"):] if name.startswith("file://") else name
            target = (path.parent / plain).resolve()
            ok = inside(target, roots)
        if not ok:
            raise UserError(f"{path}: mesh filename = {name!r}: outside the URDF's folder, vmscap's models and the "
                            "robot-data packages: refused")
        if target is not None:
            mesh.set("filename", str(target))


def load_urdf(path: Path, what: str, root_joint: str | None = None, text: str | None = None,
              root_name: str | None = None) -> tuple[pin.Model, pin.GeometryModel]:
    """Kinematic model and visual geometry of a URDF, on its own root (None) or on a free-flyer
    ("free-flyer", named `root_name`, by default after the URDF's root link). A URDF Pinocchio
    cannot read, or whose meshes lie outside the folders a URDF may use (`vmscap.paths`), is a user
    error."""
    root = urdf_tree(path, what, text)
    _open_limits(root)
    _resolve_meshes(root, path, what, allowed_roots(path))
    xml = ET.tostring(root, encoding="unicode")
    try:
        with native_stderr_silenced():
            if root_joint is None:
                model = pin.buildModelFromXML(xml)
            else:
                model = pin.buildModelFromXML(xml, pin.JointModelFreeFlyer(), root_name or _root_link(root))
    except (RuntimeError, ValueError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise UserError(f"{path}: cannot load the {what} URDF: {first}") from None
    if root_joint is None and model.nq != model.nv:
        raise UserError(f"{path}: the {what} URDF has a joint whose configuration is not its velocity "
                        f"(nq = {model.nq}, nv = {model.nv}); use type=\"revolute\", not \"continuous\"")
    try:
        with native_stderr_silenced():
            visual = pin.buildGeomFromUrdfString(model, xml, pin.GeometryType.VISUAL)
    except (RuntimeError, ValueError) as exc:
        lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip().startswith(("message:", "Could not"))]
        first = next((ln.strip() for ln in str(exc).splitlines() if ln.strip()), type(exc).__name__)
        detail = lines[0].removeprefix("message:").strip() if lines else first[:200]
        raise UserError(f"{path}: cannot load the {what} URDF's visual geometry: {detail}") from None
    return zero_gravity(model), visual


def _root_link(root: ET.Element) -> str:
    children = {j.find("child").get("link") for j in root.iter("joint") if j.find("child") is not None}
    roots = [link.get("name") for link in root.iter("link") if link.get("name") not in children]
    return roots[0] if roots else "root_joint"


def frame_id(model: pin.Model, name: str, urdf, scenario: Path | None, key: str) -> int:
    if not model.existFrame(name):
        names = ", ".join(f.name for f in model.frames if f.type in (pin.FrameType.BODY, pin.FrameType.OP_FRAME))
        where = f"in {Path(urdf).name}" if urdf else "in the model"
        raise ScenarioError(scenario, key, f"no such frame {where}; its frames: {names}", name)
    return model.getFrameId(name)
