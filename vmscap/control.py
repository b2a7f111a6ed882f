"""Computed-torque control after the capture, with the unactuated coordinates eliminated.

Partition the post-capture coordinates into actuated r and unactuated t (eq. 4.22):

    [M_tt M_tr] [q_t-ddot]   [C_t]   [0]
    [M_rt M_rr] [q_r-ddot] + [C_r] = [u]

Eliminating q_t-ddot = -M_tt^-1 (M_tr q_r-ddot + C_t) (4.23) leaves M~ q_r-ddot + C~ = u (4.24) with
the Schur complements M~ = M_rr - M_rt M_tt^-1 M_tr and C~ = C_r - M_rt M_tt^-1 C_t (4.25). The
feedback-linearising law (4.30)

    u = M^[q_d-ddot + K_d (q_d-dot - q-dot) + K_p (q_d - q)] + C^

with M^, C^ from the controller's own model (a guessed satellite mass, chapter 5) makes the error
obey e-ddot + K_d e-dot + K_p e = 0 (4.31) when the model is exact. K_d = 2 xi sqrt(K_p) (4.34).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .engine import compact_index
from .results import frozen_arrays

#: desired(t) -> (q_d, q_d-dot, q_d-ddot) on the actuated coordinates
Desired = Callable[[float], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True, eq=False)
class Gains:
    """Diagonal gains on the actuated coordinates."""

    kp: np.ndarray
    kd: np.ndarray

    def __post_init__(self):
        frozen_arrays(self)

    def to_dict(self) -> dict:
        return {"kp": self.kp.tolist(), "kd": self.kd.tolist(), "damping_ratio": self.damping_ratio.tolist()}

    @classmethod
    def from_damping(cls, kp, damping_ratio, n: int) -> "Gains":
        """K_d = 2 xi sqrt(K_p), eq. (4.34); kp and xi are scalars or one value per coordinate."""
        kp = np.broadcast_to(np.asarray(kp, float), (n,)).copy()
        xi = np.broadcast_to(np.asarray(damping_ratio, float), (n,))
        return cls(kp, 2.0 * xi * np.sqrt(kp))

    @property
    def natural_frequency(self) -> np.ndarray:
        return np.sqrt(self.kp)

    @property
    def damping_ratio(self) -> np.ndarray:
        return self.kd / (2.0 * np.sqrt(self.kp))


class Hold:
    """The desired motion of the thesis: stay at q_d, at rest (a `Desired`)."""

    def __init__(self, q_d):
        self.q_d = np.asarray(q_d, float).copy()
        self.q_d.setflags(write=False)
        self._zero = np.zeros_like(self.q_d)
        self._zero.setflags(write=False)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.q_d, self._zero, self._zero


def hold(q_d: np.ndarray) -> Hold:
    """The desired motion of the thesis: stay at q_d, at rest."""
    return Hold(q_d)


class ComputedTorque:
    """The law (4.30) on the actuated coordinates of a post-capture model (the controller's model).

    `model` answers `actuated_inverse_dynamics(q, v, actuated, qdd_r)` = M~ qdd_r + C~ (4.24) in its
    coordinates; `actuated` are indices into v (and into q, unless `configuration` says otherwise:
    quaternions make q longer than v). Call it with the controller model's (t, q, v) to get u on
    the actuated coordinates.
    """

    def __init__(self, model, actuated: Sequence[int], gains: Gains, desired: Desired,
                 configuration: Sequence[int] | None = None):
        self.model = model
        self.actuated = np.asarray(actuated, int)
        self.key = tuple(int(i) for i in self.actuated)
        self.v_index = compact_index(self.actuated)
        # where the actuated coordinates sit in q: the same indices unless quaternions (a
        # free-flying base) make q longer than v
        self.q_index = self.v_index if configuration is None else compact_index(configuration)
        self.gains = gains
        self.desired = desired
        # holding still, (4.30) is K_p q_d - K_p q - K_d q-dot: its constant term once
        self._held = gains.kp * desired.q_d if isinstance(desired, Hold) else None

    def command(self, t: float, q, v) -> np.ndarray:
        """The commanded accelerations q_d-ddot + K_d (q_d-dot - q-dot) + K_p (q_d - q) of (4.30);
        q, v one state (n,) or a batch (N, n)."""
        if self._held is not None:
            return self._held - self.gains.kp * q[..., self.q_index] - self.gains.kd * v[..., self.v_index]
        q_d, qd_d, qdd_d = self.desired(t)
        return qdd_d + self.gains.kd * (qd_d - v[..., self.v_index]) + self.gains.kp * (q_d - q[..., self.q_index])

    def desired_positions(self, times) -> np.ndarray:
        """q_d at each of the times, (N, k)."""
        if isinstance(self.desired, Hold):
            return np.broadcast_to(self.desired.q_d, (len(times), len(self.desired.q_d))).copy()
        return np.array([self.desired(t)[0] for t in times])

    def __call__(self, t: float, q, v) -> np.ndarray:
        return self.model.actuated_inverse_dynamics(q, v, self.key, self.command(t, q, v))


def error_response(e0, edot0, kp: float, kd: float, t) -> np.ndarray:
    """Closed-form solution of e-ddot + kd e-dot + kp e = 0 (4.31), for every damping regime."""
    t = np.asarray(t, float)
    wn = np.sqrt(kp)
    xi = kd / (2 * wn)
    if np.isclose(xi, 1.0, rtol=1e-12, atol=0):
        return (e0 + (edot0 + wn * e0) * t) * np.exp(-wn * t)
    if xi < 1:
        wd = wn * np.sqrt(1 - xi**2)
        return np.exp(-xi * wn * t) * (e0 * np.cos(wd * t) + (edot0 + xi * wn * e0) / wd * np.sin(wd * t))
    s1, s2 = -wn * (xi - np.sqrt(xi**2 - 1)), -wn * (xi + np.sqrt(xi**2 - 1))
    a = (edot0 - s2 * e0) / (s1 - s2)
    return a * np.exp(s1 * t) + (e0 - a) * np.exp(s2 * t)


class ControlLoop:
    """Torques on the plant from a computed-torque law that runs on its own model.

    The plant and the controller's model may differ in the satellite's mass (a guess) and even in
    the capture model; the controller reads the plant's state through the VMS and satellite states
    both models share, and its torques act on the same named coordinates of the plant.

    `effort` (k,) bounds each actuator (N m or N; inf where it has none). `limits` says what the
    loop does with it (`config.LIMIT_MODES`): "saturate" clamps the law's torque at +-effort, and
    while a clamp is active the plant's accelerations come from its forward dynamics under the
    clamped torque, not from the law's commanded accelerations; "ignore" and "warn" apply the law's
    torque as it is (a warning is the run's report, `Trajectory.limit_warning`).
    """

    def __init__(self, plant, model, actuated: Sequence[str], gains: Gains, desired: Desired, effort=None,
                 limits: str = "ignore"):
        def index(m, name):
            try:
                return m.joint_index(name)
            except KeyError:
                raise ValueError(f"cannot actuate {name!r}: not a joint of the post-capture model") from None

        self.plant, self.model = plant, model
        self.actuated = tuple(actuated)
        self._plant_idx = np.array([index(plant, n)[1] for n in actuated])
        at = [index(model, n) for n in actuated]
        self.law = ComputedTorque(model, [iv for _, iv in at], gains, desired, configuration=[iq for iq, _ in at])
        self._same = plant is model or (plant.capture == model.capture and plant.coordinate_names == model.coordinate_names)
        self._exact = plant is model  # the controller's model is the plant: one pass per state (`accelerations`)
        # the same model but for the satellite's inertia, where the plant can share the pass (pinv)
        self._paired = (not self._exact and self._same and tuple(self._plant_idx) == self.law.key
                        and getattr(plant, "pairs_with", lambda other: False)(model))
        self.limits = limits
        self.bounds = np.full(len(self.actuated), np.inf) if effort is None else np.asarray(effort, float)
        #: what the torque is clamped at; None (nothing clamped: the law's loop) unless saturating
        #: where some actuator has a bound
        self.effort = self.bounds if limits == "saturate" and np.any(np.isfinite(self.bounds)) else None

    def control(self, t: float, q, v) -> np.ndarray:
        """u (k,) on the actuated coordinates, from the plant's state (clamped at the effort)."""
        u = self._law(t, q, v)
        return u if self.effort is None else np.clip(u, -self.effort, self.effort)

    def _law(self, t: float, q, v) -> np.ndarray:
        if not self._same:
            q, v = self.model.state_from(*self.plant.vms_state(q, v), *self.plant.satellite_state(q, v))
        return self.law(t, q, v)

    def control_many(self, times, Q, V) -> np.ndarray:
        """u (N, k) at the samples (times[i], Q[i], V[i]) of a run: one batched call where the
        controller's model has one (a single tree), sample by sample otherwise."""
        U = self._law_many(times, Q, V)
        return U if self.effort is None else np.clip(U, -self.effort, self.effort)

    def _law_many(self, times, Q, V) -> np.ndarray:
        batched = getattr(self.model, "actuated_inverse_dynamics_many", None)
        if not self._same or batched is None:
            return np.array([self._law(t, q, v) for t, q, v in zip(times, Q, V)])
        law = self.law
        if isinstance(law.desired, Hold):
            command = law.command(times[0], Q, V)
        else:
            wanted = [law.desired(t) for t in times]
            q_d, qd_d, qdd_d = (np.array([w[i] for w in wanted]) for i in range(3))
            command = qdd_d + law.gains.kd * (qd_d - V[:, law.v_index]) + law.gains.kp * (q_d - Q[:, law.q_index])
        return batched(np.ascontiguousarray(Q), np.ascontiguousarray(V), law.key, command)

    def accelerations(self, t: float, q, v) -> np.ndarray:
        """The plant's q-ddot under the law. With the exact model the closed loop is the plant
        driven to the commanded accelerations (4.31), from the pass that gives u; with a model that
        differs in the satellite's inertia only, from one pass shared where the plant offers it;
        otherwise the plant's forward dynamics under the controller's u. With a clamp active (or a
        bound on a loop without a shared pass), the plant's forward dynamics under the clamped u."""
        if self.effort is not None:
            u = self._law(t, q, v)
            # a shared pass gives the law's commanded accelerations, the plant's only while nothing is
            # clamped; without one, u once (the unbounded loop's numbers while nothing is clamped)
            if not (self._exact or self._paired) or np.any(np.abs(u) > self.effort):
                return self.plant.forward_dynamics(q, v, self._forces(np.clip(u, -self.effort, self.effort)))
        if self._exact:
            return self.plant.actuated_forward_dynamics(q, v, self.law.key, self.law.command(t, q, v))
        if self._paired:
            return self.plant.accelerations_under(self.model, q, v, self.law.key, self.law.command(t, q, v))
        return self.plant.forward_dynamics(q, v, self(t, q, v))

    def __call__(self, t: float, q, v) -> np.ndarray:
        """Generalized forces on every plant coordinate: u on the actuated ones, zero elsewhere."""
        return self._forces(self.control(t, q, v))

    def _forces(self, u) -> np.ndarray:
        tau = np.zeros(self.plant.nv)
        tau[self._plant_idx] = u
        return tau
