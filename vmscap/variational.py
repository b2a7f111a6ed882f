"""Forward sensitivities of capture cases: the motion after the impact and its derivatives in the
satellite's parameters, from one integration of the closed loop and its variational equations.

The post-capture closed loop (weld or hinge: one Pinocchio tree, plane or space) is

    q-dot = T(q) v,   v-dot = a(q, v, tau(q, v); pi),

a the plant's ABA with the satellite's dynamic parameters pi, tau the computed torque (4.30) of the
controller's model (its satellite the guess, not a fit parameter) on the actuated coordinates. For
fit parameters theta = (inertial ones, the satellite's pre-impact twist), with pi = P theta_i, the
sensitivities S = (d q, d v) / d theta obey

    d/dt S_q = S_v - ad(v) S_q,    d/dt S_v = (da/dx + M^-1_{:,r} du/dx) S + da/dpi P,

S_q in the tangent space (q(theta + d theta) = q (+) S_q d theta; ad(v) the free-flyer's and the
ball's Lie bracket, zero for one-degree-of-freedom joints), da/dx and M^-1 from Pinocchio's ABA
derivatives, da/dpi = -M^-1 Y X (the torque regressor: `sensitivity`), and du/dx of the computed
torque from its Schur-complement structure (4.23)-(4.25): the controller's acceleration a* =
(a_t, c) is the one whose unactuated inverse-dynamics forces vanish, so

    da_t/dx = -M_tt^-1 (dID_t/dx + M_tr dc/dx),   du/dx = dID_r/dx + M_rt da_t/dx + M_rr dc/dx,

dID/dx of the controller's model at (q, v, a*) (`computeRNEADerivatives`), dc/dx = -(K_p, K_d) on the
actuated coordinates. S starts from the impact's derivative: the KKT system M (v+ - v-) = J^T lambda,
J v+ = -e J v- (the weld's and hinge's map, `impact`) is linear in the pre-impact twist and
rational in pi,

    [M  -J^T] [d v+    ]   [d(M) (v- - v+) + M d v-]
    [J    0 ] [d lambda] = [-e J d v-              ],

d(M) (v- - v+) by the regressor at rest. The configuration is fixed at the impact (S_q(0) = 0).

Each case of a batch has its own pi, guess and twist; every case shares one Pinocchio model per
role (plant, controller, impact), its satellite joint set per state (`sensitivity`). The steps
are chosen on the motion and the sensitivities (per unit of each parameter's scale) together, and
the sensitivities are the exact derivatives of the integrator's map for that step sequence, as
differences of runs sharing the steps would be.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .batch import Cases
from .control import Hold
from .engine import Partition, block_index, compact_index
from .errors import SimulationError, UserError
from .rk import StepFailure, dop853, dop853_rows
from .sensitivity import ImpactSensitivity, TreeSensitivity
from .simulate import evaluation_budget


def supported(scenario, capture: str, control) -> bool:
    """Whether analytic sensitivities cover this case: a rigid single-tree capture (weld, hinge)
    and a controller of the plant's capture model (pinv and flexible links are not)."""
    if capture == "pinv" or not control or control.model not in (None, capture):
        return False
    tree = scenario.captured(capture).tree
    return not tree.has_springs and tree.nv == tree.pinocchio_model.nv


