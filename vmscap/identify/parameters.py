"""What a fit seeks, as an object: the satellite's parameters theta and how a scenario holds them.

- `MassAndTwist`: the satellite's mass, its shape known (the inertia tensor scales with the mass),
  and its pre-impact twist -- the thesis's question, (m, x_O-dot, y_O-dot, theta_O-dot) in the plane,
  (m, v, omega) in space.
- `InertiaAndTwist`: the 10 inertial parameters (Pinocchio's dynamic parameters: m, m c, the
  inertia about the body origin; the dynamics are linear in them) and the twist, in space.

Each says which theta are physical, the scale that makes the fit's steps comparable, and how to
make one scenario or a batch of cases (`batch.Cases`) of many thetas.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..batch import Cases
from ..inertia import PARAMETER_NAMES, BodyInertia

#: The fit's own simulations. In the plane their error (~1e-8 rad on the joints) is far below what a
#: 1e-4 change of the mass moves them (~1e-5 rad), and they cost half the scenario's default 1e-10;
#: in space the sensitivities to the products of inertia are smaller and need tighter ones.
PLANE_TOLERANCES = {"rtol": 1e-7, "atol": 1e-9}
SPACE_TOLERANCES = {"rtol": 1e-9, "atol": 1e-11}


def _twist_scale(scenario, twist: np.ndarray) -> np.ndarray:
    """Velocity units for the fit: the linear speed (at least a floor: a satellite "at rest" still
    gets a unit), and the spin as the rate that gives that speed at the satellite's size (the
    plane: its contact radius)."""
    n = 2 if scenario.kinematics.planar else 3
    floor = 1e-3 if scenario.kinematics.planar else 0.05
    speed = max(float(np.linalg.norm(twist[:n])), floor)
    return np.array([speed] * n + [speed / body_size(scenario)] * (len(twist) - n))


def body_size(scenario) -> float:
    """A length of the satellite: the plane's contact radius, or sqrt(I / m) of its largest moment."""
    if scenario.kinematics.planar:
        return float(scenario.satellite.radius)
    inertia = scenario.satellite.inertia
    return float(np.sqrt(np.max(np.linalg.eigvalsh(inertia.rotational)) / inertia.mass))


@dataclass(frozen=True)
class MassAndTwist:
    """theta = (m, twist): the satellite's mass (shape known) and its pre-impact world-axis twist."""

    twist_names: tuple[str, ...]
    tolerances: dict

    @classmethod
    def of(cls, scenario) -> "MassAndTwist":
        kin = scenario.kinematics
        return cls(kin.satellite_twist_names, PLANE_TOLERANCES if kin.planar else SPACE_TOLERANCES)

    @property
    def names(self) -> tuple[str, ...]:
        return ("mass", *self.twist_names)

    @property
    def twist(self) -> slice:
        return slice(1, None)

    @property
    def inertial(self) -> tuple[int, ...]:
        return (0,)

    def valid(self, theta) -> bool:
        return bool(theta[0] > 0 and np.all(np.isfinite(theta)))

    def scenario(self, base, theta):
        return base.trial_satellite(mass=float(theta[0]), velocity=np.asarray(theta[1:], float))

    def cases(self, base, thetas, guess_mass) -> Cases:
        return Cases.of(base, velocity=thetas[:, 1:], mass=thetas[:, 0], guess_mass=guess_mass, n=len(thetas))

    def start(self, base, guess_mass: float, twist=None) -> np.ndarray:
        twist = np.zeros(base.kinematics.twist_size) if twist is None else np.asarray(twist, float)
        return np.concatenate([[guess_mass], twist])

    def scale(self, base, theta0) -> np.ndarray:
        return np.concatenate([[theta0[0]], _twist_scale(base, np.asarray(theta0[1:]))])

    def inertia(self, base, theta) -> BodyInertia:
        return base.satellite.inertia.scaled_to(float(theta[0]))

    def inertia_jacobian(self, base, theta) -> np.ndarray:
        """d pi / d m (10, 1): the dynamic parameters of the scaled shape are linear in the mass."""
        return (base.satellite.inertia.scaled_to(float(theta[0])).dynamic_parameters() / theta[0])[:, None]


@dataclass(frozen=True)
class InertiaAndTwist:
    """theta = (10 dynamic parameters, twist): the satellite's whole inertia and its twist."""

    twist_names: tuple[str, ...]
    tolerances: dict

    @classmethod
    def of(cls, scenario) -> "InertiaAndTwist":
        return cls(scenario.kinematics.satellite_twist_names, SPACE_TOLERANCES)

    @property
    def names(self) -> tuple[str, ...]:
        return (*PARAMETER_NAMES, *self.twist_names)

    @property
    def twist(self) -> slice:
        return slice(10, None)

    @property
    def inertial(self) -> tuple[int, ...]:
        return tuple(range(10))

    def valid(self, theta) -> bool:
        # a step may pass through inertias no rigid body has (the triangle inequality broken on
        # the way): the dynamics are defined there, and walling them off strands the fit in
        # another valley; the result's physicality is reported instead
        return bool(np.all(np.isfinite(theta)) and theta[0] > 0)

    def scenario(self, base, theta):
        return base.trial_satellite(inertia=BodyInertia.from_dynamic_parameters(theta[:10]),
                                   velocity=np.asarray(theta[10:], float))

    def cases(self, base, thetas, guess_mass) -> Cases:
        return Cases.of(base, velocity=thetas[:, 10:], inertia=thetas[:, :10], guess_mass=guess_mass, n=len(thetas))

    def start(self, base, guess_mass: float, twist=None) -> np.ndarray:
        twist = np.zeros(6) if twist is None else np.asarray(twist, float)
        return np.concatenate([base.satellite.inertia.scaled_to(guess_mass).dynamic_parameters(), twist])

    def scale(self, base, theta0) -> np.ndarray:
        m = theta0[0]
        size = float(np.sqrt(np.max(np.abs(theta0[4:10])) / m))  # a body's size, from its inertia
        return np.array([m, *(m * size,) * 3, *(m * size**2,) * 6, *_twist_scale(base, np.asarray(theta0[10:]))])

    def inertia(self, base, theta) -> BodyInertia:
        return BodyInertia.from_dynamic_parameters(theta[:10])

    def inertia_jacobian(self, base, theta) -> np.ndarray:
        """d pi / d theta_inertial (10, 10): theta holds the dynamic parameters themselves."""
        return np.eye(10)


PARAMETRISATIONS: dict[str, type[MassAndTwist] | type[InertiaAndTwist]] = {"mass": MassAndTwist,
                                                                          "inertia": InertiaAndTwist}
