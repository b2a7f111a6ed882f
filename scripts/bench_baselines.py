"""The benchmark's baselines: the same capture computed without vmscap, two ways.

(a) ``numpy``: the thesis's approach by hand. Appendix A's closed-form M(p), C(p, p-dot) (the
    test oracles, `tests/oracles.py`), the welded satellite added as a rigid body on link 2, the
    computed-torque law in numpy, `scipy.integrate.solve_ivp` (DOP853), `scipy.optimize.least_squares`.
(b) ``mujoco``: the same post-capture tree as MJCF, generated from vmscap's Pinocchio model of the
    URDFs (bodies, joint placements, inertias), MuJoCo's forward dynamics for the plant, its mass
    matrix and bias forces for the controller's model (the guessed mass): integrated by solve_ivp at
    equal accuracy, and by MuJoCo's own RK4 at a fixed step with the torque held over each step.
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
import oracles  # noqa: E402


def params(sc, mass: float | None = None) -> oracles.Params:
    """The oracles' parameters of the thesis's VMS with this scenario's satellite."""
    return oracles.Params(mO=sc.satellite.mass if mass is None else mass, rO=sc.satellite.radius,
                          gamma=sc.satellite.contact_angle)


# --- (a) numpy ------------------------------------------------------------------------------------


def reduced_dynamics(M, C, r):
    """M~ and C~ of (4.25) as one writes them by hand, with numpy only (vmscap's own is not timed here)."""
    t = [i for i in range(len(C)) if i not in r]
    X = np.linalg.solve(M[np.ix_(t, t)], np.column_stack([M[np.ix_(t, r)], C[t]]))
    M_rt = M[np.ix_(r, t)]
    return M[np.ix_(r, r)] - M_rt @ X[:, :-1], C[r] - M_rt @ X[:, -1]


def numpy_impact(sc, capture: str) -> np.ndarray:
    """The VMS's velocity after the impact, by (4.9)-(4.11) or the KKT system, in closed form."""
    if capture == "pinv":
        return oracles.pinv_impact(sc.p0, sc.psi0, sc.pdot0, sc.psidot0, params(sc))[0]
    return oracles.constrained_impact(sc.p0, sc.psi0, sc.pdot0, sc.psidot0, capture, 0.0, params(sc))[0]


def weld_dynamics(p, pdot, psi0, p0, k: oracles.Params):
    """M and C of the welded system by hand: the satellite's centre c = E(p) + R(theta_EE) d rides
    on link 2, so c-ddot = J_c p-ddot + E-drift - theta_EE-dot^2 d; its spin is theta_EE-dot."""
    _, _, th0, q1, q2 = p
    w1, w2 = pdot[2] + pdot[3], pdot[2] + pdot[3] + pdot[4]
    a, b = th0 + q1, th0 + q1 + q2
    d = oracles._rot(a + q2) @ oracles._offset(psi0, p0, k)
    spin = np.array([0, 0, 1, 1, 1.0])
    Jc = oracles.ee_jacobian(p, k) + np.outer([-d[1], d[0]], spin)
    drift = (-k.l1 * w1**2 * np.array([np.cos(a), np.sin(a)]) - k.l2 * w2**2 * np.array([np.cos(b), np.sin(b)])
             - w2**2 * d)
    M = oracles.mass_matrix(p, k) + k.mO * Jc.T @ Jc + (k.mO * k.rO**2 / 2) * np.outer(spin, spin)
    C = oracles.bias(p, pdot, k) + k.mO * Jc.T @ drift
    return M, C


def numpy_loop(sc, guess: float, actuated=(2, 3, 4), kp=1.0, kd=2.0, dynamics=None):
    """The closed loop's right-hand side, for solve_ivp: plant with the true mass, controller with
    the guess; dynamics(p, p-dot, params) -> (M, C), default the welded satellite's."""
    plant, model = params(sc), params(sc, guess)
    dynamics = dynamics or (lambda p, pdot, k: weld_dynamics(p, pdot, sc.psi0, sc.p0, k))
    r = list(actuated)
    q_d = sc.p0[r]

    def rhs(t, x):
        p, pdot = x[:5], x[5:]
        Mr, Cr = reduced_dynamics(*dynamics(p, pdot, model), r)
        tau = np.zeros(5)
        tau[r] = Mr @ (kd * -pdot[r] + kp * (q_d - p[r])) + Cr
        M, C = dynamics(p, pdot, plant)
        return np.concatenate([pdot, np.linalg.solve(M, tau - C)])

    return rhs


