"""Flexible links discretised: each link as rigid segments joined by revolute joints with
torsional springs, written as a plain URDF (thesis §4.2; the issue's "segments" model).

A beam of length l, flexural rigidity EI and linear density rho is cut into N pieces of length
dl = l / N; the springs sit at the pieces' centres, x_i = (i - 1/2) dl, each k = EI / dl (the
bending moment EI w'' acting over a length dl turns the next body by w' dl). Between springs are
uniform rods (mass rho dl, inertia rho dl^3 / 12 about their centre), half a piece at each end: the
first rides on the link's own joint (or the clamp), the last ends at the tip. Springs at the
centres make the frequencies converge to the continuum's (4.56) at second order in 1 / N (springs
at the pieces' ends would give first order: the clamp's half piece would be missing); the tests
measure it. URDF has no springs: each spring joint holds its stiffness in a `<spring stiffness=...>`
element, which URDF parsers ignore and `springs` reads back.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

LIMIT = '<limit lower="-1e6" upper="1e6" effort="1e9" velocity="1e9"/>'


def _rod(name: str, mass: float, length: float) -> str:
    com, izz = length / 2, mass * length**2 / 12
    return (f'<link name="{name}"><inertial><origin xyz="{com!r} 0 0"/><mass value="{mass!r}"/>'
            f'<inertia ixx="0" ixy="0" ixz="0" iyy="{izz!r}" iyz="0" izz="{izz!r}"/></inertial></link>')


def _joint(name: str, parent: str, child: str, x: float, stiffness: float | None = None, kind="revolute") -> str:
    spring = "" if stiffness is None else f'<spring stiffness="{stiffness!r}"/>'
    axis = "" if kind == "fixed" else f'<axis xyz="0 0 1"/>{LIMIT}'
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{x!r} 0 0"/>{axis}{spring}</joint>')


def segment_pieces(length: float, n: int) -> list[tuple[float, float]]:
    """After the first half piece (on the link's joint): (length, spring position in the body
    before) of each of the n bodies the springs carry, the last a half piece ending at the tip."""
    dl = length / n
    return [(dl if j < n else dl / 2, dl / 2 if j == 1 else dl) for j in range(1, n + 1)]


def segment_chain(prefix: str, parent: str, joint: str, joint_x: float, length: float, EI: float, rho: float,
                  n: int, joint_kind: str = "revolute") -> tuple[list[str], str, float]:
    """URDF elements of one link in n pieces: the link's own joint `joint` (at joint_x along the
    parent's x, of `joint_kind`) carries the first half piece, the spring joints `{prefix}_flex1..n`
    the rest. Returns the elements, the last body's name and where the link's end lies in it."""
    dl = length / n
    parts = [_rod(f"{prefix}_seg0", rho * dl / 2, dl / 2), _joint(joint, parent, f"{prefix}_seg0", joint_x, kind=joint_kind)]
    for i, (piece, offset) in enumerate(segment_pieces(length, n), start=1):
        seg = f"{prefix}_seg{i}"
        parts.append(_rod(seg, rho * piece, piece))
        parts.append(_joint(f"{prefix}_flex{i}", f"{prefix}_seg{i - 1}", seg, offset, EI / dl))
    return parts, f"{prefix}_seg{n}", dl / 2


def clamped_link_urdf(length: float, EI: float, rho: float, n: int, tip_mass: float = 0.0,
                      tip_inertia: float = 0.0) -> str:
    """One link clamped at x = 0, with a tip mass and rotary inertia at x = l."""
    parts = ['<link name="clamp"/>']
    chain, last, end = segment_chain("link", "clamp", "clamp_fixed", 0.0, length, EI, rho, n, joint_kind="fixed")
    parts += chain
    parts.append(f'<link name="tip"><inertial><origin xyz="0 0 0"/><mass value="{max(tip_mass, 1e-12)!r}"/>'
                 f'<inertia ixx="0" ixy="0" ixz="0" iyy="{tip_inertia!r}" iyz="0" izz="{tip_inertia!r}"/></inertial></link>')
    parts.append(_joint("tip_fixed", last, "tip", end, kind="fixed"))
    return '<?xml version="1.0"?>\n<robot name="clamped_link">' + "".join(parts) + "</robot>\n"


def springs(urdf_text: str) -> dict[str, tuple[float, float]]:
    """joint name -> (stiffness, damping) of every spring joint of a URDF."""
    out = {}
    for joint in ET.fromstring(urdf_text).iter("joint"):
        spring = joint.find("spring")
        if spring is not None:
            out[str(joint.get("name"))] = (float(spring.get("stiffness", 0.0)), float(spring.get("damping", 0.0)))
    return out


def natural_frequencies(urdf_text: str, count: int) -> np.ndarray:
    """The lowest natural frequencies (rad/s) of a segments URDF about its straight configuration:
    K phi = omega^2 M phi with M from Pinocchio's CRBA and K the springs."""
    import pinocchio as pin
    from scipy.linalg import eigh

    model = pin.buildModelFromXML(urdf_text)
    M = pin.crba(model, model.createData(), pin.neutral(model))
    stiffness = springs(urdf_text)
    K = np.diag([stiffness.get(model.names[j], (0.0, 0.0))[0] for j in range(1, model.njoints)])
    w2 = eigh(K, M, eigvals_only=True)
    return np.sqrt(np.clip(np.sort(w2), 0.0, None))[:count]


def observed_order(errors, segments) -> float:
    """The convergence order p of errors ~ C N^-p, fitted on log-log axes."""
    return float(-np.polyfit(np.log(segments), np.log(errors), 1)[0])

