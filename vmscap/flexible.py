"""Flexible arm links (thesis §4.2-4.3): the rigid VMS's URDF rewritten with elastic coordinates.

Three models, all plain URDFs (text that any URDF tool loads; springs ride along in `<spring
stiffness=... damping=.../>` elements, which URDF parsers ignore and `segments.springs` reads back):

``assumed-modes`` (the thesis's eqs. 4.44-4.47, 4.61, 4.65 with the beam's distributed inertia): n
clamped-mass modes per link (`vmscap.modes`) on a fine segments chain. Each link is N rigid pieces
(`segments`), and the pieces' relative angles follow the mode shapes: at the spring between pieces
i-1 and i, theta_i = sum_j [W_j'(i l/N) - W_j'((i-1) l/N)] Q_j, the slopes' differences at the
cells' boundaries (clamp at 0, tip at l, the springs at the cells' centres), so that the pieces'
angles are the beam's slopes W'(i l/N) and the tip body turns with the tip's slope W'(l). The map
from the modal coordinates to the chain's angles is constant (`vmscap.reduced`): the reduced model
is exactly Lagrangian, its mass matrix the chain's, projected, and it converges to the continuous
assumed-modes model (with the coupling of the deflection with the rigid motion through int rho W dx
and int rho x W dx, and the rotation of the sections) as N grows. The coordinate of mode j of link k
is its tip deflection w_kj = W_j(l) Q_j (metres, named `w{k}_{j}`), its spring K_jj / W_j(l)^2 so
that the elastic energy is (4.61), 1/2 sum K_jj Q_j^2. For users the model is also written as one
URDF (`Rewritten.urdf`): each spring joint split into n coaxial joints that `<mimic>` the modal
coordinates, which sit on massless prismatic joints carrying the springs (Pinocchio loads it with
`mimic=True`; its CRBA of it equals the projection, a test checks).

``tip-lumped`` (the model of the thesis's single mode, kept to compare): at the link's tip, n
prismatic joints along the link's local y carry w_kj, with the same springs; every body beyond the
tip is displaced with the deflection but not turned (null rotation, the E matrix 4.46), and the
beam's modal mass is a point mass 1 / W_j(l)^2 at the tip (4.57), taken out of the rod so that the
rigid inertia stays the URDF's. It leaves out the beam's distributed coupling with the rigid
motion and the sections' rotation, and a higher mode's small tip amplitude makes its lumped mass
exceed the link: one mode on the thesis's link 1.

``segments``: each link as N rigid pieces with springs EI / dl at their centres (`vmscap.segments`),
the link's URDF mass spread evenly; it needs no mode shapes and converges to the continuum, but
its frequencies grow as N^2 (an integrator for stiff models, `vmscap.stiff`).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .errors import UserError
from .reduction import Reduction

AXIS_Y = "0 1 0"


def _child(element: ET.Element, tag: str) -> ET.Element:
    """A required child element (the URDF check has seen it exist)."""
    child = element.find(tag)
    if child is None:
        raise UserError(f"<{element.tag} name={element.get('name')!r}>: missing <{tag}>")
    return child


def _origin_x(joint: ET.Element) -> np.ndarray:
    origin = joint.find("origin")
    xyz = [0.0, 0.0, 0.0] if origin is None else [float(v) for v in origin.get("xyz", "0 0 0").split()]
    return np.array(xyz)


def _set_origin(joint: ET.Element, xyz) -> None:
    origin = joint.find("origin")
    if origin is None:
        origin = ET.SubElement(joint, "origin")
    origin.set("xyz", " ".join(f"{float(v)!r}" for v in xyz))


def _inertial(link: ET.Element):
    """(mass, com (3,), I_zz about the com) of a planar link's <inertial>."""
    inertial = link.find("inertial")
    if inertial is None:
        return 0.0, np.zeros(3), 0.0
    origin = inertial.find("origin")
    com = np.zeros(3) if origin is None else np.array([float(v) for v in origin.get("xyz", "0 0 0").split()])
    mass = float(_child(inertial, "mass").get("value", 0.0))
    izz = float(_child(inertial, "inertia").get("izz", 0.0))
    return mass, com, izz