def pinv_dynamics(p, pdot, k: oracles.Params):
    """M' and C' of (4.19) by hand: Appendix A's M and C, J (2.24), J_O (2.33) at the tied pose
    (4.20)-(4.21), M_O (3.17, C_O = 0 for the disk), the drifts and d/dt J_O^+ in closed form."""
    _, _, th0, q1, q2 = p
    a, b = th0 + q1, th0 + q1 + q2
    w1, w2 = pdot[2] + pdot[3], pdot[2] + pdot[3] + pdot[4]
    J = oracles.ee_jacobian(p, k)
    psi = oracles.capture_pose(p, k)
    phi = psi[2] + k.gamma
    J_O = oracles.contact_jacobian(psi, k)
    J_O_dot = np.array([[0, 0, -k.rO * np.cos(phi) * w2], [0, 0, -k.rO * np.sin(phi) * w2]])
    AAt_inv = np.linalg.inv(J_O @ J_O.T)
    J_O_pinv = J_O.T @ AAt_inv
    pinv_rate = -J_O_pinv @ J_O_dot @ J_O_pinv + (np.eye(3) - J_O_pinv @ J_O) @ J_O_dot.T @ AAt_inv
    ee_drift = -k.l1 * w1**2 * np.array([np.cos(a), np.sin(a)]) - k.l2 * w2**2 * np.array([np.cos(b), np.sin(b)])
    P = J_O_pinv @ J
    M_O = oracles.satellite_mass_matrix(k)
    M = oracles.mass_matrix(p, k) + P.T @ M_O @ P
    C = oracles.bias(p, pdot, k) + P.T @ M_O @ (pinv_rate @ J @ pdot + J_O_pinv @ ee_drift)
    return M, C


def numpy_pinv_loop(sc, guess: float, actuated=(2, 3, 4), kp=1.0, kd=2.0):
    """The thesis's own model (4.19) in a closed loop, by hand, for solve_ivp."""
    return numpy_loop(sc, guess, actuated, kp, kd, dynamics=pinv_dynamics)


def numpy_simulate(sc, guess: float, times, rtol: float, velocity=None, mass=None):
    """Impact (KKT by hand) and 10 s of the closed loop: the joint angles (T, 5)."""
    k = params(sc, mass)
    v = sc.psidot0 if velocity is None else velocity
    pdot, *_ = oracles.constrained_impact(sc.p0, sc.psi0, sc.pdot0, v, "weld", 0.0, k)
    rhs = numpy_loop(sc if mass is None else sc.with_satellite(mass=mass), guess)
    sol = solve_ivp(rhs, (times[0], times[-1]), np.concatenate([sc.p0, pdot]), method="DOP853", t_eval=times,
                    rtol=rtol, atol=rtol * 1e-2)
    return sol.y[:5].T


def numpy_identify(sc, t, data, guess: float, start, rtol: float = 1e-8):
    """The nonlinear output-error fit by hand: least_squares over (m, x_O-dot, y_O-dot) of q1, q2."""

    def residual(theta):
        Q = numpy_simulate(sc, guess, t, rtol, velocity=[theta[1], theta[2], 0.0], mass=theta[0])
        return (Q[:, 3:5] - data).ravel()

    scale = np.array([start[0], 1.0, 1.0])
    res = least_squares(residual, np.asarray(start[:3], float), x_scale=scale, method="lm")
    return float(res.x[0])


# --- (b) MuJoCo -----------------------------------------------------------------------------------


