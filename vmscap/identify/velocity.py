"""Velocity retrieval, eqs. (5.24)-(5.25): the satellite's velocity before the impact from the
VMS's velocity after it and the retrieved mass, with what the data can and cannot tell.

Every impact map is linear in the velocities: p-dot_f = T psi-dot_i + T_p p-dot_i. (5.24) inverts
it. Only the measured channels of p-dot_f are known, and T may be rank-deficient there: the thesis's
pinv map depends on psi-dot_i only through J_O M_O psi-dot_i (two numbers), so one direction of
psi-dot_i -- almost exactly the satellite's spin -- leaves no trace. vmscap finds such directions
from the singular values of T on the measured rows, reports the component that carries each one as
not observable (no number), and resolves the rest by the thesis's own assumption (§5.3): that
component is zero. The coupling says how much each reported component would move per unit of the
unobservable one.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..impact import impact
from ..kinematics import PLANE

#: The plane's velocity components (the thesis's methods are planar).
COMPONENTS = PLANE.satellite_twist_names
#: Singular values below this fraction of the largest count as zero.
RANK_TOLERANCE = 1e-8
#: A null direction's weights within this fraction of its largest tie for carrying it (`carriers`).
TIE = 0.9


@dataclass(frozen=True)
class VelocityEstimate:
    values: tuple[float | None, ...]
    std: tuple[float | None, ...]
    observable: dict
    note: str = ""
    coupling: dict = field(default_factory=dict)  # reported component -> shift per unit of the hidden one

    def to_dict(self) -> dict:
        return {"satellite_velocity": list(self.values), "satellite_velocity_std": list(self.std),
                "observable": dict(self.observable), "velocity_note": self.note,
                "velocity_coupling": dict(self.coupling)}


def impact_matrix(scenario, mass: float, capture: str) -> np.ndarray:
    """T (n, 3): p-dot_f for unit pre-impact satellite velocities, the VMS at rest."""
    sc = scenario.with_satellite(mass=mass)
    n = sc.vms.nv
    cols = []
    for e in np.eye(3):
        v = np.concatenate([np.zeros(n), sc.satellite.local_velocity(sc.psi0, e)])
        cols.append(impact(sc.system, sc.q0, v, capture).velocity[:n])
    return np.column_stack(cols)


def hidden_directions(T: np.ndarray, scale: np.ndarray) -> np.ndarray:
    """Null directions (columns, in physical units) of T with columns scaled by `scale`."""
    U, s, Vt = np.linalg.svd(T * scale, full_matrices=True)
    rank = int(np.sum(s > RANK_TOLERANCE * s[0])) if s.size and s[0] > 0 else 0
    null = Vt[rank:].T
    return null * scale[:, None]


def carriers(null: np.ndarray) -> list[int]:
    """For each null direction (a column), the component that carries it most (its largest weight,
    the components already taken left out): the ones to report as not observable. Weights within
    TIE of the largest tie, and a tie goes to the last component (the spin before a translation,
    the twist before the inertia): a hinge held by an exact controller hides y_O-dot + r
    theta_O-dot, equal weights, and round-off is no way to choose; the thesis assumes the spin
    zero (§5.3)."""
    hidden: list[int] = []
    for k in range(null.shape[1]):
        v = np.abs(null[:, k])
        v[hidden] = 0.0
        top = float(np.max(v))
        hidden.append(int(np.flatnonzero(v >= TIE * top)[-1]) if top > 0 else int(np.argmax(v)))
    return hidden


def resolve(design: np.ndarray, rhs: np.ndarray, cov_rhs: np.ndarray | None, null: np.ndarray, why: str):
    """Least-squares solution of design x = rhs with one component fixed at 0 per hidden direction."""
    hidden = carriers(null)
    free = [i for i in range(design.shape[1]) if i not in hidden]
    values: list[float | None] = [None] * design.shape[1]
    std: list[float | None] = [None] * design.shape[1]
    coupling = {}
    if free:
        D = design[:, free]
        x, *_ = np.linalg.lstsq(D, rhs, rcond=None)
        P = np.linalg.pinv(D)
        cov = P @ cov_rhs @ P.T if cov_rhs is not None else None
        for j, i in enumerate(free):
            values[i] = float(x[j])
            std[i] = None if cov is None else float(np.sqrt(max(cov[j, j], 0.0)))
        for h in hidden:
            shift = -P @ design[:, h]
            for j, i in enumerate(free):
                if abs(shift[j]) > 0:
                    coupling[f"{COMPONENTS[i]} per {COMPONENTS[h]}"] = float(shift[j])
    observable = {COMPONENTS[i]: i not in hidden for i in range(len(COMPONENTS))}
    note = ""
    if hidden:
        names = ", ".join(COMPONENTS[h] for h in hidden)
        note = (f"{names} not observable: {why}; the other components assume {names} = 0 (the thesis, §5.3) "
                "and shift by velocity_coupling per unit of it")
    return VelocityEstimate(tuple(values), tuple(std), observable, note, coupling)


def retrieve_velocity(scenario, mass: float, capture: str, rates: dict[str, float],
                      rate_std: dict[str, float] | None = None) -> VelocityEstimate:
    """psi-dot_i from the post-impact rates of the measured VMS coordinates, eq. (5.24)-(5.25)."""
    names = scenario.vms.coordinate_names
    rows = [names.index(n) for n in rates]
    T = impact_matrix(scenario, mass, capture)[rows]
    rhs = np.array(list(rates.values()))
    cov = None if rate_std is None else np.diag([rate_std[n] ** 2 for n in rates])
    scale = np.array([1.0, 1.0, scenario.satellite.radius])  # spin as rim speed: comparable units
    why = (f"the {capture} impact of this configuration maps the satellite's velocity onto "
           f"{np.linalg.matrix_rank(T * scale, tol=RANK_TOLERANCE * np.linalg.norm(T * scale, 2))} "
           f"independent combinations of the measured rates ({', '.join(rates)})")
    return resolve(T, rhs, cov, hidden_directions(T, scale), why)
