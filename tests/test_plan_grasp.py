"""Grasp planning against independent truth: Yoshida's extended inversed inertia tensor written out
from the mass matrices and Jacobians, momentum, the pose the self-motion must hold, and a
brute-force grid of the objective over the same window and manifold."""

from __future__ import annotations

import numpy as np
import pytest

from vmscap.errors import UserError
from vmscap.plan.grasp import GraspKinematics, GraspSearch, Objective, candidate_impact
from vmscap.plan.tumble import TargetState, propagate


def _angle(R):
    """The rotation angle of R, atan2(|vee(R - R^T)| / 2, (tr R - 1) / 2): accurate down to
    round-off (arccos of the trace alone cannot tell 1e-14 rad from 1.5e-8: one ulp of its cosine)."""
    axis = np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    return float(np.arctan2(0.5 * np.linalg.norm(axis), 0.5 * (np.trace(R) - 1.0)))


def _miss(vms, q, target):
    p, R = vms.frame_placement(vms.ee_frame, q)
    return float(np.linalg.norm(p - target[0])), _angle(target[1].T @ R)


def _target(sc, t):
    """The satellite's pose, twist and grasp frame at t, propagated torque-free from the scenario."""
    tb = propagate(TargetState.from_scenario(sc), [t])
    psi, twist = tb.pose(0, sc.kinematics), tb.twist(0, sc.kinematics)
    return psi, twist, sc.satellite.frame_placement(sc.satellite.contact_frame, psi)


def _eiit(sc, q_vms, psi, v_vms, v_sat):
    """P = (G_r + G_t)^-1 (v_t - v_r), G = J H^-1 J^T (Nenchev & Yoshida 1999), and the VMS's
    velocity jump H_r^-1 J_r^T P, from the two bodies' own mass matrices and Jacobians."""
    vms, sat = sc.vms, sc.satellite
    rows = (0, 1, 2, 3, 4, 5)
    H_r, H_t = vms.mass_matrix(q_vms), sat.mass_matrix(psi)
    J_r = vms.frame_jacobian(vms.ee_frame, q_vms, rows)
    J_t = sat.frame_jacobian(sat.contact_frame, psi, rows)
    G_r = J_r @ np.linalg.solve(H_r, J_r.T)
    G_t = J_t @ np.linalg.solve(H_t, J_t.T)
    P = np.linalg.solve(G_r + G_t, J_t @ v_sat - J_r @ v_vms)
    return P, np.linalg.solve(H_r, J_r.T @ P)


@pytest.mark.parametrize("moving", [False, True], ids=["arm at rest", "arm moving"])
def test_weld_impulse_is_the_extended_inversed_inertia_tensors(robot, moving):
    gk = GraspKinematics(robot, "weld")
    psi, twist, target = _target(robot, 4.0)
    q, miss = gk.solve(robot.p0, target)
    assert miss <= 1e-10
    v_vms = np.zeros(robot.vms.nv)
    if moving:
        v_vms[robot.vms.base_v.stop:] = np.linspace(-0.05, 0.05, 7)
    hit = candidate_impact(robot, q, psi, twist, "weld", 0.0, v_vms=v_vms)
    P, jump = _eiit(robot, q, psi, v_vms, robot.satellite.local_velocity(psi, twist))
    assert np.linalg.norm(hit.impulse - P) <= 1e-10 * np.linalg.norm(P)
    dv = hit.velocity[: robot.vms.nv] - hit.velocity_before[: robot.vms.nv]
    assert np.linalg.norm(dv[robot.vms.base_v] - jump[robot.vms.base_v]) <= 1e-10 * np.linalg.norm(jump[robot.vms.base_v])
    assert np.linalg.norm(dv - jump) <= 1e-10 * np.linalg.norm(jump)