def _write_inertial(link: ET.Element, mass: float, com, izz: float) -> None:
    for old in link.findall("inertial"):
        link.remove(old)
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(f"{float(v)!r}" for v in com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{float(mass)!r}")
    ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy=f"{float(izz)!r}", iyz="0", izz=f"{float(izz)!r}")
    link.insert(0, inertial)


def _joint(name, kind, parent, child, xyz, axis="0 0 1", spring=None, mimic=None) -> ET.Element:
    joint = ET.Element("joint", name=name, type=kind)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=" ".join(f"{float(v)!r}" for v in xyz), rpy="0 0 0")
    if kind != "fixed":
        ET.SubElement(joint, "axis", xyz=axis)
        ET.SubElement(joint, "limit", lower="-1e6", upper="1e6", effort="1e9", velocity="1e9")
    if spring is not None:
        ET.SubElement(joint, "spring", stiffness=f"{float(spring[0])!r}", damping=f"{float(spring[1])!r}")
    if mimic is not None:
        ET.SubElement(joint, "mimic", joint=mimic[0], multiplier=f"{float(mimic[1])!r}", offset="0")
    return joint


def _point(name: str, mass: float) -> ET.Element:
    link = ET.Element("link", name=name)
    _write_inertial(link, mass, (0.0, 0.0, 0.0), 0.0)
    return link


def _rod(name: str, mass: float, length: float, radius: float = 0.05) -> ET.Element:
    link = ET.Element("link", name=name)
    _write_inertial(link, mass, (length / 2, 0.0, 0.0), mass * length**2 / 12)
    visual = ET.SubElement(link, "visual")
    ET.SubElement(visual, "origin", xyz=f"{float(length) / 2!r} 0 0", rpy=f"0 {math.pi / 2!r} 0")
    geometry = ET.SubElement(visual, "geometry")
    ET.SubElement(geometry, "cylinder", radius=f"{float(radius)!r}", length=f"{float(length)!r}")
    return link


class _Urdf:
    """The rigid VMS's URDF as a tree of links and joints, for rewriting."""

    def __init__(self, path: Path):
        self.path = path
        self.root = ET.parse(path).getroot()
        for mesh in self.root.iter("mesh"):  # the text is loaded from memory: meshes by absolute path
            name = mesh.get("filename", "")
            if name and not name.startswith(("package://", "file://", "/")):
                mesh.set("filename", str((path.parent / name).resolve()))
        self.links = {link.get("name"): link for link in self.root.findall("link")}
        self.joints = self.root.findall("joint")

    def children(self, link: str) -> list[ET.Element]:
        return [j for j in self.joints if _child(j, "parent").get("link") == link]

    def arm_links(self, ee_link: str) -> list[str]:
        """The links of the revolute joints between the base (the third movable joint's child) and
        the end-effector, from the base outwards."""
        chain, link = [], ee_link
        while True:
            joint = next((j for j in self.joints if _child(j, "child").get("link") == link), None)
            if joint is None:
                break
            chain.append((joint, link))
            link = str(_child(joint, "parent").get("link"))
        chain.reverse()
        movable = [(j, c) for j, c in chain if j.get("type") != "fixed"]
        return [c for j, c in movable[3:]]

    def text(self) -> str:
        return '<?xml version="1.0"?>\n' + ET.tostring(self.root, encoding="unicode") + "\n"


def link_length(urdf: _Urdf, link: str) -> float:
    """The distance from a link's joint to its child joint (the next link's or the end-effector's)."""
    kids = urdf.children(link)
    if len(kids) != 1:
        raise UserError(f"{urdf.path}: flexible link {link!r} must have exactly one child joint, it has {len(kids)}")
    return float(np.linalg.norm(_origin_x(kids[0])))


class Rewritten(NamedTuple):
    """A flexible VMS: `text` the URDF Pinocchio loads, `elastic` the elastic coordinates' names,
    `springs` {coordinate: (stiffness, damping)}, `urdf` the model as one plain URDF for users
    (`text` but for assumed-modes), and for assumed-modes `entries`, the constant map from the
    modal coordinates to the chain's angles: {(chain joint, modal coordinate): coefficient}."""

    text: str
    elastic: list[str]
    springs: dict
    urdf: str
    entries: dict | None = None


