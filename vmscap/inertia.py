"""A rigid body's inertia as plain data: mass, centre of mass, rotational inertia about it.

The satellite's inertia is what identification seeks and what scenarios override; it flows
between modules as this value, not as a Pinocchio object. Its 10 dynamic parameters are
Pinocchio's order (`pin.Inertia.toDynamicParameters`): m, m c, and the rotational inertia about the
body frame's origin (Ixx, Ixy, Iyy, Ixz, Iyz, Izz); the dynamics are linear in them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PARAMETER_NAMES = ("m", "mc_x", "mc_y", "mc_z", "I_xx", "I_xy", "I_yy", "I_xz", "I_yz", "I_zz")
_UPPER = ((0, 0), (0, 1), (1, 1), (0, 2), (1, 2), (2, 2))


@dataclass(frozen=True, eq=False)
class BodyInertia:
    """mass (kg), com (3,) in the body frame (m), rotational (3, 3) about the com in body axes (kg m^2)."""

    mass: float
    com: np.ndarray
    rotational: np.ndarray

    def __post_init__(self):
        for name in ("com", "rotational"):
            array = np.array(getattr(self, name), float)
            array.setflags(write=False)
            object.__setattr__(self, name, array)
        object.__setattr__(self, "mass", float(self.mass))

    def scaled_to(self, mass: float) -> "BodyInertia":
        """The same shape (centre of mass, inertia per kg) at another mass."""
        return BodyInertia(mass, self.com, self.rotational * (mass / self.mass))

    def about_origin(self) -> np.ndarray:
        """The rotational inertia about the body frame's origin (parallel axes)."""
        c = self.com
        return self.rotational + self.mass * (float(c @ c) * np.eye(3) - np.outer(c, c))

    def dynamic_parameters(self) -> np.ndarray:
        """(m, m c, I_origin upper triangle in Pinocchio's order): (10,)."""
        I = self.about_origin()
        return np.array([self.mass, *(self.mass * self.com), *(I[i, j] for i, j in _UPPER)])

    @classmethod
    def from_dynamic_parameters(cls, theta) -> "BodyInertia":
        """The body of 10 dynamic parameters (m, m c, the inertia about the frame's origin): the
        inverse of `dynamic_parameters`."""
        theta = np.asarray(theta, float)
        m = float(theta[0])
        c = theta[1:4] / m
        I = np.empty((3, 3))
        for value, (i, j) in zip(theta[4:10], _UPPER):
            I[i, j] = I[j, i] = value
        return cls(m, c, I - m * (float(c @ c) * np.eye(3) - np.outer(c, c)))

    def is_physical(self, tolerance: float = 1e-9) -> bool:
        """Mass > 0, rotational inertia positive definite and within the triangle inequality."""
        if not (np.isfinite(self.mass) and self.mass > 0 and np.all(np.isfinite(self.rotational))):
            return False
        eig = np.linalg.eigvalsh(0.5 * (self.rotational + self.rotational.T))
        return bool(eig[0] > 0 and eig[2] <= eig[0] + eig[1] + tolerance * eig[2])

    def to_dict(self) -> dict:
        """JSON-ready: mass, centre of mass and the inertia about it."""
        return {"mass": self.mass, "center_of_mass": self.com.tolist(), "inertia": self.rotational.tolist()}