def test_zero_relative_velocity_gives_zero_impulse(robot):
    psi, twist, target = _target(robot, 4.0)
    q, _ = GraspKinematics(robot, "weld").solve(robot.p0, target)
    sat = robot.satellite
    v_sat = sat.local_velocity(psi, twist)
    v_t = sat.frame_jacobian(sat.contact_frame, psi, (0, 1, 2, 3, 4, 5)) @ v_sat
    J_r = robot.vms.frame_jacobian(robot.vms.ee_frame, q, (0, 1, 2, 3, 4, 5))
    v_vms = np.linalg.lstsq(J_r, v_t, rcond=None)[0]  # the end-effector moving with the grasp frame
    hit = candidate_impact(robot, q, psi, twist, "weld", 0.0, v_vms=v_vms)
    shipped = np.linalg.norm(robot.impact().impulse)
    assert np.linalg.norm(hit.impulse) <= 1e-12 * shipped
    assert abs(hit.energy_loss) <= 1e-12 * robot.impact().kinetic_energy.before


def test_self_motion_holds_the_grasp_pose_within_the_joint_limits(panda):
    gk = GraspKinematics(panda, "weld")
    _, _, target = _target(panda, 0.0)
    limits = panda.vms.joint_limits()
    points = gk.manifold(panda.p0, target)
    arms = np.array([q[panda.vms.base_q.stop:] for _, q, _ in points])
    assert np.ptp(arms, axis=0).max() > 0.5  # it does move the arm
    for _, q, _ in points:
        position, rotation = _miss(panda.vms, q, target)
        assert position <= 1e-10 and rotation <= 1e-10
        assert np.all(q[panda.vms.base_q] == panda.p0[panda.vms.base_q])  # the base stays put
    assert np.all(arms >= limits.lower) and np.all(arms <= limits.upper)
    assert np.isfinite(limits.lower).all()  # the Panda's limits are real ones: the test can fail


def test_an_arm_without_redundancy_asked_for_self_motion_is_an_error(ur5):
    with pytest.raises(UserError, match="no redundancy"):
        GraspSearch(ur5, TargetState.from_scenario(ur5), Objective.parse("impulse"), "weld", self_motion=True)


def test_unknown_objective_is_an_error():
    with pytest.raises(UserError, match="unknown objective 'speed'"):
        Objective.parse("speed")
    assert Objective.parse("impulse=1,base-rate=100")({"impulse": 2.0, "base-rate": 0.01}) == pytest.approx(3.0)
    from vmscap.config.spec import PLAN_OBJECTIVES
    from vmscap.plan import OBJECTIVES

    assert tuple(OBJECTIVES) == PLAN_OBJECTIVES  # a [plan] table accepts exactly what the planner knows


def _walk(sc, q, target, step, arc):
    """The test's own self-motion sampling: null-space predictor, Gauss-Newton corrector."""
    arm = slice(sc.vms.base_q.stop, sc.vms.nq)
    cols = slice(sc.vms.base_v.stop, sc.vms.nv)

    def error(x):
        p, R = sc.vms.frame_placement(sc.vms.ee_frame, x)
        w = R @ target[1].T  # R_ee R_target^T: the rotation still to undo, world axes
        angle = _angle(w)
        axis = np.array([w[2, 1] - w[1, 2], w[0, 2] - w[2, 0], w[1, 0] - w[0, 1]])
        rot = axis * (0.5 if angle < 1e-9 else angle / (2 * np.sin(angle)))
        return np.concatenate([target[0] - p, -rot])

    def correct(x):
        for _ in range(30):
            e = error(x)
            if np.linalg.norm(e) < 1e-12:
                return x
            J = sc.vms.frame_jacobian(sc.vms.ee_frame, x, (0, 1, 2, 3, 4, 5))[:, cols]
            x = x.copy()
            x[arm] += np.linalg.lstsq(J, e, rcond=None)[0]
        return x if np.linalg.norm(error(x)) < 1e-10 else None

    out = []
    for sign in (1.0, -1.0):
        x, d, s = q.copy(), None, 0.0
        while s < arc:
            n = np.linalg.svd(sc.vms.frame_jacobian(sc.vms.ee_frame, x, (0, 1, 2, 3, 4, 5))[:, cols])[2][-1]
            d = sign * n * np.sign(n[np.argmax(np.abs(n))]) if d is None else (n if n @ d >= 0 else -n)
            nxt = x.copy()
            nxt[arm] += step * d
            nxt = correct(nxt)
            if nxt is None:
                break
            s += step
            x = nxt
            out.append(x)
            if sign > 0 and s > 3 * step and np.linalg.norm(x[arm] - q[arm]) < step:
                return out  # a loop: walked round
    return out