def flexible_urdf(path: Path, ee_link: str, spec, mode_sets=None) -> Rewritten:
    """The VMS with flexible arm links. mode_sets: per arm link, the `modes.Modes` of the
    assumed-modes and tip-lumped models (unused for segments)."""
    from .segments import springs

    if spec.model == "assumed-modes":
        chain, mimic = (_rewrite(path, ee_link, spec, mode_sets, form) for form in ("chain", "mimic"))
        return Rewritten(chain[0], chain[1], springs(mimic[0]), mimic[0], chain[2])
    text, names, _ = _rewrite(path, ee_link, spec, mode_sets, spec.model)
    return Rewritten(text, names, springs(text), text)


def _rewrite(path: Path, ee_link: str, spec, mode_sets, form: str) -> tuple[str, list[str], dict]:
    """The URDF text in one form (tip-lumped, segments, or assumed-modes as a springless chain or a
    mimic URDF), the elastic coordinates and the chain's map."""
    urdf = _Urdf(path)
    arm = urdf.arm_links(ee_link)
    names: list[str] = []
    entries: dict = {}
    for i, link_name in enumerate(arm):
        link = urdf.links[link_name]
        length = link_length(urdf, link_name)
        (child_joint,) = urdf.children(link_name)
        EI = spec.per_link("flexural_rigidity", i)
        if form == "tip-lumped":
            names += _tip_lumped(urdf, link, i + 1, length, child_joint, mode_sets[i], spec.damping_ratio)
        elif form == "segments":
            names += _segments(urdf, link, i + 1, length, child_joint, EI, spec.segments, spec.damping_ratio)
        else:
            modal, link_entries = _modal_chain(urdf, link, i + 1, length, child_joint, mode_sets[i], spec,
                                               mimic=form == "mimic")
            names += modal
            entries.update(link_entries)
    return urdf.text(), names, entries


def piece_angles(modes, n: int) -> np.ndarray:
    """(n, modes) relative angles of the n spring joints of a link per unit modal tip deflection
    w_j = W_j(l) Q_j: [W_j'(i l/n) - W_j'((i-1) l/n)] / W_j(l), i = 1..n (see the module's docstring)."""
    slopes = modes.shape(np.linspace(0.0, modes.beam.length, n + 1), 1) / modes.tip_amplitude[:, None]
    return np.diff(slopes, axis=1).T


def _modal_springs(modes, zeta: float):
    """Per mode: (stiffness K_jj / W_j(l)^2 on w_j = W_j(l) Q_j, so that 1/2 k w^2 = (4.61); damping
    for the ratio zeta in the mode)."""
    k = np.diag(modes.stiffness()) / modes.tip_amplitude**2
    return [(float(kj), float(2 * zeta / wj * kj)) for kj, wj in zip(k, modes.omega)]


def _modal_chain(urdf: _Urdf, link: ET.Element, k: int, length: float, child_joint, modes, spec, mimic: bool):
    """Link k as a segments chain following its modes: the springless chain and its map, or (mimic)
    the chain's joints split into coaxial joints mimicking massless prismatic modal joints."""
    n_pieces = spec.segments
    names = [f"w{k}_{j}" for j in range(1, len(modes.omega) + 1)]
    angles = piece_angles(modes, n_pieces)
    pieces = _segments(urdf, link, k, length, child_joint, None, n_pieces, 0.0, springs=False,
                       mimic=(names, angles) if mimic else None)
    if mimic:
        # the modal joints first among the link's children: urdfdom visits them in name order and
        # Pinocchio needs a mimicked joint before its mimics ("w1_1" < "w1_s001_1")
        for name, spring in zip(names, _modal_springs(modes, spec.damping_ratio)):
            body = f"{link.get('name')}_{name}"
            urdf.root.append(ET.Element("link", name=body))
            urdf.root.append(_joint(name, "prismatic", link.get("name"), body, (length, 0.0, 0.0), AXIS_Y, spring))
    entries = {(piece, name): float(angles[i, j]) for i, piece in enumerate(pieces) for j, name in enumerate(names)}
    return names, entries


