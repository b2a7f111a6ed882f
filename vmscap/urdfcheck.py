"""A URDF checked before Pinocchio's C++ parser sees it: its structure, its inertias, and every
file it makes vmscap open, resolved as Pinocchio resolves it.

Why here and not after the parser: urdfdom and Pinocchio recurse over the kinematic tree, so a
link with two parents (a loop) or a chain a few thousand links deep overflows the C stack
(a segfault: exit 139 and nothing printed), and loading the geometry of N links grows like N^3
(a 10 000-link URDF does not finish). And a mesh is opened by the parser itself (coal's assimp
loader reads every visual mesh) and later by the replay (meshcat embeds its bytes in the HTML):
the confinement has to hold on the path those open, before they open it.

What is checked:
- XML: well formed, UTF-8, no DTD (an entity is expanded by Python's parser and not by urdfdom's
  tinyxml2, so the two would see different file names), element nesting at most MAX_NESTING;
  names are taken as written, namespaces ignored, as tinyxml2 does: `<robot xmlns="urn:x">` is a
  robot, `<x:mesh>` is no mesh, for urdfdom and here alike.
- Structure: one <robot>; link and joint names unique; every joint's parent and child a known link;
  no link the child of two joints; one root; every link reachable from it (no loop); at most
  MAX_LINKS links and a depth of at most `max_depth()`.
- Inertias: in every <inertial>, the mass finite and >= 0 (massless frames, as example-robot-data's
  panda has, are fine; a negative mass is an error naming the link), the inertia entries finite and
  the tensor positive semi-definite.
- Files: each <mesh filename> of a visual or collision geometry (the element urdfdom reads: the
  first child of <geometry>) and each <texture filename>, resolved with Pinocchio 4.1's rules
  (`resolve`): regular files, within the size cap of `vmscap.safeio`, of a format vmscap displays
  (.dae, .obj, .stl: assimp picks its importer by the extension, and those three follow no external
  buffers), inside the allowed roots after every symlink. What a mesh itself references is checked
  the same way: an OBJ's `mtllib` (assimp opens it), a Collada file's <init_from> images (meshcat
  embeds them in the HTML).
`check_geometry` checks a built GeometryModel's mesh paths again, the ones Pinocchio actually
produced: what is displayed is what was checked.
"""

from __future__ import annotations

import math
import os
import resource
from dataclasses import dataclass
from pathlib import Path
from xml.etree import ElementTree
from xml.parsers import expat

import numpy as np

from .errors import UserError
from .paths import inside
from .safeio import check_input, read_input, shown

#: The most links a URDF may have: the geometry of 1000 links loads in ~0.5 s (3000: ~12 s; the
#: time grows like N^3). The thesis's VMS has 7, a flexible one with 20 segments per link ~50.
MAX_LINKS = 1000
#: The deepest element nesting accepted (a URDF needs 6; tinyxml2 recurses on nesting too).
MAX_NESTING = 64
#: Formats of mesh files: what meshcat displays and what assimp reads without following external
#: references.
MESH_FORMATS = (".dae", ".obj", ".stl")
_COLLADA = "{http://www.collada.org/2005/11/COLLADASchema}"


