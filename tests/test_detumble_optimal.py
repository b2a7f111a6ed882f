"""Minimum-time detumbling by optimal control, held against truths the solver does not compute.

- A lone body whose moment is boxed per body axis stops its angular momentum h0 no sooner than
  ||h0||_inf / tau (Aghili 2009); a spherical body reaches it exactly (its body-axis momentum obeys
  h' = tau, no gyroscopic term), by the saturated moment opposing h on the slowest axis.
- The same body under a bound on the norm of its moment (the grasp bound): |h0| / tau, the moment
  opposing h; the grasp wrench is the satellite's Newton-Euler (Pinocchio's spatial algebra) and its
  analytic derivatives agree with central differences.
- The 7-DoF space robot rigidised within +-5 N m: within 10 % of the joint-momentum estimate
  max_j |(H* q-dot0)_j| / tau_j, H* = H_mm - H_bm^T H_b^-1 H_bm from the mass matrix here; free-floating,
  its momentum stays what it was (1e-9) and the stack then spins at I_sys(q_T)^-1 h_tot; the same laws on
  the thesis's planar Simulation 1.
- A planar chaser (Vyas et al. 2022's system) brought to rest: only the base's force moves the linear
  momentum, so T >= ||p0||_inf / F and p_T - p_0 is the force's impulse (1e-9).
- A horizon too short says so: an OptimalControlError (exit 3) with the best plan's residual.
Every plan is re-simulated by vmscap's own integrator; the plan and its re-simulation agree to 1e-4.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pinocchio as pin
import pytest

from vmscap.detumble.optimal import OptimalControlError, OptimalPlan, plan_min_time

TAU_BODY = 0.1  # N m on each body axis
I_BODY = 3.0  # kg m^2, spherical
W_BODY = np.array([0.05, -0.03, 0.04])  # rad/s, body axes


def lone_body() -> pin.Model:
    m = pin.Model()
    m.gravity = pin.Motion.Zero()
    j = m.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "body")
    m.appendBodyToJoint(j, pin.Inertia(10.0, np.zeros(3), I_BODY * np.eye(3)), pin.SE3.Identity())
    return m


def body_box() -> tuple[np.ndarray, np.ndarray]:
    upper = np.r_[np.zeros(3), TAU_BODY * np.ones(3)]  # no force: the moment only
    return -upper, upper


def assert_plan_sound(model: pin.Model, plan: OptimalPlan, lower, upper) -> None:
    """What every plan owes: controls inside the box at every node (planned and applied), the
    re-simulation on the plan (1e-4 of the state's scale), the target reached in the re-simulation."""
    slack = 1e-9 * np.maximum(1.0, upper - lower)
    for us in (plan.us, plan.applied):
        assert np.all(us >= lower - slack) and np.all(us <= upper + slack)
    assert plan.resimulation_gap <= 1e-4
    nq = model.nq
    # the gap measured here again: the manifold difference of plan and re-simulation at every node
    dq = np.array([pin.difference(model, a[:nq], b[:nq]) for a, b in zip(plan.xs, plan.resimulated)])
    dv = plan.resimulated[:, nq:] - plan.xs[:, nq:]
    assert np.max(np.abs(dq)) <= 1e-4 * max(1.0, np.max(np.abs(plan.xs[:, :nq])))
    assert np.max(np.abs(dv)) <= 1e-4 * np.max(np.abs(plan.xs[:, nq:]))
    assert plan.residual <= plan.tolerance
    assert np.max(np.abs(plan.resimulated[-1, nq:][plan.target_v])) <= 1.01 * plan.tolerance
    assert plan.converged and plan.iterations > 0 and plan.solve_s > 0
    assert plan.K.shape == (len(plan.us), model.nv, 2 * model.nv)


@pytest.fixture(scope="module")
def body_plan():
    model = lone_body()
    lower, upper = body_box()
    v0 = np.r_[np.zeros(3), W_BODY]
    plan = plan_min_time(model, pin.neutral(model), v0, lower, upper, target="rest", tolerance=1e-4,
                         horizon_cap=20.0, node_dt=0.05)
    return model, plan, lower, upper


def test_lone_body_stops_in_its_closed_form_time(body_plan):
    model, plan, lower, upper = body_plan
    h0 = I_BODY * W_BODY
    bound = np.max(np.abs(h0)) / TAU_BODY  # 1.5 s
    assert abs(plan.horizon - bound) <= 5e-3 * bound
    assert_plan_sound(model, plan, lower, upper)
    # the plan kept is on nodes of at most node_dt (the search may run on coarser ones)
    assert np.max(np.diff(plan.times)) <= 0.05 + 1e-12
    # the slowest axis is driven at the bound against its momentum all the way
    slow = 3 + int(np.argmax(np.abs(h0)))
    assert np.allclose(plan.applied[:, slow], -np.sign(h0[slow - 3]) * TAU_BODY, rtol=1e-6)
    # the body-axis momentum changes by the applied moment's impulse, node by node (spherical: h' = tau)
    h = I_BODY * plan.resimulated[:, 10:13]
    impulse = np.cumsum(plan.applied[:, 3:] * np.diff(plan.times)[:, None], axis=0)
    assert np.max(np.abs(h[1:] - h0 - impulse)) <= 1e-9 * np.linalg.norm(h0)


def test_a_coarse_minimum_the_fine_grid_misses_grows_until_reached(monkeypatch):
    """The search's minimum on coarse nodes, not reached when solved on the fine grid (forced here): the
    horizon grows until the fine grid reaches it, and that plan, sound, is the one returned."""
    from vmscap.detumble import optimal

    solve, refused = optimal._solve, []

    def first_fine_refused(prob, horizon, n, *args, **kwargs):
        s = solve(prob, horizon, n, *args, **kwargs)
        if args[-1] == 1.0 and not refused:  # the fine grid's first solve (reach = the whole tolerance)
            refused.append(horizon)
            return dataclasses.replace(s, residual=np.inf)
        return s

    monkeypatch.setattr(optimal, "_solve", first_fine_refused)
    model = lone_body()
    lower, upper = body_box()
    v0 = np.r_[np.zeros(3), W_BODY]
    plan = plan_min_time(model, pin.neutral(model), v0, lower, upper, target="rest", tolerance=1e-4,
                         horizon_cap=20.0, node_dt=0.05)
    assert len(refused) == 1 and plan.horizon > refused[0]
    assert plan.horizon <= (1 + 2e-3) * refused[0] * (1 + 1e-12)  # the first step: the search's tolerance
    assert np.max(np.diff(plan.times)) <= 0.05 + 1e-12
    assert_plan_sound(model, plan, lower, upper)


def test_too_short_a_horizon_says_so():
    model = lone_body()
    lower, upper = body_box()
    v0 = np.r_[np.zeros(3), W_BODY]
    with pytest.raises(OptimalControlError) as err:
        plan_min_time(model, pin.neutral(model), v0, lower, upper, target="rest", tolerance=1e-4,
                      horizon_cap=1.0, node_dt=0.05)
    assert err.value.exit_code == 3
    # 1 s of 0.1 N m leaves 0.05 N m s of the slowest axis's 0.15: 1/60 rad/s at best
    assert err.value.residual >= 0.9 * (0.15 - TAU_BODY * 1.0) / I_BODY
    assert "horizon" in str(err.value) and "residual" in str(err.value)


def test_an_unactuated_moving_dof_cannot_rest():
    model = lone_body()
    v0 = np.r_[0.01, 0.0, 0.0, W_BODY]  # drifting, and no force to stop it
    lower, upper = body_box()
    with pytest.raises(OptimalControlError):
        plan_min_time(model, pin.neutral(model), v0, lower, upper, target="rest", tolerance=1e-4,
                      horizon_cap=20.0, node_dt=0.05)


def welded(sc):
    """A scenario's post-capture tree (weld) and its state just after the impact."""
    post = sc.captured("weld")
    q0, v0 = post.initial_state(sc.impact("weld"))
    return post, q0, v0


# --- the 7-DoF space robot, free-floating, rigidised within +-5 N m ---

@pytest.fixture(scope="module")
def robot_plan(robot):
    post, q0, v0 = welded(robot)
    model = post.tree.pinocchio_model
    tau = 5.0
    upper = np.r_[np.zeros(6), tau * np.ones(7)]
    plan = plan_min_time(model, q0, v0, -upper, upper, target="rigidise", arm_v=np.arange(6, 13),
                         tolerance=1e-3, horizon_cap=30.0, node_dt=0.05, time_tolerance=2e-2, stall_window=20)
    return model, plan, -upper, upper, q0, v0, tau


def test_space_robot_rigidises_near_the_joint_momentum_estimate(robot_plan):
    model, plan, lower, upper, q0, v0, tau = robot_plan
    data = model.createData()
    M = pin.crba(model, data, q0)
    M = np.triu(M) + np.triu(M, 1).T
    Hb, Hbm, Hmm = M[:6, :6], M[:6, 6:], M[6:, 6:]
    H_star = Hmm - Hbm.T @ np.linalg.solve(Hb, Hbm)
    estimate = np.max(np.abs(H_star @ v0[6:])) / tau
    assert abs(plan.horizon - estimate) <= 0.10 * estimate
    assert_plan_sound(model, plan, lower, upper)


def assert_free_floating_laws(model: pin.Model, plan: OptimalPlan, planar: bool) -> None:
    """No joint torque moves the momentum of a free-floating stack (1e-9 of it, at every re-simulated
    node); rigidised, the stack turns at I_sys(q_T)^-1 h_tot, up to what the joint rates left within
    tolerance still carry (|I_sys^-1 A_m q-dot_m|, A_m the centroidal map of the joints)."""
    data = model.createData()
    nq = model.nq
    hg = np.array([pin.computeCentroidalMomentum(model, data, x[:nq], x[nq:]).vector.copy()
                   for x in plan.resimulated])
    assert np.max(np.abs(hg - hg[0])) <= 1e-9 * np.linalg.norm(hg[0])
    qT, vT = plan.resimulated[-1, :nq], plan.resimulated[-1, nq:]
    pin.ccrba(model, data, qT, vT)
    nb = 3 if planar else 6
    if planar:  # the plane's spin about z: the base's theta rate
        I_sys, h, omega = data.Ig.inertia[2:, 2:], hg[-1][5:], vT[2:3]
        carried = data.Ag[5:, nb:] @ vT[nb:]
    else:
        I_sys, h = data.Ig.inertia, hg[-1][3:]
        pin.forwardKinematics(model, data, qT)
        omega = data.oMi[1].rotation @ vT[3:6]  # the base's angular velocity, world axes
        carried = data.Ag[3:, nb:] @ vT[nb:]
    spin = np.linalg.solve(I_sys, h)
    left = np.linalg.solve(I_sys, carried)
    assert np.linalg.norm(omega - spin + left) <= 1e-6 * np.linalg.norm(spin)
    assert np.linalg.norm(omega - spin) <= np.linalg.norm(left) + 1e-6 * np.linalg.norm(spin)


def test_space_robot_keeps_its_momentum_and_spins_as_one_body(robot_plan):
    model, plan, *_ = robot_plan
    assert_free_floating_laws(model, plan, planar=False)


def test_planar_free_floating_rigidise_keeps_its_momentum(sim1):
    # the thesis's Simulation 1 (planar, weld), its 2 joints within +-4000 N m (its 419 t base and 3.3 t
    # satellite): the plane's momentum laws, and a plan that holds
    post, q0, v0 = welded(sim1)
    model = post.tree.pinocchio_model
    upper = np.r_[np.zeros(3), 4000.0 * np.ones(model.nv - 3)]
    plan = plan_min_time(model, q0, v0, -upper, upper, target="rigidise", arm_v=np.arange(3, model.nv),
                         tolerance=1e-3, horizon_cap=30.0, node_dt=0.05, time_tolerance=2e-2, stall_window=20)
    assert_plan_sound(model, plan, -upper, upper)
    assert_free_floating_laws(model, plan, planar=True)
    # the joint-momentum estimate is an estimate: the velocity terms move each joint's momentum too
    # (here the plan comes 13 % under it); it is no bound, but the plan does not exceed it
    assert plan.horizon <= 1.02 * plan.estimate


# --- Vyas et al. 2022's planar chaser brought to rest ---

F_BASE, TAU_BASE, TAU_JOINT = 2.0, 2.5, 0.5


def vyas_planar() -> pin.Model:
    """Vyas et al.'s system on the plane: 100 kg chaser (x, y, theta), links of 10 / 8 / 4 kg, a 50 kg,
    3 kg m^2 target welded at the tip. The lengths here are this test's own (1, 1, 0.5 m)."""
    m = pin.Model()
    m.gravity = pin.Motion.Zero()
    jx = m.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "base_x")
    jy = m.addJoint(jx, pin.JointModelPY(), pin.SE3.Identity(), "base_y")
    jt = m.addJoint(jy, pin.JointModelRZ(), pin.SE3.Identity(), "base_theta")
    m.appendBodyToJoint(jt, pin.Inertia(100.0, np.zeros(3), np.diag([10.0, 10.0, 16.7])), pin.SE3.Identity())
    parent, at = jt, pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.0]))
    for i, (mass, length) in enumerate([(10.0, 1.0), (8.0, 1.0), (4.0, 0.5)]):
        j = m.addJoint(parent, pin.JointModelRZ(), at, f"joint{i + 1}")
        rod = mass * length**2 / 12
        m.appendBodyToJoint(j, pin.Inertia(mass, np.array([length / 2, 0, 0]), np.diag([1e-3, rod, rod])),
                            pin.SE3.Identity())
        parent, at = j, pin.SE3(np.eye(3), np.array([length, 0.0, 0.0]))
    m.appendBodyToJoint(parent, pin.Inertia(50.0, np.array([1.0, 0, 0]), 3.0 * np.eye(3)), pin.SE3.Identity())
    return m


