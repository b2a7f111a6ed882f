"""Integration of the post-capture motion, and its sampling into a `Trajectory`.

The right-hand side is the post-capture model's forward dynamics q-ddot = M^-1 (tau - C) with the
configuration rate q-dot = T(q) v (v itself but for quaternions: a free-flyer, a ball joint);
the integrator is the error-controlled DOP853 of `rk` (8th order: smooth motion, and tight
tolerances make the conservation checks meaningful), or for stiff models (flexible links) an
implicit one (`stiff`). Quaternions are normalised when sampled.
"""

from __future__ import annotations

import math
import time
from typing import Callable

import numpy as np

from . import stiff
from .engine import System
from .errors import SimulationError
from .impact import ImpactResult
from .procs import check_wall_time
from .rk import StepFailure, dop853
from .trajectory import Trajectory, energy_and_momenta

#: tau(t, q, v) -> generalized forces on the post-capture coordinates
TorqueLaw = Callable[[float, np.ndarray, np.ndarray], np.ndarray]

#: Right-hand sides one integration may evaluate, at least, and per simulated second: a smooth 10 s
#: rigid capture needs a few hundred; flexible links need ~40 per radian of their fastest mode
#: (`evaluation_budget`); far more means the motion runs away (an unstable closed loop, a satellite
#: whirling ever faster).
MAX_EVALUATIONS = 200_000
MAX_EVALUATIONS_PER_SECOND = 20_000
#: Wall time one integration may take (s), whatever the duration asked: a 10 s capture takes
#: milliseconds; minutes mean a duration or a model beyond what the machine does in a session.
MAX_WALL_S = 300.0


def evaluation_budget(duration: float, fastest: float = 0.0) -> int:
    """Right-hand sides an integration may evaluate over `duration` seconds of a model whose fastest
    linearised mode has `fastest` rad/s (flexible links; 0 if unknown)."""
    by_mode = 1.5 * stiff.EVALUATIONS_PER_RADIAN * fastest * duration  # what DOP853 takes, with a margin
    return int(max(MAX_EVALUATIONS, MAX_EVALUATIONS_PER_SECOND * duration, by_mode))


class _RunAway(Exception):
    def __init__(self, t, x, slow: bool = False):
        self.t, self.x, self.slow = t, x, slow


def time_grid(duration: float, output_step: float) -> np.ndarray:
    """Sample times 0, step, ..., duration (the last step adjusted to land on `duration`)."""
    return np.linspace(0.0, duration, max(1, int(round(duration / output_step))) + 1)