class SensitivityRun(NamedTuple):
    """q (T, N, nq), v (T, N, nv) at the times t, and dq (T, N, nq, p): the configuration
    coordinates' derivatives in each case's parameters (inertial ones, then the twist's)."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    dq: np.ndarray | None


def _cross(w: np.ndarray, S: np.ndarray) -> np.ndarray:
    """w x S column by column: w (N, 3), S (N, 3, p) -> (N, 3, p)."""
    x, y, z = (w[:, i, None] for i in range(3))
    return np.stack([y * S[:, 2] - z * S[:, 1], z * S[:, 0] - x * S[:, 2], x * S[:, 1] - y * S[:, 0]], axis=1)


class ClosedLoopSensitivities:
    """What does not change between runs of one scenario, capture model and controller: the
    models (one per role), the controller's law and partition, the impact's constant maps."""

    def __init__(self, scenario, capture: str, control, restitution: float | None = None):
        if not supported(scenario, capture, control):
            raise UserError("analytic sensitivities need a rigid weld or hinge capture under a controller of the "
                            "same capture model; use finite differences")
        plant = scenario.captured(capture)
        built = scenario.satellite.inertia.dynamic_parameters()
        self.plant = TreeSensitivity(plant.tree, plant.satellite_frame, built)
        self.controller = TreeSensitivity(plant.tree, plant.satellite_frame, built)
        self.law = scenario.controller(plant, control).law
        # the rows of a batch are at times of their own: the law's target must not move
        assert isinstance(self.law.desired, Hold), "the sensitivities take a controller holding its target"
        self.partition = Partition(plant.nv, self.law.actuated)
        self.layout = plant.tree.layout
        self.nq, self.nv = plant.nq, plant.nv
        k = len(self.law.actuated)
        self._dc = np.zeros((k, 2 * self.nv))  # d(commanded acceleration)/d(q, v), eq. (4.30)
        self._dc[np.arange(k), self.law.actuated] = -self.law.gains.kp
        self._dc[np.arange(k), self.nv + self.law.actuated] = -self.law.gains.kd
        # the impact (4.5)-style KKT system on the combined model at the capture configuration
        system, vms, sat = scenario.system, scenario.vms, scenario.satellite
        sim = scenario.spec.with_simulation(capture=capture, restitution=restitution).simulation
        self.restitution = sim.restitution
        self.impact = ImpactSensitivity(system, built)
        self.q_impact = scenario.q0
        self.v_vms = scenario.pdot0
        self.J = system.constraint_jacobian(scenario.q0, system.kinematics.constrained[capture])
        n, ns, size = vms.nv, system.nv, scenario.kinematics.twist_size
        # world twist -> the satellite's generalized velocity, and the combined velocity -> the tree's
        # (both linear at the fixed configuration)
        self.twist_map = np.column_stack([sat.local_velocity(scenario.psi0, e) for e in np.eye(size)])
        self.q0 = plant.state_from(scenario.p0, np.zeros(n), scenario.psi0, np.zeros(ns - n))[0]
        self.tree_map = np.column_stack([plant.state_from(scenario.p0, e[:n], scenario.psi0, e[n:])[1]
                                         for e in np.eye(ns)])

    def initial(self, cases: Cases, inertial: np.ndarray | None, sensitivities: bool):
        """Each case's (q, v) just after the impact (N, nq + nv) and, if asked, dv/dtheta (N, nv, p)."""
        N = len(cases)
        ns, n = self.impact.nv, len(self.v_vms)
        M = self.impact.mass_matrices(self.impact.prepare(cases.inertia), self.q_impact)
        J, e = self.J, self.restitution
        m = len(J)
        kkt = np.zeros((N, ns + m, ns + m))
        kkt[:, :ns, :ns] = M
        kkt[:, :ns, ns:] = -J.T
        kkt[:, ns:, :ns] = J
        v_minus = np.empty((N, ns))
        v_minus[:, :n] = self.v_vms
        v_minus[:, n:] = cases.velocity @ self.twist_map.T
        rhs = np.concatenate([np.einsum("nij,nj->ni", M, v_minus), -e * v_minus @ J.T], axis=1)
        v_plus = np.linalg.solve(kkt, rhs[..., None])[:, :ns, 0]
        x0 = np.concatenate([np.broadcast_to(self.q0, (N, self.nq)), v_plus @ self.tree_map.T], axis=1)
        if not sensitivities:
            return x0, None
        d_minus = np.zeros((ns, self.twist_map.shape[1]))
        d_minus[n:] = self.twist_map
        twist = np.concatenate([M @ d_minus, np.broadcast_to(-e * J @ d_minus, (N, m, d_minus.shape[1]))], axis=1)
        columns = [twist]
        if inertial is not None:
            dM = self.impact.mass_derivative_many(self.q_impact, v_plus - v_minus) @ inertial  # (N, ns, n_i)
            columns.insert(0, np.concatenate([-dM, np.zeros((N, m, dM.shape[2]))], axis=1))
        d_plus = np.linalg.solve(kkt, np.concatenate(columns, axis=2))[:, :ns]
        return x0, self.tree_map @ d_plus

    def run(self, cases: Cases, times, rtol: float, atol: float, inertial: np.ndarray | None = None,
            sensitivities: bool = True, scale=None, budget: int | None = None,
            shared_steps: bool = False) -> SensitivityRun:
        """Integrate every case (and, if `sensitivities`, its derivatives in its parameters: the
        inertial ones through `inertial` (N, 10, n_i) = d pi / d theta_i, then the twist's).

        scale (p,) or per case (N, p): the parameters' units. The sensitivities are integrated per
        unit (the motion's change for a change of one unit), error-controlled with the motion by the
        same tolerances: a step the motion alone would allow can be far too long for them (a
        satellite at rest, nothing moving, yet its twist's sensitivities do). budget: the right-hand
        sides allowed before a case is declared a runaway (default `evaluation_budget`; a batch
        that gives up early, `together`, sets fewer). Each case keeps step sizes of its own
        (`rk.dop853_rows`): a batch gives each case the numbers its run alone gives. shared_steps:
        one step sequence for all, chosen for the least accurate (`rk.dop853`), so that differences
        between the cases see the integrator's map, not its error."""
        times = np.asarray(times, float)
        x0, dv0 = self.initial(cases, inertial, sensitivities)
        N, nq, nv = len(cases), self.nq, self.nv
        p = dv0.shape[2] if dv0 is not None else 0
        units = np.ones((N, p)) if scale is None or not p else np.broadcast_to(np.asarray(scale, float), (N, p))
        if p:
            dv0 = dv0 * units[:, None, :]
            if inertial is not None:
                inertial = inertial * units[:, None, : inertial.shape[2]]
        X0 = np.zeros((N, nq + nv + 2 * nv * p))
        X0[:, : nq + nv] = x0
        if p:
            X0[:, nq + nv + nv * p:] = dv0.reshape(N, -1)
        rhs = _Augmented(self, cases, inertial, p,
                         evaluation_budget(times[-1] - times[0]) if budget is None else budget)
        try:
            # one case: its own steps either way, and the plain loop costs less
            X = (dop853 if shared_steps or N == 1 else dop853_rows)(rhs, X0, times, rtol, atol, _finite)
        except (StepFailure, _NonFinite) as stop:
            raise SimulationError(f"integration with sensitivities failed at t = {stop.t:.6g} s: a case's motion "
                                  "runs away") from None
        Q = self.layout.normalize(X[:, :, :nq])
        V = X[:, :, nq: nq + nv]
        if not p:
            return SensitivityRun(times, Q, V, None)
        T = len(times)
        Sq = X[:, :, nq + nv: nq + nv + nv * p].reshape(T, N, nv, p).swapaxes(-1, -2)  # (T, N, p, nv)
        dq = self.layout.configuration_rate(np.broadcast_to(Q[:, :, None, :], (T, N, p, nq)), Sq)
        dq = np.swapaxes(dq, -1, -2)
        return SensitivityRun(times, Q, V, dq / units[None, :, None, :])