def _tip_lumped(urdf: _Urdf, link: ET.Element, k: int, length: float, child_joint, modes, zeta) -> list[str]:
    mass, com, izz = _inertial(link)
    W = modes.tip_amplitude
    point = 1.0 / W**2  # modal mass at the tip: 1/2 m w-dot^2 = 1/2 Q-dot^2
    tip = np.array([length, 0.0, 0.0])
    m_rod = mass - point.sum()
    if m_rod <= 0:
        raise UserError(f"{urdf.path}: link {link.get('name')!r} is lighter ({mass:g} kg) than its modes' "
                        f"tip masses ({point.sum():.4g} kg): the tip-lumped model takes fewer modes; "
                        "model = \"assumed-modes\" takes any number")
    first = mass * com - point.sum() * tip
    c_rod = first / m_rod
    i_origin = izz + mass * (com[0] ** 2 + com[1] ** 2) - point.sum() * length**2
    i_rod = i_origin - m_rod * (c_rod[0] ** 2 + c_rod[1] ** 2)
    _write_inertial(link, m_rod, c_rod, i_rod)
    parent, names = link.get("name"), []
    for j, (m_j, spring) in enumerate(zip(point, _modal_springs(modes, zeta)), start=1):
        name = f"w{k}_{j}"
        body = f"{link.get('name')}_tip{j}"
        urdf.root.append(_point(body, float(m_j)))
        urdf.root.append(_joint(name, "prismatic", parent, body, tip if j == 1 else (0, 0, 0), AXIS_Y, spring))
        parent = body
        names.append(name)
    _child(child_joint, "parent").set("link", str(parent))
    _set_origin(child_joint, _origin_x(child_joint) - tip)
    return names


def _segments(urdf: _Urdf, link: ET.Element, k: int, length: float, child_joint, EI, n: int, zeta,
              springs: bool = True, mimic=None) -> list[str]:
    """Link k as n pieces (`segments.segment_pieces`) with springs EI / dl; returns the spring joints'
    names. springs=False: no springs (the assumed-modes chain); mimic = (modal joint names, angles
    (n, modes)): each spring joint written as coaxial joints mimicking the modal joints."""
    from .modes import Beam, modes
    from .segments import segment_pieces

    mass, _, _ = _inertial(link)
    rho = mass / length  # the link's own mass, spread evenly
    name = link.get("name")
    spring = None
    if springs:
        omega1 = modes(Beam(length, EI, rho), 1).omega[0]  # stiffness-proportional damping: zeta at mode 1
        stiffness = EI * n / length  # EI / dl
        spring = (stiffness, 2 * zeta / omega1 * stiffness)
    _write_inertial(link, rho * length / (2 * n), (length / (4 * n), 0.0, 0.0), rho * (length / (2 * n)) ** 3 / 12)
    for visual in link.findall("visual"):
        link.remove(visual)
    parent, names = name, []
    for j, (piece, offset) in enumerate(segment_pieces(length, n), start=1):
        body = f"{name}_seg{j}"
        joint = f"flex{k}_{j}"
        if mimic is not None:  # n coaxial joints, massless between them, the last carrying the piece
            modal, angles = mimic
            for m, primary in enumerate(modal):
                hub = body if m == len(modal) - 1 else f"{body}_{primary}"
                urdf.root.append(_rod(body, rho * piece, piece) if hub == body else ET.Element("link", name=hub))
                urdf.root.append(_joint(f"w{k}_s{j:03d}_{m + 1}", "revolute", parent, hub, (offset if m == 0 else 0, 0, 0),
                                        mimic=(primary, angles[j - 1, m])))
                parent = hub
        else:
            urdf.root.append(_rod(body, rho * piece, piece))
            urdf.root.append(_joint(joint, "revolute", parent, body, (offset, 0, 0), spring=spring))
            parent = body
        names.append(joint)
    _child(child_joint, "parent").set("link", str(parent))
    _set_origin(child_joint, _origin_x(child_joint) - np.array([length - length / (2 * n), 0.0, 0.0]))
    return names


def modal_reduction(full_names, entries: dict):
    """The `reduced.Reduction` of an assumed-modes chain: each link's modal coordinates take the
    place of its chain joints (x_b, y_b, theta0, q1, w1_1..w1_n, q2, w2_1..w2_n), the rigid joints
    pass through."""
    chain: dict = {}
    for joint, modal in entries:
        chain.setdefault(joint, []).append(modal)
    names: list[str] = []
    for name in full_names:
        names += [m for m in chain.get(name, [name]) if m not in names]
    return Reduction.from_entries(full_names, names, entries)