def integrate(dynamics, q0, v0, times, rtol: float, atol: float, torque: TorqueLaw | None = None,
              progress=None, integrator: str = "dop853", budget: int | None = None
              ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Integrate M v-dot + C = tau, q-dot = T(q) v from (q0, v0) at t = times[0]; sample at `times`
    (increasing). `dynamics` answers forward_dynamics and configuration_rate (a `Multibody` or a
    post-capture model). progress(t), if given, hears how far the integration has come.
    integrator: "dop853", "radau", "bdf" (implicit, `vmscap.stiff`), or "auto" (implicit only for a
    stiff model: fast modes that decay). budget: the right-hand sides allowed before the motion is
    declared a runaway (default `evaluation_budget`; a fit asks for fewer, `nonlinear.FIT_EVALUATIONS`)."""
    n = len(q0)
    times = np.asarray(times, float)
    zero = np.zeros(len(v0))
    calls = [0]
    duration = times[-1] - times[0]
    euclidean = n == len(v0)  # no quaternion: what the implicit integrators take
    spectrum = None  # the fastest linearised mode, for flexible links (springs)
    if euclidean and (integrator not in ("dop853", "auto") or stiff.has_springs(dynamics)):
        spectrum = stiff.stiffness(dynamics, torque, times[0], q0, v0)
    if budget is None:
        budget = evaluation_budget(duration, 0.0 if spectrum is None else spectrum.fastest)
    method = stiff.choose(spectrum, duration) if integrator == "auto" else integrator
    if method != "dop853" and not euclidean:
        raise SimulationError(f'[simulation] integrator = "{method}": the implicit integrators take models without '
                              'quaternions (planar ones); use "dop853"')
    if method == "dop853" and spectrum is not None and stiff.explicit_evaluations(spectrum, duration) > stiff.MAX_EVALUATIONS:
        raise SimulationError(
            f"the model's fastest mode ({spectrum.fastest:.3g} rad/s at the start) makes an explicit integrator "
            f"step below {0.3 / spectrum.fastest:.2g} s: ~{stiff.explicit_evaluations(spectrum, duration):.2g} "
            f"evaluations for {duration:g} s: the model is stiff; {stiff.advice(spectrum, method)}")
    steps: list[float] = []  # the last accepted steps, to tell stiffness from a runaway
    rate = dynamics.configuration_rate

    started = time.monotonic()

    # the closed loop's accelerations in one call where the torque law offers it (`ControlLoop`)
    accelerations = getattr(torque, "accelerations", None)
    if accelerations is None:
        forward = dynamics.forward_dynamics
        accelerations = ((lambda t, q, v: forward(q, v, zero)) if torque is None
                         else (lambda t, q, v: forward(q, v, torque(t, q, v))))
    out = np.empty(n + len(v0))

    def rhs(t, x):
        calls[0] += 1
        if calls[0] > budget:
            raise _RunAway(t, x)
        if calls[0] % 100 == 0:
            if time.monotonic() - started > MAX_WALL_S:
                raise _RunAway(t, x, slow=True)
            check_wall_time()  # the command's and the fit's caps, which many integrations share
        q, v = x[:n], x[n:]
        out[:n] = v if euclidean else rate(q, v)
        out[n:] = accelerations(t, q, v)
        return out.copy()

    def on_step(t, x, h=None):
        if not np.all(np.isfinite(x)):
            raise _RunAway(t, x)
        steps.append(t if h is None else h)
        del steps[:-21]
        if progress is not None:
            progress(t)

    try:
        x0 = np.concatenate([q0, v0])
        if method == "dop853":
            X = dop853(rhs, x0, times, rtol, atol, on_step)
        else:
            jac = lambda t, x: stiff.jacobian(dynamics, torque, t, x[:n], x[n:])  # noqa: E731
            X = stiff.implicit(rhs, jac, x0, times, rtol, atol, method, on_step)
    except _RunAway as stop:
        state = np.array2string(stop.x, precision=4, max_line_width=10_000)
        if not np.all(np.isfinite(stop.x)):
            raise SimulationError(f"integration stopped at t = {stop.t:.6g} s (non-finite state: the motion runs "
                                  f"away, e.g. an unstable closed loop); state = {state}") from None
        h = float(np.median(np.diff(steps) if method == "dop853" else steps)) if len(steps) > 1 else np.nan
        if stop.slow:
            raise SimulationError(f"integration stopped at t = {stop.t:.6g} s of {duration:g} s after {MAX_WALL_S:g} s of "
                                  f"wall time ({calls[0]} evaluations, steps of {h:.2g} s): a run longer than a session "
                                  "takes; ask for a shorter duration") from None
        if spectrum is not None and h * spectrum.fastest > 0.01:
            raise SimulationError(f"integration stopped at t = {stop.t:.6g} s after {budget} evaluations: steps below "
                                  f"{h:.2g} s, bounded by the model's fastest mode ({spectrum.fastest:.3g} rad/s at "
                                  f"the start): the model is stiff, not running away; "
                                  f"{stiff.advice(spectrum, method)}") from None
        raise SimulationError(f"integration stopped at t = {stop.t:.6g} s ({budget} evaluations, steps of {h:.2g} s: "
                              f"the motion runs away, e.g. an unstable closed loop); state = {state}") from None
    except StepFailure as stop:
        state = np.array2string(stop.x, precision=6, max_line_width=10_000)
        raise SimulationError(f"integration failed at t = {stop.t:.6g} s (the step size fell to round-off); "
                              f"state = {state}") from None
    return times, dynamics.normalize(X[:, :n]), X[:, n:]


class Sampled:
    """The states of a simulated trajectory, derived from the post-capture model's (Q, V) when
    first asked for."""

    def __init__(self, dynamics, system: System, Q, V, psi0=None, torque_index=None):
        self.dynamics, self.system, self.Q, self.V, self.psi0 = dynamics, system, Q, V, psi0
        self.torque_index = torque_index  # where the controller's torques act, in v

    def vms(self):
        return self.dynamics.vms_state(self.Q, self.V)

    def satellite(self):
        psi, psidot = self.dynamics.satellite_states(self.Q, self.V)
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

    def grasp(self, torque) -> np.ndarray | None:
        """The grasp wrench (N, 6) under the controller's torques (N, k) (None: free motion); None
        for a model that is no tree (the thesis's pinv map ties the satellite kinematically) or whose
        tree is a reduced flexible chain (`TreeCapture.has_grasp_wrench`)."""
        if not getattr(self.dynamics, "has_grasp_wrench", False):
            return None
        TAU = np.zeros_like(self.V)
        if torque is not None:
            TAU[:, self.torque_index] = torque
        return self.dynamics.grasp_wrench_many(self.Q, self.V, TAU)


def sample(dynamics, system: System, vms, t, Q, V, hit: ImpactResult | None = None, psi0=None,
           actuated: tuple[str, ...] = (), torques=None, desired: np.ndarray | None = None,
           scenario=None, limit_mode: str = "ignore", torque_index=None) -> Trajectory:
    """A Trajectory of post-capture coordinates; its states, diagnostics and torques (torques():
    the controller's, (N, k)) follow when asked for; its joint limits are the arm's and the
    actuated joints' (`limit_mode`: the loop's `[control] limits`)."""
    joints = [*vms.arm_joints, *(a for a in actuated if a not in vms.arm_joints)]
    return Trajectory(capture=dynamics.capture, t=np.asarray(t, float), q=Q, v=V,
                      source=Sampled(dynamics, system, Q, V, psi0, torque_index), coordinate_names=vms.coordinate_names,
                      velocity_names=vms.velocity_names, kinematics=system.kinematics, impact=hit,
                      actuated=actuated, torques=torques, desired=desired, scenario=scenario,
                      limits=vms.joint_limits(joints), limit_mode=limit_mode)