def test_vyas_planar_chaser_comes_to_rest():
    model = vyas_planar()
    q0 = np.array([0.0, 0.0, 0.0, 0.6, -0.9, 0.4])
    v0 = np.r_[np.zeros(5), np.deg2rad(5.0)]  # the target tumbling at 5 deg/s at the tip
    upper = np.array([F_BASE, F_BASE, TAU_BASE, TAU_JOINT, TAU_JOINT, TAU_JOINT])
    plan = plan_min_time(model, q0, v0, -upper, upper, target="rest", tolerance=1e-3, horizon_cap=120.0,
                         node_dt=0.5, time_tolerance=3e-2, stall_window=20)
    assert_plan_sound(model, plan, -upper, upper)
    data = model.createData()
    nq = model.nq
    p = np.array([pin.computeCentroidalMomentum(model, data, x[:nq], x[nq:]).linear[:2].copy()
                  for x in plan.resimulated])
    # only the base force moves the linear momentum: its impulse, node by node, and the time it needs
    impulse = np.cumsum(plan.applied[:, :2] * np.diff(plan.times)[:, None], axis=0)
    assert np.max(np.abs(p[1:] - p[0] - impulse)) <= 1e-9 * np.linalg.norm(p[0])
    assert plan.horizon >= np.max(np.abs(p[0])) / F_BASE