def mjcf(model_info) -> str:
    """MJCF of a planar Pinocchio tree: slide x/y and hinge z joints, placements, inertias. Massless
    bodies at identity placements fold into the next body (a body may carry several joints, in
    order: the same chain). The out-of-plane moments of inertia, which planar motion never
    excites, are set to satisfy MuJoCo's triangle inequality."""
    kinds = {"JointModelPX": ('slide', "1 0 0"), "JointModelPY": ('slide', "0 1 0"), "JointModelRZ": ('hinge', "0 0 1")}
    body, depth, pending = [], 0, []
    for name, kind, pos, mass, com, izz in model_info:
        pending.append(f'<joint name="{name}" type="{kinds[kind][0]}" axis="{kinds[kind][1]}" damping="0" '
                       f'armature="0" limited="false"/>')
        if mass == 0:
            continue
        body.append(f'<body name="b_{name}" pos="{_num(pos)}"><inertial pos="{_num(com)}" mass="{_num([mass])}" '
                    f'diaginertia="{_num([izz / 2 + 1e-9, izz / 2 + 1e-9, izz])}"/>' + "".join(pending))
        pending, depth = [], depth + 1
    return ('<mujoco><option gravity="0 0 0" timestep="0.001" integrator="RK4"><flag contact="disable" '
            'constraint="disable"/></option><worldbody>' + "".join(body) + "</body>" * depth + "</worldbody></mujoco>")


def _num(values) -> str:
    return " ".join(f"{float(x):.17g}" for x in values)


def tree_info(sc, mass: float):
    """Joint kinds, placements and inertias of the welded post-capture tree of a satellite mass."""
    model = sc.with_satellite(mass=mass).captured("weld").tree.pinocchio_model
    rows = []
    for i in range(1, model.njoints):
        inertia = model.inertias[i]
        placement = model.jointPlacements[i]
        assert np.allclose(placement.rotation, np.eye(3)), "planar placements only"
        rows.append((model.names[i], model.joints[i].shortname(), placement.translation, inertia.mass,
                     inertia.lever, inertia.inertia[2, 2]))
    return rows


class MujocoLoop:
    """Plant and controller's model in MuJoCo; the computed-torque law as in vmscap."""

    def __init__(self, sc, guess: float, actuated=(2, 3, 4), kp=1.0, kd=2.0):
        import mujoco

        self.mj = mujoco
        self.plant = mujoco.MjModel.from_xml_string(mjcf(tree_info(sc, sc.satellite.mass)))
        self.model = mujoco.MjModel.from_xml_string(mjcf(tree_info(sc, guess)))
        self.pd, self.md = mujoco.MjData(self.plant), mujoco.MjData(self.model)
        self.r, self.q_d, self.kp, self.kd = list(actuated), sc.p0[list(actuated)], kp, kd
        self.M = np.zeros((5, 5))

    def torque(self, q, v):
        d = self.md
        d.qpos[:], d.qvel[:] = q, v
        self.mj.mj_forward(self.model, d)
        self.mj.mj_fullM(self.model, d, self.M)
        Mr, Cr = reduced_dynamics(self.M, d.qfrc_bias.copy(), self.r)
        tau = np.zeros(5)
        tau[self.r] = Mr @ (self.kd * -v[self.r] + self.kp * (self.q_d - q[self.r])) + Cr
        return tau

    def rhs(self, t, x):
        q, v = x[:5], x[5:]
        d = self.pd
        d.qfrc_applied[:] = self.torque(q, v)
        d.qpos[:], d.qvel[:] = q, v
        self.mj.mj_forward(self.plant, d)
        return np.concatenate([v, d.qacc])

    def simulate(self, x0, times, rtol: float):
        sol = solve_ivp(self.rhs, (times[0], times[-1]), x0, method="DOP853", t_eval=times, rtol=rtol,
                        atol=rtol * 1e-2)
        return sol.y.T

    def rk4(self, x0, duration: float, dt: float):
        """MuJoCo's own RK4 at a fixed step, the torque computed once per step (held over it)."""
        self.plant.opt.timestep = dt
        d = self.pd
        self.mj.mj_resetData(self.plant, d)
        d.qpos[:], d.qvel[:] = x0[:5], x0[5:]
        for _ in range(int(round(duration / dt))):
            d.qfrc_applied[:] = self.torque(d.qpos.copy(), d.qvel.copy())
            self.mj.mj_step(self.plant, d)
        return np.concatenate([d.qpos, d.qvel])
