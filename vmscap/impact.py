"""Impact maps: the velocities just after the satellite hits the end-effector.

Positions do not change during the impact (the thesis's assumption 1, §4); only velocities jump.
Three capture models, all evaluated on the combined model q = (q_vms, q_sat) of `engine.System`:

- ``pinv``: the thesis's map, eqs. (4.9)-(4.11), exactly as written, in the plane only. The
  satellite's velocity is the minimum-norm solution psi-dot = J_O^+ J p-dot of "the contact points
  move together". J_O mixes metres and radians, so this map does not conserve momentum (the
  thesis's inconsistency 1, docs/thesis-notes.md); it reproduces the thesis's numbers.
- ``weld``: a rigid grasp. End-effector and contact frame end with equal twists (three
  constraints in the plane, six in space).
- ``hinge``: a point contact that transmits no moment (the thesis's assumption 2): equal point
  velocities (two constraints in the plane, three in space); the satellite keeps its spin.

``weld`` and ``hinge`` solve M (v+ - v-) = J_c^T lambda, J_c v+ = -e J_c v- with Pinocchio's
`impulseDynamics`, J_c the relative world-aligned Jacobian of the two frames: momentum is conserved
exactly, and kinetic energy is lost for e < 1 and kept for e = 1.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .engine import System
from .errors import NearSingularWarning
from .results import frozen_arrays, plain

#: Condition numbers above this draw a NearSingularWarning.
SINGULAR_CONDITION = 1e8


class BeforeAfter(NamedTuple):
    """A quantity just before and just after the impact (a number or an array)."""
    before: float | np.ndarray
    after: float | np.ndarray


@dataclass(frozen=True, eq=False)
class ImpactResult:
    """Velocities across the impact, the impulse, and what is conserved or lost.

    Velocities follow vmscap's one convention: a body's velocity is the world-axis twist of its
    frame's origin (the plane's (x-dot, y-dot, theta-dot), space's (v, omega)); the VMS's is its
    base's twist followed by the arm's joint rates (in the plane: p-dot). `velocity_before` and
    `velocity` are the combined model's generalized velocities (Pinocchio's: a free-flyer's LOCAL)
    for computing on. `impulse` acts on the VMS at the end-effector (the satellite gets its
    opposite), world axes: (F_x, F_y) for ``pinv`` and a planar ``hinge``, (F_x, F_y, M_z) for a
    planar ``weld``, F (3) or (F, M) (6) in space; N s and N m s. Momenta are about the world origin,
    in the world frame, as 3-vectors.
    """

    capture: str
    restitution: float
    vms_position: np.ndarray
    satellite_position: np.ndarray
    vms_velocity_before: np.ndarray
    satellite_velocity_before: np.ndarray
    vms_velocity: np.ndarray
    satellite_velocity: np.ndarray
    impulse: np.ndarray
    kinetic_energy: BeforeAfter
    linear_momentum: BeforeAfter
    angular_momentum: BeforeAfter
    velocity_before: np.ndarray
    velocity: np.ndarray

    def __post_init__(self):
        frozen_arrays(self)

    @property
    def energy_loss(self) -> float:
        """Kinetic energy the impact dissipates (J): before minus after."""
        return float(self.kinetic_energy.before - self.kinetic_energy.after)

    def to_dict(self) -> dict:
        """The `vmscap impact --json` object (world-axis twists, momenta before and after)."""
        pair = lambda ba: {"before": plain(ba.before), "after": plain(ba.after)}  # noqa: E731
        return {
            "capture": self.capture,
            "restitution": self.restitution,
            "vms_position": plain(self.vms_position),
            "satellite_position": plain(self.satellite_position),
            "vms_velocity_before": plain(self.vms_velocity_before),
            "satellite_velocity_before": plain(self.satellite_velocity_before),
            "vms_velocity": plain(self.vms_velocity),
            "satellite_velocity": plain(self.satellite_velocity),
            "impulse": plain(self.impulse),
            "kinetic_energy": pair(self.kinetic_energy),
            "energy_loss": self.energy_loss,
            "linear_momentum": pair(self.linear_momentum),
            "angular_momentum": pair(self.angular_momentum),
        }


def pinv_map(system: System, q, v) -> tuple[np.ndarray, np.ndarray]:
    """The thesis's plastic impact, eqs. (4.9)-(4.11): post-impact v and the impulse on the VMS.

    G p-dot_f = H with G = M + J^T J_O^+T M_O J_O^+ J, H = M p-dot_i + J^T J_O^+T M_O psi-dot_i, then
    psi-dot_f = J_O^+ J p-dot_f (4.9). The impulse is F = -J_O^+T M_O (psi-dot_f - psi-dot_i), from (4.5).
    """
    n = system.n_vms
    M_all = system.mass_matrix(q)
    M, M_O = M_all[:n, :n], M_all[n:, n:]
    J = system.frame_jacobian(system.ee_frame, q, rows=(0, 1))[:, :n]
    J_O = system.frame_jacobian(system.contact_frame, q, rows=(0, 1))[:, n:]
    pdot_i, psidot_i = system.split(v)
    P = np.linalg.pinv(J_O) @ J  # psi-dot = P p-dot, eq. (4.9)
    G = M + P.T @ M_O @ P
    H = M @ pdot_i + P.T @ M_O @ psidot_i
    pdot_f = np.linalg.solve(G, H)  # eq. (4.10)
    psidot_f = P @ pdot_f
    impulse = -np.linalg.pinv(J_O).T @ M_O @ (psidot_f - psidot_i)
    return np.concatenate([pdot_f, psidot_f]), impulse


def constrained_map(system: System, q, v, capture: str, restitution: float) -> tuple[np.ndarray, np.ndarray]:
    """Impulsive constraint between end-effector and contact frames (weld or hinge), by Pinocchio."""
    J_c = system.constraint_jacobian(q, system.kinematics.constrained[capture])
    return system.impulse_dynamics(q, v, J_c, restitution)


def impact(system: System, q, v, capture: str = "weld", restitution: float = 0.0) -> ImpactResult:
    """Apply a capture model at the combined configuration q to the velocities v (generalized)."""
    kin = system.kinematics
    if capture not in kin.captures:
        raise ValueError(f"capture model {capture!r} in the {kin.name}: expected one of {', '.join(kin.captures)}")
    if not 0.0 <= restitution <= 1.0:
        raise ValueError(f"restitution must lie in [0, 1], got {restitution}")
    if capture == "pinv" and restitution != 0.0:
        raise ValueError("the thesis's pinv map is plastic: restitution must be 0")
    q, v = np.asarray(q, float), np.asarray(v, float)
    _warn_if_singular(system, q, capture)
    if capture == "pinv":
        v_after, impulse = pinv_map(system, q, v)
    else:
        v_after, impulse = constrained_map(system, q, v, capture, restitution)
    q_vms, q_sat = system.split_configuration(q)
    w_before, w_after = system.world_velocity(q, v), system.world_velocity(q, v_after)
    lin_b, ang_b = system.momentum(q, v)
    lin_a, ang_a = system.momentum(q, v_after)
    return ImpactResult(
        capture=capture,
        restitution=float(restitution),
        vms_position=q_vms,
        satellite_position=q_sat,
        vms_velocity_before=system.split(w_before)[0],
        satellite_velocity_before=system.split(w_before)[1],
        vms_velocity=system.split(w_after)[0],
        satellite_velocity=system.split(w_after)[1],
        impulse=impulse,
        kinetic_energy=BeforeAfter(system.kinetic_energy(q, v), system.kinetic_energy(q, v_after)),
        linear_momentum=BeforeAfter(lin_b, lin_a),
        angular_momentum=BeforeAfter(ang_b, ang_a),
        velocity_before=v,
        velocity=v_after,
    )


def _warn_if_singular(system: System, q, capture: str) -> None:
    """Warn, with the condition number, when the arm's Jacobian (the joints after the base) or the
    impact's constraint Jacobian is close to rank-deficient."""
    kin = system.kinematics
    rows = (0, 1) if kin.planar else kin.twist_rows
    J_arm = system.frame_jacobian(system.ee_frame, q, rows=rows)[:, system.base_v.stop:system.n_vms]
    checks = [("the arm's end-effector Jacobian", J_arm)]
    if capture in kin.constrained:
        checks.append(("the capture's constraint Jacobian", system.constraint_jacobian(q, kin.constrained[capture])))
    for what, J in checks:
        if J.size and min(J.shape) > 0:
            cond = np.linalg.cond(J)
            if not cond < SINGULAR_CONDITION:
                warnings.warn(f"near-singular configuration: {what} has condition number {cond:.3g}; "
                              "small errors in the data move the results a lot", NearSingularWarning, stacklevel=3)