def max_depth() -> int:
    """The deepest kinematic chain accepted: urdfdom and Pinocchio recurse once per link, ~2.5 kB
    of C stack each (a chain of 4000 links overflows an 8 MB stack): a quarter of the stack's
    room, and at most 1000."""
    soft, _ = resource.getrlimit(resource.RLIMIT_STACK)
    stack = 8 << 20 if soft in (resource.RLIM_INFINITY, -1) or soft <= 0 else soft
    return int(max(16, min(1000, stack // (10 << 10))))


@dataclass(frozen=True)
class CheckedUrdf:
    """A URDF that passed `check_urdf`: its text (hand this to Pinocchio, not the path: the file
    read and the file checked are then the same) and the files it makes vmscap open."""

    text: str
    files: tuple[Path, ...]
    links: int
    depth: int


class _Element:
    __slots__ = ("tag", "attrib", "children", "line")

    def __init__(self, tag, attrib, line):
        self.tag, self.attrib, self.children, self.line = tag, attrib, [], line

    def find(self, tag):
        return next((c for c in self.children if c.tag == tag), None)

    def findall(self, tag):
        return [c for c in self.children if c.tag == tag]

    def iter(self, tag):
        stack = [self]
        while stack:
            node = stack.pop()
            if node.tag == tag:
                yield node
            stack.extend(reversed(node.children))


def parse_xml(data: bytes, where: str) -> _Element:
    """The XML document as written (tinyxml2's view: qualified names literal, no namespaces)."""

    def fail(message):
        raise UserError(f"{where}: {message}")

    parser = expat.ParserCreate(encoding="utf-8")  # urdfdom reads UTF-8 whatever the declaration says
    root: list[_Element] = []
    stack: list[_Element] = []

    def start(tag, attrs):
        if len(stack) >= MAX_NESTING:
            fail(f"line {parser.CurrentLineNumber}: elements nested more than {MAX_NESTING} deep")
        node = _Element(tag, attrs, parser.CurrentLineNumber)
        (stack[-1].children if stack else root).append(node)
        stack.append(node)

    def doctype(*_):
        fail(f"line {parser.CurrentLineNumber}: a DOCTYPE (entity definitions) is not accepted in a URDF")

    parser.StartElementHandler = start
    parser.EndElementHandler = lambda tag: stack.pop()
    parser.StartDoctypeDeclHandler = doctype
    parser.EntityDeclHandler = doctype
    try:
        parser.Parse(data, True)
    except expat.ExpatError as exc:
        fail(f"not well-formed XML ({expat.errors.messages.get(exc.code, exc)} at line {exc.lineno}, "
             f"column {exc.offset})")
    if not root:
        fail("no XML element")
    return root[0]


# --- resolution of resource names: Pinocchio 4.1's rules --------------------------------------


def ros_package_dirs(environ=None) -> list[str]:
    """The package folders Pinocchio appends to the ones it is given (its `rosPaths()`): each
    ROS_PACKAGE_PATH entry and the folder above it, each AMENT_PREFIX_PATH entry's `share` (and the
    one above's), then the parent of any of those holding a package.xml. Entries are kept as
    strings, empty ones too: Pinocchio joins them with "/" as text (an empty entry makes
    `package://etc/x` the absolute /etc/x)."""
    environ = os.environ if environ is None else environ

    def entries(name):
        value = environ.get(name)
        if value is None:
            return []
        out = []
        for item in value.split(":"):
            out += [item, item + "/.."]
        return out

    raw = entries("ROS_PACKAGE_PATH") + [p + "/share" for p in entries("AMENT_PREFIX_PATH")]
    dirs = []
    for item in raw:
        dirs.append(item)
        if os.path.exists(os.path.join(item, "package.xml")):
            dirs.append(item + "/..")
    return dirs


def resolve(name: str, package_dirs) -> str | None:
    """The path Pinocchio opens for a resource name (its `retrieveResourcePath`), or None if it
    finds none: `package://` and `model://` look up `dir/rest` in each package folder, the first
    that exists; `file://rest` is `rest` as written (relative to the current folder when it is
    relative); another scheme is an error; a name with no scheme is searched like a package path
    when relative, itself when absolute."""
    pos = name.find("://")
    if pos >= 0:
        scheme, rest = name[:pos], name[pos + 3:]
        if scheme == "file":
            return rest
        if scheme not in ("package", "model"):
            raise ValueError(f"scheme {scheme!r} is not handled by Pinocchio")
        return next((f"{d}/{rest}" for d in package_dirs if os.path.exists(f"{d}/{rest}")), None)
    if os.path.isabs(name):
        return name
    return next((f"{d}/{name}" for d in package_dirs if os.path.exists(f"{d}/{name}")), None)


# --- the check ------------------------------------------------------------------------------


def check_urdf(source, what: str, allowed_roots, package_dirs=(), *, base: Path | None = None,
               label: str | None = None) -> CheckedUrdf:
    """Check a URDF (a Path, read with `safeio.read_input`, or its text as a str) before any parser sees it;
    return its text and the resolved files it references. `allowed_roots`: folders the files may
    lie in; the URDF's own folder (or `base`, for a text) is added. `package_dirs`: the ones vmscap
    passes to Pinocchio (the environment's are added, as Pinocchio adds them). `label`: how the
    messages name a text (default: "the {what} URDF"). Every problem is a one-line UserError."""
    if isinstance(source, (str, bytes)):
        text = source.decode("utf-8") if isinstance(source, bytes) else source
        where = label or f"the {what} URDF"
        folder = Path(base) if base is not None else None
    else:
        path = Path(source)
        text = read_input(path, "URDF")
        where = f"{shown(path)}: cannot load the {what} URDF"
        folder = path.resolve().parent
    roots = tuple(allowed_roots) + ((folder.resolve(),) if folder is not None else ())
    robot = parse_xml(text.encode("utf-8"), where)
    if robot.tag != "robot":
        raise UserError(f"{where}: the root element is <{robot.tag[:40]}>, expected <robot>")
    links, depth = _check_structure(robot, where)
    _check_inertias(robot, where)
    dirs = [*map(str, package_dirs), *ros_package_dirs()]
    files = _check_files(robot, where, what, roots, dirs)
    return CheckedUrdf(text, tuple(files), links, depth)


def _name(node: _Element, where: str, kind: str) -> str:
    name = node.attrib.get("name")
    if not name:
        raise UserError(f"{where}: line {node.line}: a <{kind}> without a name")
    return name


def _check_structure(robot: _Element, where: str) -> tuple[int, int]:
    links: dict[str, _Element] = {}
    for node in robot.findall("link"):
        name = _name(node, where, "link")
        if name in links:
            raise UserError(f"{where}: line {node.line}: link {name!r} is defined twice")
        links[name] = node
        if len(links) > MAX_LINKS:
            raise UserError(f"{where}: more than {MAX_LINKS} links: refused (loading the geometry of N links "
                            "takes time growing like N^3)")
    if not links:
        raise UserError(f"{where}: no <link>")
    parent_of: dict[str, tuple[str, str]] = {}  # child link -> (parent link, joint)
    children: dict[str, list[str]] = {name: [] for name in links}
    joints = set()
    for node in robot.findall("joint"):
        name = _name(node, where, "joint")
        if name in joints:
            raise UserError(f"{where}: line {node.line}: joint {name!r} is defined twice")
        joints.add(name)
        ends = {}
        for end in ("parent", "child"):
            element = node.find(end)
            link = None if element is None else element.attrib.get("link")
            if not link:
                raise UserError(f"{where}: line {node.line}: joint {name!r} has no <{end} link=...>")
            if link not in links:
                raise UserError(f"{where}: line {node.line}: joint {name!r}: {end} link {link!r} is not defined")
            ends[end] = link
        parent, child = ends["parent"], ends["child"]
        if child in parent_of:
            raise UserError(f"{where}: line {node.line}: joint {name!r}: link {child!r} is already the child of "
                            f"joint {parent_of[child][1]!r}: a link has one parent (a loop is not a tree)")
        if parent == child:
            raise UserError(f"{where}: line {node.line}: joint {name!r} joins link {child!r} to itself")
        parent_of[child] = (parent, name)
        children[parent].append(child)
    roots = [name for name in links if name not in parent_of]
    if len(roots) != 1:
        if not roots:
            raise UserError(f"{where}: every link is some joint's child: no root link (a loop)")
        raise UserError(f"{where}: {len(roots)} root links ({', '.join(map(repr, roots[:4]))}): expected one tree")
    # depth of every link from the root, iteratively (the point is not to recurse)
    depth = {roots[0]: 0}
    queue = [roots[0]]
    limit = max_depth()
    for link in queue:
        for child in children[link]:
            depth[child] = depth[link] + 1
            if depth[child] > limit:
                raise UserError(f"{where}: the chain to link {child!r} is more than {limit} links deep: refused "
                                "(the URDF parser recurses once per link)")
            queue.append(child)
    if len(depth) != len(links):
        stray = next(name for name in links if name not in depth)
        raise UserError(f"{where}: link {stray!r} is not reachable from the root {roots[0]!r}: its joints make a loop")
    return len(links), max(depth.values())


def _number(text, where, what):
    try:
        value = float(text)
    except (TypeError, ValueError):
        raise UserError(f"{where}: {what} = {str(text)[:40]!r}: expected a number") from None
    if not math.isfinite(value):
        raise UserError(f"{where}: {what} = {str(text)[:40]!r}: expected a finite number")
    return value


def _check_inertias(robot: _Element, where: str) -> None:
    for link in robot.findall("link"):
        inertial = link.find("inertial")
        if inertial is None:
            continue
        name = link.attrib["name"]
        mass = inertial.find("mass")
        if mass is None:
            raise UserError(f"{where}: link {name!r}: <inertial> has no <mass>")
        m = _number(mass.attrib.get("value"), where, f"link {name!r} mass")
        if m < 0:
            raise UserError(f"{where}: link {name!r}: mass = {m:g}: a mass is >= 0")
        tensor = inertial.find("inertia")
        if tensor is None:
            continue
        keys = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
        values = {k: _number(tensor.attrib.get(k, "0"), where, f"link {name!r} inertia {k}") for k in keys}
        I = np.array([[values["ixx"], values["ixy"], values["ixz"]], [values["ixy"], values["iyy"], values["iyz"]],
                      [values["ixz"], values["iyz"], values["izz"]]])
        scale = float(np.max(np.abs(I)))
        if scale and float(np.min(np.linalg.eigvalsh(I))) < -1e-9 * scale:
            raise UserError(f"{where}: link {name!r}: the inertia tensor (ixx {values['ixx']:g}, iyy {values['iyy']:g}, "
                            f"izz {values['izz']:g}, ...) is not positive semi-definite")


def _references(robot: _Element):
    """(kind, name) of every file name urdfdom hands Pinocchio: the mesh of each visual and
    collision geometry (urdfdom reads the first child of <geometry>) and every texture."""
    for link in robot.findall("link"):
        for kind in ("visual", "collision"):
            for element in link.findall(kind):
                geometry = element.find("geometry")
                shape = geometry.children[0] if geometry is not None and geometry.children else None
                if shape is not None and shape.tag == "mesh":
                    yield "mesh", shape.attrib.get("filename", ""), shape.line
    for texture in robot.iter("texture"):
        name = texture.attrib.get("filename", "")
        if name:  # Pinocchio looks up only a non-empty texture name
            yield "texture", name, texture.line


def _check_files(robot, where: str, what: str, roots, package_dirs) -> list[Path]:
    files = []
    for kind, name, line in _references(robot):
        label = f"{where}: line {line}: {kind} filename = {_quote(name)}"
        try:
            resolved = resolve(name, package_dirs)
        except ValueError as exc:
            raise UserError(f"{label}: {exc}") from None
        if resolved is None:
            if kind == "texture":  # Pinocchio keeps an empty texture path: nothing is opened
                continue
            raise UserError(f"{label}: no such file beside the URDF or in the package folders "
                            "(ROS_PACKAGE_PATH, AMENT_PREFIX_PATH)")
        files += check_file(resolved, label, roots, kind)
    return files


def _quote(name: str) -> str:
    text = repr(name)
    return text if len(text) <= 120 else text[:100] + "..." + text[-15:]


def check_file(resolved: str, label: str, roots, kind: str = "mesh") -> list[Path]:
    """A file Pinocchio, assimp or meshcat opens (a path relative to the current folder as the
    opener sees it): inside the roots after symlinks, a regular file within its cap, of a mesh
    format vmscap reads; then what it references. Returns it and those."""
    path = Path(os.path.abspath(resolved))
    real = path.resolve()
    if not inside(real, roots):
        raise UserError(f"{label}: resolves to {shown(real)}, outside the URDF's and the scenario's folders, "
                        "vmscap's models, the robot-data packages and --allow-path: refused")
    suffix = path.suffix.lower()  # the opener's name decides the format (assimp's importer, meshcat's loader)
    if kind == "mesh" and suffix not in MESH_FORMATS:
        raise UserError(f"{label}: {'a ' + path.suffix if path.suffix else 'an extension-less'} file: vmscap "
                        f"reads meshes in {', '.join(MESH_FORMATS)}")
    try:
        check_input(real, kind)
    except UserError as exc:
        raise UserError(f"{label}: {exc}") from None
    found = [real]
    if kind == "mesh" and suffix == ".obj":
        found += _obj_materials(real, label, roots)
    elif kind == "mesh" and suffix == ".dae":
        found += _dae_images(real, label, roots)
    return found


def _obj_materials(obj: Path, label: str, roots) -> list[Path]:
    """assimp opens an OBJ's `mtllib` files: beside the OBJ, or the name as written."""
    found = []
    for number, line in enumerate(read_input(obj, "mesh", binary=True).decode("utf-8", "replace").splitlines(), 1):
        words = line.strip().split(None, 1)
        if len(words) == 2 and words[0] == "mtllib":
            for candidate in dict.fromkeys((str(obj.parent / words[1].strip()), words[1].strip())):
                if os.path.lexists(candidate):
                    found += check_file(candidate, f"{label}: {obj.name} line {number}: mtllib", roots, "texture")
    return found


def _dae_images(dae: Path, label: str, roots) -> list[Path]:
    """meshcat reads a Collada file's <library_images> <init_from> files into the replay
    (relative to the file's folder): each must pass `check_file` too."""
    try:
        tree = ElementTree.fromstring(read_input(dae, "mesh", binary=True))
    except ElementTree.ParseError as exc:
        raise UserError(f"{label}: {dae.name} is not well-formed XML ({exc})") from None
    library = tree.find(f"{_COLLADA}library_images")
    found: list[Path] = []
    if library is None:
        return found
    for element in library.iter():
        if "init_from" in element.tag and element.text:
            image = Path(element.text)
            image = image if image.is_absolute() else dae.parent / image
            if os.path.lexists(image):
                found += check_file(str(image), f"{label}: {dae.name}: image {_quote(element.text)}", roots, "texture")
    return found


def check_geometry(geometry, roots, where: str) -> None:
    """The mesh files of a built GeometryModel, the paths Pinocchio produced and meshcat opens
    (a relative one from the current folder), checked as `check_file` checks them."""
    try:
        import coal
    except ImportError:  # pragma: no cover - Pinocchio before 3.4 names it hppfcl
        import hppfcl as coal
    for obj in geometry.geometryObjects:
        if isinstance(obj.geometry, coal.ShapeBase) or not obj.meshPath:
            continue  # a primitive: its meshPath is a tag such as "BOX"
        check_file(obj.meshPath, f"{where}: geometry {obj.name!r}", roots)
