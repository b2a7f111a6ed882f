"""The derivatives of the forward dynamics that an implicit integrator's Jacobian needs.

`ElasticMultibody` is a `Multibody` with joint springs (the segments and tip-lumped flexible links)
that also answers d q-ddot / d q and d q-ddot / d q-dot from Pinocchio's `computeABADerivatives`:
q-ddot = ABA(q, q-dot, tau - K q - D q-dot), so the springs add -M^-1 K and -M^-1 D to ABA's
derivatives at fixed joint force (M^-1 comes with them). `reduced.Reduced` answers the same for the
assumed modes' reduced coordinates.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from .engine import Multibody


def symmetric(upper: np.ndarray) -> np.ndarray:
    """The symmetric matrix of which Pinocchio filled the upper triangle (its M^-1)."""
    return np.triu(upper) + np.triu(upper, 1).T


class ElasticMultibody(Multibody):
    """A `Multibody` whose springs' derivatives enter the forward dynamics' derivatives."""

    def forward_dynamics_derivatives(self, q, v, tau):
        """(q-ddot, d q-ddot/d q, d q-ddot/d q-dot, M^-1) at fixed tau, springs included."""
        q, v, tau = np.asarray(q, float), np.asarray(v, float), np.asarray(tau, float)
        pin.computeABADerivatives(self._model, self._data, q, v, tau + self.spring_force(q, v))
        Minv = symmetric(self._data.Minv)
        da_dq = self._data.ddq_dq - Minv * self._K[None, :]
        da_dv = self._data.ddq_dv - Minv * self._D[None, :]
        return self._data.ddq.copy(), da_dq, da_dv, Minv
