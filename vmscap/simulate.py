"""Integration of the post-capture motion, and its sampling into a `Trajectory`.

The right-hand side is the post-capture model's forward dynamics q-ddot = M^-1 (tau - C) with the
configuration rate q-dot = T(q) v (v itself but for quaternions: a free-flyer, a ball joint);
the integrator is the error-controlled DOP853 of `rk` (8th order: smooth motion, and tight
tolerances make the conservation checks meaningful). Quaternions are normalised when sampled.
"""

from __future__ import annotations

import math
from typing import Callable

import numpy as np

from .engine import System
from .errors import SimulationError
from .impact import ImpactResult
from .rk import StepFailure, dop853
from .trajectory import Trajectory, energy_and_momenta

#: tau(t, q, v) -> generalized forces on the post-capture coordinates
TorqueLaw = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

#: Right-hand sides one integration may evaluate, at least, and per simulated second: a smooth 10 s
#: rigid capture needs a few hundred, flexible links vibrating at ~80 rad/s a few thousand a
#: second; far more means the motion runs away (an unstable closed loop, a satellite whirling
#: ever faster).
MAX_EVALUATIONS = 200_000
MAX_EVALUATIONS_PER_SECOND = 20_000


def evaluation_budget(duration: float) -> int:
    return int(max(MAX_EVALUATIONS, MAX_EVALUATIONS_PER_SECOND * duration))


class _RunAway(Exception):
    def __init__(self, t, x):
        self.t, self.x = t, x


def time_grid(duration: float, output_step: float) -> np.ndarray:
    """Sample times 0, step, ..., duration (the last step adjusted to land on `duration`)."""
    return np.linspace(0.0, duration, max(1, int(round(duration / output_step))) + 1)


def integrate(dynamics, q0, v0, times, rtol: float, atol: float, torque: TorqueLaw | None = None,
              progress=None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate M v-dot + C = tau, q-dot = T(q) v from (q0, v0) at t = times[0]; sample at `times`
    (increasing). `dynamics` answers forward_dynamics and configuration_rate (a `Multibody` or a
    post-capture model). progress(t), if given, hears how far the integration has come."""
    n = len(q0)
    times = np.asarray(times, float)
    zero = np.zeros(len(v0))
    calls = [0]
    budget = evaluation_budget(times[-1] - times[0])
    rate = dynamics.configuration_rate

    def rhs(t, x):
        calls[0] += 1
        if calls[0] > budget:
            raise _RunAway(t, x)
        q, v = x[:n], x[n:]
        tau = zero if torque is None else torque(t, q, v)
        return np.concatenate([rate(q, v), dynamics.forward_dynamics(q, v, tau)])

    def on_step(t, x):
        if not np.all(np.isfinite(x)):
            raise _RunAway(t, x)
        if progress is not None:
            progress(t)

    try:
        X = dop853(rhs, np.concatenate([q0, v0]), times, rtol, atol, on_step)
    except _RunAway as stop:
        why = "non-finite state" if not np.all(np.isfinite(stop.x)) else f"{budget} evaluations"
        state = np.array2string(stop.x, precision=4, max_line_width=10_000)
        raise SimulationError(f"integration stopped at t = {stop.t:.6g} s ({why}: the motion runs away, e.g. an "
                              f"unstable closed loop); state = {state}") from None
    except StepFailure as stop:
        state = np.array2string(stop.x, precision=6, max_line_width=10_000)
        raise SimulationError(f"integration failed at t = {stop.t:.6g} s (the step size fell to round-off); "
                              f"state = {state}") from None
    return times, dynamics.normalize(X[:, :n]), X[:, n:]


class Sampled:
    """The states of a simulated trajectory, derived from the post-capture model's (Q, V) when
    first asked for."""

    def __init__(self, dynamics, system: System, Q, V, psi0=None):
        self.dynamics, self.system, self.Q, self.V, self.psi0 = dynamics, system, Q, V, psi0

    def vms(self):
        return self.dynamics.vms_state(self.Q, self.V)

    def satellite(self):
        rows = [self.dynamics.satellite_state(q, v) for q, v in zip(self.Q, self.V)]
        psi, psidot = (np.array(col) for col in zip(*rows))
        if self.system.kinematics.planar:
            psi[:, 2] = np.unwrap(psi[:, 2])
            if self.psi0 is not None:  # keep the satellite's angle on the branch the scenario gave (eq. 4.20)
                psi[:, 2] += 2 * math.pi * round((self.psi0[2] - psi[0, 2]) / (2 * math.pi))
        return psi, psidot

    def world(self, P, Pdot, Psi, Psidot):
        X, Xdot = np.hstack([P, Psi]), np.hstack([Pdot, Psidot])
        return self.system.split(self.system.world_velocity(X, Xdot))

    def diagnostics(self, P, Pdot, Psi, Psidot):
        return energy_and_momenta(self.system, np.hstack([P, Psi]), np.hstack([Pdot, Psidot]))


def sample(dynamics, system: System, vms, t, Q, V, hit: ImpactResult | None = None, psi0=None,
           actuated: tuple[str, ...] = (), torques=None, desired: np.ndarray | None = None,
           scenario=None) -> Trajectory:
    """A Trajectory of post-capture coordinates; its states, diagnostics and torques (torques():
    the controller's, (N, k)) follow when asked for."""
    return Trajectory(capture=dynamics.capture, t=np.asarray(t, float), q=Q, v=V,
                      source=Sampled(dynamics, system, Q, V, psi0), coordinate_names=vms.coordinate_names,
                      velocity_names=vms.velocity_names, kinematics=system.kinematics, impact=hit,
                      actuated=actuated, torques=torques, desired=desired, scenario=scenario)
