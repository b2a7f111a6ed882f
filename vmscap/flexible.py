"""Flexible arm links (thesis §4.2-4.3): the rigid VMS's URDF rewritten with elastic coordinates.

Two models, both plain URDFs (text that any URDF tool loads; springs ride along in `<spring
stiffness=... damping=.../>` elements, which URDF parsers ignore and `segments.springs` reads back):

``assumed-modes`` (the thesis, eqs. 4.45-4.47, 4.61, 4.65): n clamped-mass modes per link. At the
link's tip, n prismatic joints along the link's local y carry the tip deflection w = sum_j W_j(l)
Q_j, one joint per mode (coordinate w_ij = W_j(l) Q_j, metres, named `w{link}_{mode}`), with the
spring K_jj / W_j(l)^2 so that the elastic energy is (4.61), 1/2 sum K_jj Q_j^2. Kinetic energy: the
link's rigid rod (the URDF's, unchanged in total), every body beyond the tip displaced with the
deflection (link 2 and the captured satellite ride on link 1's deflected tip: the downstream bodies'
exact kinematics of (4.46)-(4.47)), and the beam's own modal mass as a point mass 1 / W_j(l)^2 at
the tip on each mode's joint, so that its vibration energy is 1/2 Q_j-dot^2 (the mass
normalisation 4.57), taken out of the rod so that the rigid inertia stays the URDF's. What this
leaves out: the beam's distributed deflection couples with the link's rigid motion through
int rho W dx and int rho x W dx, here lumped at the tip, and the rotation of the deflected sections
(null rotation, as the thesis's E matrix 4.46).

``segments``: each link as N rigid pieces with springs EI / dl at their centres (`vmscap.segments`),
the link's URDF mass spread evenly; it needs no mode shapes and converges to the continuum.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from .errors import UserError

AXIS_Y = "0 1 0"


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
    mass = float(inertial.find("mass").get("value"))
    izz = float(inertial.find("inertia").get("izz", 0.0))
    return mass, com, izz


def _write_inertial(link: ET.Element, mass: float, com, izz: float) -> None:
    for old in link.findall("inertial"):
        link.remove(old)
    inertial = ET.Element("inertial")
    ET.SubElement(inertial, "origin", xyz=" ".join(f"{float(v)!r}" for v in com), rpy="0 0 0")
    ET.SubElement(inertial, "mass", value=f"{float(mass)!r}")
    ET.SubElement(inertial, "inertia", ixx="0", ixy="0", ixz="0", iyy=f"{float(izz)!r}", iyz="0", izz=f"{float(izz)!r}")
    link.insert(0, inertial)


def _joint(name, kind, parent, child, xyz, axis="0 0 1", spring=None) -> ET.Element:
    joint = ET.Element("joint", name=name, type=kind)
    ET.SubElement(joint, "parent", link=parent)
    ET.SubElement(joint, "child", link=child)
    ET.SubElement(joint, "origin", xyz=" ".join(f"{float(v)!r}" for v in xyz), rpy="0 0 0")
    if kind != "fixed":
        ET.SubElement(joint, "axis", xyz=axis)
        ET.SubElement(joint, "limit", lower="-1e6", upper="1e6", effort="1e9", velocity="1e9")
    if spring is not None:
        ET.SubElement(joint, "spring", stiffness=f"{float(spring[0])!r}", damping=f"{float(spring[1])!r}")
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
        return [j for j in self.joints if j.find("parent").get("link") == link]

    def arm_links(self, ee_link: str) -> list[str]:
        """The links of the revolute joints between the base (the third movable joint's child) and
        the end-effector, from the base outwards."""
        chain, link = [], ee_link
        while True:
            joint = next((j for j in self.joints if j.find("child").get("link") == link), None)
            if joint is None:
                break
            chain.append((joint, link))
            link = joint.find("parent").get("link")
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


def flexible_urdf(path: Path, ee_link: str, spec, mode_sets=None) -> tuple[str, list[str]]:
    """The URDF text of the VMS with flexible arm links, and the names of the elastic coordinates.
    mode_sets: per arm link, the `modes.Modes` of the assumed-modes model (unused for segments)."""
    urdf = _Urdf(path)
    arm = urdf.arm_links(ee_link)
    names: list[str] = []
    for i, link_name in enumerate(arm):
        link = urdf.links[link_name]
        length = link_length(urdf, link_name)
        (child_joint,) = urdf.children(link_name)
        EI = spec.per_link("flexural_rigidity", i)
        if spec.model == "assumed-modes":
            names += _assumed_modes(urdf, link, i + 1, length, child_joint, mode_sets[i], spec.damping_ratio)
        else:
            names += _segments(urdf, link, i + 1, length, child_joint, EI, spec.segments, spec.damping_ratio)
    return urdf.text(), names


def _assumed_modes(urdf: _Urdf, link: ET.Element, k: int, length: float, child_joint, modes, zeta) -> list[str]:
    mass, com, izz = _inertial(link)
    W = modes.tip_amplitude
    point = 1.0 / W**2  # modal mass at the tip: 1/2 m w-dot^2 = 1/2 Q-dot^2
    K = np.diag(modes.stiffness())
    tip = np.array([length, 0.0, 0.0])
    m_rod = mass - point.sum()
    if m_rod <= 0:
        raise UserError(f"{urdf.path}: link {link.get('name')!r} is lighter ({mass:g} kg) than its modes' "
                        f"tip masses ({point.sum():.4g} kg): check flexible.linear_density")
    first = mass * com - point.sum() * tip
    c_rod = first / m_rod
    i_origin = izz + mass * (com[0] ** 2 + com[1] ** 2) - point.sum() * length**2
    i_rod = i_origin - m_rod * (c_rod[0] ** 2 + c_rod[1] ** 2)
    _write_inertial(link, m_rod, c_rod, i_rod)
    parent, names = link.get("name"), []
    for j, (m_j, k_j, w_j) in enumerate(zip(point, K / W**2, modes.omega), start=1):
        name = f"w{k}_{j}"
        body = f"{link.get('name')}_tip{j}"
        urdf.root.append(_point(body, float(m_j)))
        urdf.root.append(_joint(name, "prismatic", parent, body, tip if j == 1 else (0, 0, 0), AXIS_Y,
                                (float(k_j), float(2 * zeta / w_j * k_j))))  # damping ratio zeta in its mode
        parent = body
        names.append(name)
    child_joint.find("parent").set("link", parent)
    _set_origin(child_joint, _origin_x(child_joint) - tip)
    return names


def _segments(urdf: _Urdf, link: ET.Element, k: int, length: float, child_joint, EI, n: int, zeta) -> list[str]:
    from .modes import Beam, modes
    from .segments import segment_pieces

    mass, _, _ = _inertial(link)
    rho = mass / length  # the link's own mass, spread evenly
    omega1 = modes(Beam(length, EI, rho), 1).omega[0]  # stiffness-proportional damping: zeta at mode 1
    name = link.get("name")
    _write_inertial(link, rho * length / (2 * n), (length / (4 * n), 0.0, 0.0), rho * (length / (2 * n)) ** 3 / 12)
    for visual in link.findall("visual"):
        link.remove(visual)
    parent, names = name, []
    for j, (piece, offset) in enumerate(segment_pieces(length, n), start=1):
        body = f"{name}_seg{j}"
        urdf.root.append(_rod(body, rho * piece, piece))
        stiffness = EI * n / length  # EI / dl
        urdf.root.append(_joint(f"flex{k}_{j}", "revolute", parent, body, (offset, 0, 0),
                                spring=(stiffness, 2 * zeta / omega1 * stiffness)))
        parent = body
        names.append(f"flex{k}_{j}")
    child_joint.find("parent").set("link", parent)
    _set_origin(child_joint, _origin_x(child_joint) - np.array([length - length / (2 * n), 0.0, 0.0]))
    return names
