"""Detumbling after a hinge capture: the satellite on a frictionless joint at the grasp (unactuated).

Independent truth: the stack's angular momentum is kept by joint torques (free-floating); the hinge
transmits no moment about its axis (the plane's z; a ball: none at all) at its point, read from
the reported grasp wrench shifted from the satellite's centre to the hinge's point, and the wrench
equals the force RNEA finds through the hinge's joint; rigidised, the stack turns at
I_sys(q_T)^-1 h_G with I_sys summed body by body (parallel axes, `test_detumble._locked_inertia`).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pinocchio as pin
import pytest
from test_detumble import _locked_inertia

from vmscap.detumble.core import _check_hinge_lever
from vmscap.detumble.stack import Stack
from vmscap.errors import UserError


def hinged(sc):
    return sc.with_simulation(capture="hinge")


@pytest.fixture(scope="module")
def sim1_hinge(sim1):
    return hinged(sim1)


@pytest.fixture(scope="module")
def robot_hinge(robot):
    return hinged(robot)


def _stack(sc):
    return Stack(sc.captured("hinge"), sc.vms, sc.spec.actuation)


def _check_the_hinge_wrench(sc, result, axial):
    """At every sample: the grasp wrench is the hinge's (RNEA), and its moment about the hinge's point
    has no component along the hinge's free axes (`axial`: the plane's z, or all three of a ball)."""
    stack = _stack(sc)
    worst = 0.0
    for q, v, u, w in zip(result.q, result.v, result.u, result.grasp):
        a = stack.forward_dynamics(q, v, u)
        f_hinge = stack.hinge_wrench(q, v, a)
        c, _ = stack.satellite_centre(q, v)
        g = stack.frame_placement_of_joint(stack.hinge_joint, q)
        moment_at_hinge = w[3:] + np.cross(c - g, w[:3])  # shift the moment from the centre to the point
        scale = np.linalg.norm(w[:3]) * np.linalg.norm(c - g) + np.linalg.norm(w[3:]) + 1e-300
        assert np.linalg.norm(f_hinge[:3] - w[:3]) <= 1e-8 * (np.linalg.norm(w[:3]) + 1e-300) + 1e-9
        assert np.linalg.norm(f_hinge[3:] - moment_at_hinge) <= 1e-8 * scale + 1e-9
        worst = max(worst, float(np.abs(moment_at_hinge[axial]).max()) / scale)
    assert worst <= 1e-9
    assert np.abs(result.grasp[:, 3:]).max() > 1e-3  # yet the hinge's force turns the satellite about its centre


def test_hold_on_a_planar_hinge_holds_the_arm_and_lets_the_satellite_swing(sim1_hinge):
    result = sim1_hinge.detumble("hold", joint_torque_limit=2000.0)
    assert result.target == "arm"
    assert np.abs(result.final_joint_rates).max() <= result.tolerance
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    _check_the_hinge_wrench(sim1_hinge, result, [2])


def test_hold_on_a_3d_ball_hinge_transmits_no_moment_at_the_grasp(robot_hinge):
    result = robot_hinge.detumble("hold", joint_torque_limit=5.0, horizon=3.0, settle=3.0, tolerance=10.0)
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    _check_the_hinge_wrench(robot_hinge, result, [0, 1, 2])


@pytest.mark.parametrize("case,limit,axial", [("sim1_hinge", 2000.0, [2]), ("robot_hinge", 5.0, [0, 1, 2])])
def test_qp_on_a_hinge_stops_the_arm_within_its_box(case, limit, axial, request):
    """The qp law on a hinge: the arm's joint rates stopped (the satellite swings on), every torque
    within its limit at every sample, the stack's momentum untouched, the hinge's wrench."""
    sc = request.getfixturevalue(case)
    result = sc.detumble("qp", joint_torque_limit=limit)
    assert result.target == "arm"
    assert np.abs(result.final_joint_rates).max() <= result.tolerance
    assert np.all(result.peak_joint_torque <= limit * (1 + 1e-9))
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    _check_the_hinge_wrench(sc, result, axial)


def test_aghili_on_a_planar_hinge_stops_the_satellite_through_the_lever(vyas):
    """Vyas's target on a hinge 0.35 m from its centre: the only moment about the centre is the
    lever's r x F, held within 1 % of the 0.1 N m bound at each step's start and end; the spin
    stops, no sooner than |dh_s| / tau_b allows."""
    sc = hinged(vyas)
    result = sc.detumble("aghili", actuation="none", grasp_moment_limit=0.1)
    assert result.peak_grasp_moment <= 0.1 * 1.01
    assert np.abs(result.final_satellite_angular_velocity).max() <= result.tolerance
    stack = _stack(sc)
    k = int(np.searchsorted(result.t, result.time_to_rest))
    h0, hT = (np.linalg.norm(stack.satellite_angular_momentum(result.q[i], result.v[i])) for i in (0, k))
    assert result.time_to_rest * 0.1 * 1.01 >= h0 - hT
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    _check_the_hinge_wrench(sc, result, [2])


def test_aghili_on_simulation_1_s_hinge_takes_the_spin_at_the_bound(sim1_hinge):
    """Simulation 1's 3000 kg disk on a hinge 0.12 m from its centre, joints +-2000 N m, a 0.2 N m
    bound: the hinge's force must decelerate the satellite's 0.9 m/s along the lever while its
    perpendicular part, r x F, is the moment. Euler's law for the satellite alone: |h_s| falls by
    at most tau_b per second, and Aghili's closed form |h_s(t)| = |h_0| - tau_b t when the moment
    rides on the bound; the law stays within 10 % of that line at every sample until the spin is
    within tolerance (the weighted objective before put +tau_b on it, the wrong sign: exit 3)."""
    tau_b = 0.2
    result = sim1_hinge.detumble("aghili", joint_torque_limit=2000.0, grasp_moment_limit=tau_b)
    assert result.peak_grasp_moment <= tau_b * 1.01
    assert np.all(result.peak_joint_torque <= 2000.0 * (1 + 1e-9))
    assert np.abs(result.final_satellite_angular_velocity).max() <= result.tolerance
    stack = _stack(sim1_hinge)
    h = np.array([np.linalg.norm(stack.satellite_angular_momentum(q, v)) for q, v in zip(result.q, result.v)])
    inertia = sim1_hinge.satellite.inertia.rotational[2, 2]
    taking = result.t <= result.time_to_rest
    line = h[0] - tau_b * result.t[taking]
    assert np.all(h[taking] >= line - 0.01 * tau_b * result.t[taking] - 1e-12)  # no faster than the bound
    assert np.all(h[taking] <= h[0] - 0.9 * tau_b * result.t[taking] + 1e-12)  # at >= 90 % of it
    # the time to rest: Aghili's |h_0| / tau_b less what the tolerance leaves, I tol / tau_b
    least = (h[0] - inertia * result.tolerance) / tau_b
    assert least - 0.01 <= result.time_to_rest <= least / 0.9 + 0.01  # (one control step)
    H = result.angular_momentum
    assert np.abs(H - H[0]).max() <= 1e-9 * np.linalg.norm(H[0])
    _check_the_hinge_wrench(sim1_hinge, result, [2])


def test_a_step_s_qp_that_proxsuite_calls_infeasible_is_solved():
    """A step of Simulation 1's hinge (t = 0.12 s, the weighted objective of before): the moment
    bound at the step's start and its end are near-parallel cuts, and proxsuite called the QP
    primal-infeasible (the law then took the least moment, counted a violation). The answer must
    meet box, power and both bounds, at the optimum SciPy's SLSQP finds from HiGHS's feasible point
    (an independent solver: its objective no lower than ours)."""
    from scipy.optimize import linprog, minimize

    from vmscap.detumble.laws import QPLaw

    A = np.array([[0.0, 0.0], [0.0, 0.0], [1.7632470101172805e-04, -1.9535051989905372e-01],
                  [9.9999918530168971e-02, 9.0260603069501258e-05], [9.0260603069493073e-05, 8.1469831092465912e-08],
                  [-1.2284091112920845e-19, -1.1087703753291418e-22]])
    b = np.array([0.0, 0.0, -8.3864083002852627e+00, 6.8818757280527251e+01, -7.9732490726659365e+04,
                  -1.6244209340634893e+03])
    lo, hi = np.full(2, -2000.0), np.full(2, 2000.0)
    rates = np.array([-0.07663258718804125, 0.15256979064893952])
    maps = []
    for row, offset in (([1.7632470101172806e-05, -1.9535051989905374e-02], 0.7386418300285263),
                        ([1.9343420218122737e-05, -1.9536692347178964e-02], 0.7386801749201074)):
        G, wc = np.zeros((6, 2)), np.zeros(6)
        G[5], wc[5] = row, offset
        maps.append((G, wc))
    law = SimpleNamespace(bounds=SimpleNamespace(grasp_force=None, grasp_moment=0.1), violations=0)
    u = QPLaw._solve(law, A, b, lo, hi, maps, 0.12, rates)
    assert law.violations == 0
    assert np.all(np.abs(u) <= 2000.0) and rates @ u <= 1e-9 * np.linalg.norm(rates) * np.linalg.norm(u)
    assert all(abs(G[5] @ u + wc[5]) <= 0.1 * (1 + 1e-5) for G, wc in maps)
    rows = [G[5] for G, _ in maps] + [-G[5] for G, _ in maps] + [rates]
    ub = [0.1 - wc[5] for _, wc in maps] + [0.1 + wc[5] for _, wc in maps] + [0.0]
    start = linprog(np.zeros(2), A_ub=np.array(rows), b_ub=np.array(ub), bounds=[(-2000, 2000)] * 2, method="highs").x
    n = np.array(rows)
    truth = minimize(lambda x: float(np.sum((A @ x - b) ** 2)), start, method="SLSQP", bounds=[(-2000, 2000)] * 2,
                     constraints=[{"type": "ineq", "fun": lambda x: np.array(ub) - n @ x}], options={"ftol": 1e-14})
    assert truth.success and np.all(n @ truth.x <= np.array(ub) + 1e-9)
    cost = float(np.sum((A @ u - b) ** 2))
    assert cost <= truth.fun * (1 + 1e-6)


def test_aghili_on_a_ball_hinge_is_refused(robot_hinge, vyas):
    with pytest.raises(UserError, match="ball hinge") as info:
        robot_hinge.detumble("aghili", joint_torque_limit=5.0, grasp_moment_limit=5.0)
    assert info.value.exit_code == 2 and "\n" not in str(info.value)
    with pytest.raises(UserError, match="qp law cannot stop"):
        hinged(vyas).detumble("qp", target="rest")  # thrusters, yet the hinge's swing stays


def test_optimal_rigidises_a_planar_hinge_and_the_stack_turns_at_i_sys_inverse_h(sim1_hinge):
    """Simulation 1 on a hinge, joints +-2000 N m: crocoddyl's plan over the underactuated stack stops
    the arm's rates and the hinge's, re-simulated in vmscap's integrator; the stack then turns at
    I_sys(q_T)^-1 h_G (body by body) up to what the residual relative rates leave: the deviation is
    I_sys^-1 A_rel v_rel (A_rel the centroidal map's columns of the relative rates), no more."""
    result = sim1_hinge.detumble("optimal", joint_torque_limit=2000.0)
    assert result.target == "rigidise" and set(_stack(sim1_hinge).hinge_v) <= set(result.target_v)
    stack = _stack(sim1_hinge)
    q, v = result.q[-1], result.v[-1]
    rel = np.concatenate([stack.arm_v, stack.hinge_v])
    assert np.abs(v[rel]).max() <= result.tolerance
    I_sys, centre = _locked_inertia(stack, q)
    p = stack.momentum(q, v)[0]
    h_G = result.angular_momentum[-1] - np.cross(centre, p)
    omega = stack.base_rotation(q) @ np.array([0.0, 0.0, v[stack.base_angular[0]]])
    expected = np.linalg.solve(I_sys, h_G)
    model = stack.pinocchio_model
    A_rel = pin.computeCentroidalMap(model, model.createData(), q)[3:, rel]
    allowed = np.linalg.norm(np.linalg.solve(I_sys, A_rel @ v[rel]))
    assert np.linalg.norm(omega - expected) <= allowed * (1 + 1e-6) + 1e-9 * np.linalg.norm(expected)
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    assert np.all(result.peak_joint_torque <= 2000.0 * (1 + 1e-9))
    _check_the_hinge_wrench(sim1_hinge, result, [2])


def test_a_pinv_capture_is_refused_in_one_line(sim1):
    sc = sim1.with_simulation(capture="pinv")
    with pytest.raises(UserError, match="capture = 'pinv'") as info:
        sc.detumble("qp", joint_torque_limit=2000.0)
    assert info.value.exit_code == 2 and "\n" not in str(info.value)


def test_a_hinge_at_the_satellite_s_centre_is_refused():
    """No lever: the hinge's force passes through the centre and cannot turn the satellite."""
    body = SimpleNamespace(rotational=np.diag([3.0, 3.0, 3.0]), mass=50.0)
    at_centre = SimpleNamespace(hinge_v=np.array([5]), hinge_offset=lambda: np.zeros(3), satellite_body=body)
    sc = SimpleNamespace(spec=SimpleNamespace(path="x.toml"))
    with pytest.raises(UserError, match="centre of mass"):
        _check_hinge_lever(sc, at_centre)
    off = SimpleNamespace(hinge_v=np.array([5]), hinge_offset=lambda: np.array([0.1, 0, 0]), satellite_body=body)
    _check_hinge_lever(sc, off)  # a lever: accepted


def test_optimal_on_a_ball_hinge_says_why_no_plan_came(robot_hinge, monkeypatch):
    """The search's failure on the space robot's ball hinge (minutes of solves: stood in for here) reaches
    the user with the reason that is the hinge's, and the laws that do work on it; the exit code stays 3."""
    import vmscap.detumble.optimal as optimal
    from vmscap.errors import NotConverged

    seen = {}

    def fake(model, q0, v0, lower, upper, **kw):
        seen.update(kw)
        raise optimal.OptimalControlError("the target is not reached within the horizon cap (60 s)", 0.019, 60.0)

    monkeypatch.setattr(optimal, "plan_min_time", fake)
    with pytest.raises(optimal.OptimalControlError, match="ball hinge passes no moment") as info:
        robot_hinge.detumble("optimal", joint_torque_limit=5.0)
    assert isinstance(info.value, NotConverged) and "--law qp" in str(info.value)
    assert info.value.residual == 0.019 and info.value.horizon == 60.0
    assert set(_stack(robot_hinge).hinge_v) <= set(seen["target_v"])  # the hinge's rates are the target's