def test_optimum_is_no_worse_than_a_brute_force_grid_and_within_one_percent(robot):
    window = (2.0, 5.0)
    search = GraspSearch(robot, TargetState.from_scenario(robot), Objective.parse("impulse"), "weld")
    best, landscape, _, _ = search.run(window, samples=7)
    seed = robot.p0
    brute = np.inf
    for t in np.linspace(*window, 13):
        psi, twist, target = _target(robot, t)
        q, miss = GraspKinematics(robot, "weld").solve(seed, target)
        assert miss <= 1e-10
        seed = q
        for x in [q, *_walk(robot, q, target, 0.1, 4 * np.pi)]:
            hit = candidate_impact(robot, x, psi, twist, "weld", 0.0)
            brute = min(brute, float(np.linalg.norm(hit.impulse)))
    # the optimum re-evaluated here, at its own instant and configuration
    psi, twist, target = _target(robot, best.t)
    position, rotation = _miss(robot.vms, best.vms_position, target)
    assert position <= 1e-9 and rotation <= 1e-9
    found = float(np.linalg.norm(candidate_impact(robot, best.vms_position, psi, twist, "weld", 0.0).impulse))
    print("optimum", found, "brute force", brute)
    assert found <= brute * (1 + 1e-9)
    assert found >= 0.99 * brute
    assert np.nanmin(landscape.best_over_self_motion) >= found * (1 - 1e-9)


def test_momentum_is_conserved_across_every_candidate_impact(robot):
    search = GraspSearch(robot, TargetState.from_scenario(robot), Objective.parse("energy"), "weld")
    _, _, _, grid = search.run((2.0, 4.0), samples=3)
    system = robot.system
    count = 0
    for row in grid:
        for g in row:
            hit = candidate_impact(robot, g.vms_position, g.satellite_position, g.satellite_twist, "weld", 0.0)
            q = np.concatenate([g.vms_position, g.satellite_position])
            lin_b, ang_b = system.momentum(q, hit.velocity_before)
            lin_a, ang_a = system.momentum(q, hit.velocity)
            scale = np.linalg.norm(lin_b) + np.linalg.norm(ang_b)
            assert np.linalg.norm(lin_a - lin_b) <= 1e-12 * scale
            assert np.linalg.norm(ang_a - ang_b) <= 1e-12 * scale
            count += 1
    assert count > 50


def test_coarse_to_fine_finds_the_full_grids_optimum(robot, monkeypatch):
    """The self-motion walked at every other instant, then around the coarse minima, against the
    same grid walked at every instant: the same optimum, the same rows where it searched, and the
    full grid's best instant among them (over 1-27 s the landscape has several minima over t, and
    the best instant, 24 s, is not on the coarse grid: only the fine search around it finds it)."""
    import vmscap.plan.grasp as grasp

    search = GraspSearch(robot, TargetState.from_scenario(robot), Objective.parse("impulse"), "weld")
    best, landscape, _, grid = search.run((1.0, 27.0))
    monkeypatch.setattr(grasp, "COARSE_STRIDE", 1)
    full_best, full, _, full_grid = search.run((1.0, 27.0))
    assert len(landscape.times) < len(full.times)  # it did skip instants
    rows = np.searchsorted(full.times, landscape.times)
    assert np.array_equal(full.times[rows], landscape.times)
    assert np.array_equal(full.best_over_self_motion[rows], landscape.best_over_self_motion)
    assert full.times[np.argmin(full.best_over_self_motion)] in landscape.times
    assert best.t == full_best.t and best.objective == full_best.objective
    assert all(len(a) == len(b) for a, b in zip(grid, full_grid) if a)
