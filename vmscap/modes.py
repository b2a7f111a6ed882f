"""Modes of a flexible link: an Euler-Bernoulli beam clamped at its joint, carrying a mass and a
rotary inertia at its tip (thesis §4.2, eqs. 4.49-4.57, with M_D = 0).

In the dimensionless root x = beta l, with M = M_L / (rho l) and J = J_L / (rho l^3) (4.55; rho
the linear density, thesis inconsistency 4 in docs/thesis-notes.md), the frequency equation (4.56) is

    1 + cos x cosh x - M x (sin x cosh x - cos x sinh x) - J x^3 (sin x cosh x + cos x sinh x)
      + M J x^4 (1 - cos x cosh x) = 0.

Its terms grow like cosh x: divided by cosh x (1 + M x + J x^3 + M J x^4) it stays of order one,
so its sign changes on a fine grid bracket every root once (Brent then refines each). The natural
frequencies are omega = beta^2 sqrt(EI / rho); the mode shapes (4.53) with nu from the tip's
shear condition (4.54), mass-normalised by (4.57), int_0^l rho W^2 dx = 1; the modal stiffness is
K_jk = int_0^l EI W_j'' W_k'' dx (thesis inconsistency 2, docs/thesis-notes.md: the square of (4.64), (4.66)). The modes are
orthogonal in the inner product int rho W_j W_k dx + M_L W_j(l) W_k(l) + J_L W_j'(l) W_k'(l),
which the tests check.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

from .results import frozen_arrays

#: Grid points per pi of x on which sign changes bracket the roots (roots are ~pi apart or more).
GRID_PER_PI = 64
#: Gauss-Legendre nodes of the integrals over the beam.
QUADRATURE = 200


@dataclass(frozen=True)
class Beam:
    """A clamped link: length l (m), EI (N m^2), linear density rho (kg/m), tip mass M_L (kg) and
    tip rotary inertia J_L (kg m^2)."""

    length: float
    flexural_rigidity: float
    linear_density: float
    tip_mass: float = 0.0
    tip_inertia: float = 0.0

    @property
    def M(self) -> float:  # eq. (4.55)
        return self.tip_mass / (self.linear_density * self.length)

    @property
    def J(self) -> float:  # eq. (4.55)
        return self.tip_inertia / (self.linear_density * self.length**3)


def frequency_function(x, M: float, J: float):
    """The left side of (4.56) divided by cosh x (1 + M x + J x^3 + M J x^4): same roots, order one."""
    x = np.asarray(x, float)
    s, c, t, sech = np.sin(x), np.cos(x), np.tanh(x), 1.0 / np.cosh(x)
    value = (sech + c - M * x * (s - c * t) - J * x**3 * (s + c * t) + M * J * x**4 * (sech - c))
    return value / (1.0 + M * x + J * x**3 + M * J * x**4)


def roots(M: float, J: float, n: int) -> np.ndarray:
    """The first n positive roots x = beta l of (4.56), in increasing order."""
    from scipy.optimize import brentq

    found: list[float] = []
    hi = np.pi
    while len(found) < n:
        grid = np.linspace(hi - np.pi if found or hi > np.pi else 1e-9, hi, GRID_PER_PI + 1)
        with np.errstate(over="ignore", invalid="ignore"):  # told below, in one line
            values = frequency_function(grid, M, J)
        # roots come about pi apart; none that far, or a value beyond floating point: M or J have
        # left it (rho = 1e-300 searched for ever)
        if hi > (n + 64) * np.pi or not np.all(np.isfinite(values)):
            from .errors import UserError

            raise UserError(f"the frequency equation (4.56) has no {n} roots in floating point for tip ratios "
                            f"M = {M:.3g}, J = {J:.3g} (eq. 4.55): the link's density and the tip's mass are too far apart")
        for a, b, fa, fb in zip(grid, grid[1:], values, values[1:]):
            if fa == 0.0:
                found.append(float(a))
            elif fa * fb < 0:
                found.append(brentq(frequency_function, a, b, args=(M, J), xtol=1e-14, rtol=1e-15))
        hi += np.pi
    return np.array(sorted(found)[:n])


@dataclass(frozen=True, eq=False)
class Modes:
    """The first n modes of a beam: roots beta l, omega (rad/s), shape coefficients."""

    beam: Beam
    beta_l: np.ndarray
    nu: np.ndarray  # (4.54)
    scale: np.ndarray  # C of (4.53), from (4.57)

    def __post_init__(self):
        frozen_arrays(self)

    def to_dict(self) -> dict:
        return {"beta_l": self.beta_l.tolist(), "omega": self.omega.tolist(), "frequency_hz": self.frequency_hz.tolist(),
                "modal_stiffness": self.stiffness().tolist(), "tip_amplitude": self.tip_amplitude.tolist()}

    @property
    def beta(self) -> np.ndarray:
        return self.beta_l / self.beam.length

    @property
    def omega(self) -> np.ndarray:
        """omega_j = beta_j^2 sqrt(EI / rho), rad/s."""
        return self.beta**2 * np.sqrt(self.beam.flexural_rigidity / self.beam.linear_density)

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def shape(self, x, derivative: int = 0) -> np.ndarray:
        """W_j^(derivative)(x) for every mode j: (n, len(x)), eq. (4.53)."""
        x = np.atleast_1d(np.asarray(x, float))
        b = self.beta[:, None]
        bx = b * x[None, :]
        # derivatives of cos, cosh, sin, sinh cycle with period 4 (cosh, sinh with period 2)
        cos_cycle: list[Callable] = [np.cos, lambda z: -np.sin(z), lambda z: -np.cos(z), np.sin]
        sin_cycle: list[Callable] = [np.sin, np.cos, lambda z: -np.sin(z), lambda z: -np.cos(z)]
        cos_d = cos_cycle[derivative % 4](bx)
        sin_d = sin_cycle[derivative % 4](bx)
        cosh_d = (np.cosh if derivative % 2 == 0 else np.sinh)(bx)
        sinh_d = (np.sinh if derivative % 2 == 0 else np.cosh)(bx)
        nu = self.nu[:, None]
        return self.scale[:, None] * b**derivative * (cos_d - cosh_d + nu * (sin_d - sinh_d))

    @property
    def tip_amplitude(self) -> np.ndarray:
        """W_j(l): the tip deflection per unit modal coordinate."""
        return self.shape([self.beam.length])[:, 0]

    def integral(self, f) -> np.ndarray:
        """int_0^l f(x) dx by Gauss-Legendre, f returning (..., len(x))."""
        nodes, weights = np.polynomial.legendre.leggauss(QUADRATURE)
        half = self.beam.length / 2
        return f(half * (nodes + 1)) @ weights * half

    def stiffness(self) -> np.ndarray:
        """K_jk = int_0^l EI W_j'' W_k'' dx, (n, n)."""
        EI = self.beam.flexural_rigidity
        return self.integral(lambda x: EI * self.shape(x, 2)[:, None, :] * self.shape(x, 2)[None, :, :])

    def mass(self, boundary: bool = True) -> np.ndarray:
        """int_0^l rho W_j W_k dx, plus the tip mass and inertia terms if `boundary`: (n, n)."""
        rho = self.beam.linear_density
        out = self.integral(lambda x: rho * self.shape(x)[:, None, :] * self.shape(x)[None, :, :])
        if boundary:
            W, dW = self.tip_amplitude, self.shape([self.beam.length], 1)[:, 0]
            out = out + self.beam.tip_mass * np.outer(W, W) + self.beam.tip_inertia * np.outer(dW, dW)
        return out


def modes(beam: Beam, n: int = 1) -> Modes:
    """The first n clamped-mass modes of a beam, mass-normalised (4.57)."""
    x = roots(beam.M, beam.J, n)
    s, c, sh, ch = np.sin(x), np.cos(x), np.sinh(x), np.cosh(x)
    nu = (s - sh + beam.M * x * (c - ch)) / (c + ch - beam.M * x * (s - sh))  # eq. (4.54)
    unit = Modes(beam, x, nu, np.ones(n))
    norm = np.sqrt(np.diag(unit.mass(boundary=False)))
    return Modes(beam, x, nu, 1.0 / norm)


def link_beams(vms, satellite, flexible) -> list[Beam]:
    """Each arm link of a rigid VMS as a clamped beam with the boundary data of the captured arm,
    eqs. (4.51)-(4.52) with M_D = 0: link 1 carries link 2 and the satellite at its tip
    (M_L1 = m2 + m_O, J_L1 = I_2 + I_O + m_O l2^2), link 2 the satellite (M_L2 = m_O, J_L2 = I_O)."""
    links = vms.arm_links()
    if len(links) != 2:
        from .errors import UserError

        raise UserError(f"{vms.built.urdf}: flexible links need the thesis's two-link arm, this one has {len(links)}")
    (l1, _, _), (l2, m2, I2) = links
    mO, IO = satellite.mass, satellite.inertia_z
    tips = [(m2 + mO, I2 + IO + mO * l2**2), (mO, IO)]
    return [Beam(length, flexible.per_link("flexural_rigidity", i), flexible.per_link("linear_density", i), *tip)
            for i, (length, tip) in enumerate(zip((l1, l2), tips))]