class _Augmented:
    """The right-hand side of the closed loops and their variational equations (the module's
    docstring), rows of states (N, nq + nv + 2 nv p): q, v, S_q (nv, p), S_v (nv, p).

    Per state, Pinocchio's calls (CRBA, RNEA, ABA and RNEA derivatives, the regressor); across the
    batch, one numpy operation per term (slices, not index arrays: small arrays cost their calls)."""

    def __init__(self, model: ClosedLoopSensitivities, cases: Cases, inertial, p: int, budget: int):
        self.m, self.p, self.inertial = model, p, inertial
        self.plant_inertias = model.plant.prepare(cases.inertia)
        self.guess_inertias = model.controller.prepare(cases.guess)
        self.calls, self.budget = 0, budget
        r, tt = compact_index(model.partition.r), compact_index(model.partition.t)
        self.r, self.t = r, tt
        # the blocks of every matrix of the batch's stack (N, nv, nv)
        self.rr, self.rt, self.tr, self.tt = ((slice(None), *block_index(a, b)) for a, b in ((r, r), (r, tt), (tt, r), (tt, tt)))
        self.unactuated = model.partition.t.size > 0
        self.ad = [(iv, iv + 3) for _, iv in model.layout.free_flyers]  # (linear, angular) rows
        self.balls = [iv for _, iv in model.layout.spherical]

    def torque(self, t, Q, V):
        """The computed torque (4.30) on the controller's model: tau (N, nv), the controller's
        accelerations a* (N, nv), M (N, nv, nv) and M_tt^-1 (None if every coordinate is actuated)."""
        m, r, tt = self.m, self.r, self.t
        c = m.law.command(t, Q, V)[..., None]  # (N, k, 1): matrix products, not einsum (cheaper calls)
        M, h, inv_tt = m.controller.dynamics_many(self.guess_inertias, Q, V,
                                                  m.partition.t if self.unactuated else None)
        h = h[..., None]
        A = np.empty((*V.shape, 1))
        A[:, r] = c
        if inv_tt is not None:  # eq. (4.23): the unactuated accelerations that leave them force-free
            A[:, tt] = -inv_tt @ (M[self.tr] @ c + h[:, tt])
        tau = np.zeros_like(V)
        tau[:, r] = (M[:, r] @ A + h[:, r])[..., 0]
        return tau, A[..., 0], M, inv_tt

    def __call__(self, t: float, X: np.ndarray) -> np.ndarray:
        self.calls += 1
        if self.calls > self.budget:
            raise _NonFinite(t)
        m, p, N = self.m, self.p, len(X)
        nq, nv = m.nq, m.nv
        Q, V = X[:, :nq], X[:, nq: nq + nv]
        dX = np.empty_like(X)
        dX[:, :nq] = m.layout.configuration_rate(Q, V)
        tau, A_ctrl, M, inv_tt = self.torque(t, Q, V)
        if not p:
            dX[:, nq:] = m.plant.forward_many(self.plant_inertias, Q, V, tau)
            return dX
        a, da_dq, da_dv, Minv = m.plant.forward_derivatives_many(self.plant_inertias, Q, V, tau)
        dX[:, nq: nq + nv] = a
        dq_ctrl, dv_ctrl = m.controller.inverse_derivatives_many(self.guess_inertias, Q, V, A_ctrl)
        dID = np.concatenate([dq_ctrl, dv_ctrl], axis=2)  # (N, nv, 2 nv)
        r, tt, dc = self.r, self.t, m._dc
        du = dID[:, r] + M[self.rr] @ dc
        if inv_tt is not None:
            du -= M[self.rt] @ (inv_tt @ (dID[:, tt] + M[self.tr] @ dc))
        Jx = np.concatenate([da_dq, da_dv], axis=2)
        Jx += Minv[:, :, r] @ du  # (N, nv, 2 nv): the closed loop's d v-dot / d(q, v)
        S = X[:, nq + nv:].reshape(N, 2 * nv, p)
        out = dX[:, nq + nv:].reshape(N, 2 * nv, p)
        Sq = S[:, :nv]
        out[:, :nv] = S[:, nv:]
        for lin, ang in self.ad:  # -ad(v) S_q of a free-flyer: (w x S_lin + v x S_ang, w x S_ang)
            w = V[:, ang: ang + 3]
            out[:, lin: lin + 3] -= _cross(w, Sq[:, lin: lin + 3]) + _cross(V[:, lin: lin + 3], Sq[:, ang: ang + 3])
            out[:, ang: ang + 3] -= _cross(w, Sq[:, ang: ang + 3])
        for iv in self.balls:
            out[:, iv: iv + 3] -= _cross(V[:, iv: iv + 3], Sq[:, iv: iv + 3])
        out[:, nv:] = Jx @ S
        if self.inertial is not None:
            n_i = self.inertial.shape[2]
            Y = m.plant.satellite_regressor_many(Q, V, a)  # d tau / d pi at the plant's motion
            out[:, nv:, :n_i] -= Minv @ (Y @ self.inertial)
        return dX


class _NonFinite(Exception):
    def __init__(self, t):
        self.t = float(np.min(t))  # the batch's rows may each be at a time of their own


def _finite(t, X):
    if not np.all(np.isfinite(X)):
        raise _NonFinite(t)


def run_sensitivities(scenario, cases: Cases, times, capture: str, control, inertial: np.ndarray | None = None,
                      restitution: float | None = None, rtol: float = 1e-9, atol: float = 1e-11) -> SensitivityRun:
    """Impact, post-capture motion and (with `inertial`, or always for the twist) sensitivities of
    every case in one integration: `ClosedLoopSensitivities` built and run once."""
    return ClosedLoopSensitivities(scenario, capture, control, restitution).run(cases, times, rtol, atol, inertial)