# --- a bound on the grasp wrench ---

def test_lone_body_under_a_moment_norm_bound_stops_in_h_over_tau():
    # the moment bounded in norm (the box on each axis twice as wide): |h0| / tau, the moment opposing h
    # (Aghili 2009), the bound holding at every node
    model = lone_body()
    frame = model.addFrame(pin.Frame("satellite", 1, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    inertia = pin.Inertia(10.0, np.zeros(3), I_BODY * np.eye(3))
    lower, upper = body_box()
    v0 = np.r_[np.zeros(3), W_BODY]
    plan = plan_min_time(model, pin.neutral(model), v0, 2 * lower, 2 * upper, target="rest", tolerance=1e-4,
                         horizon_cap=20.0, node_dt=0.1, grasp_frame=frame, grasp_inertia=inertia,
                         grasp_moment_limit=TAU_BODY, time_tolerance=3e-3)
    h0 = I_BODY * W_BODY
    bound = np.linalg.norm(h0) / TAU_BODY
    assert abs(plan.horizon - bound) <= 5e-3 * bound
    assert_plan_sound(model, plan, 2 * lower, 2 * upper)
    # a lone body's grasp moment is the moment applied to it
    moment = plan.applied[:, 3:]
    assert np.max(np.linalg.norm(moment, axis=1)) <= TAU_BODY
    assert plan.grasp_peaks["moment"] <= TAU_BODY
    opposing = -(moment @ h0) / (np.linalg.norm(moment, axis=1) * np.linalg.norm(h0))
    assert np.min(opposing) >= 1 - 1e-6


def test_grasp_wrench_is_the_satellite_s_newton_euler_with_its_derivatives(robot):
    import crocoddyl

    from vmscap.detumble.optimal import GraspWrench, _crocoddyl_model

    post, q0, v0 = welded(robot)
    model = _crocoddyl_model(post.tree.pinocchio_model)
    state = crocoddyl.StateMultibody(model)
    inertia = pin.Inertia(457.0, np.array([0.1, -0.2, 0.3]), np.diag([50.0, 60.0, 70.0]))
    res = GraspWrench(state, model, post.satellite_frame, inertia, ("moment", "force"), [5.0, 20.0])
    data = res.createData(crocoddyl.DataCollectorAbstract())
    x = np.r_[q0, v0]
    u = np.random.default_rng(0).normal(size=model.nv) * 3.0
    # the wrench against its definition, from the satellite's motion as Pinocchio's frame kinematics give it
    d = model.createData()
    a = pin.aba(model, d, q0, v0, u)
    pin.forwardKinematics(model, d, q0, v0, a)
    vel = pin.getFrameVelocity(model, d, post.satellite_frame, pin.LOCAL)
    acc = pin.getFrameAcceleration(model, d, post.satellite_frame, pin.LOCAL)
    w_frame = inertia * acc + vel.cross(inertia * vel)
    com = pin.SE3(np.eye(3), inertia.lever)
    w_com = com.actInv(w_frame)  # the same wrench about the centre of mass
    res.calc(data, x, u)
    assert np.allclose(data.r, [np.linalg.norm(w_com.angular) / 5.0, np.linalg.norm(w_com.linear) / 20.0],
                       rtol=1e-12)
    # analytic derivatives against central differences on the state's manifold
    res.calcDiff(data, x, u)
    Rx, Ru = np.array(data.Rx), np.array(data.Ru)
    eps = 1e-6
    num_x = np.empty_like(Rx)
    for i in range(state.ndx):
        e = np.zeros(state.ndx)
        e[i] = eps
        res.calc(data, state.integrate(x, e), u)
        plus = np.array(data.r)
        res.calc(data, state.integrate(x, -e), u)
        num_x[:, i] = (plus - np.array(data.r)) / (2 * eps)
    num_u = np.empty_like(Ru)
    for i in range(model.nv):
        e = np.zeros(model.nv)
        e[i] = eps
        res.calc(data, x, u + e)
        plus = np.array(data.r)
        res.calc(data, x, u - e)
        num_u[:, i] = (plus - np.array(data.r)) / (2 * eps)
    assert np.max(np.abs(Rx - num_x)) <= 1e-6 * np.max(np.abs(num_x))
    assert np.max(np.abs(Ru - num_u)) <= 1e-6 * np.max(np.abs(num_u))
