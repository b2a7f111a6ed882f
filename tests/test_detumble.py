"""Detumbling: the laws against closed forms and conservation laws, the limits at every sample, bad input.

Independent truth: Aghili 2009's closed form (a body under a bounded moment stops in |h0| / tau,
||h0||_inf / tau for a box); the conservation of the stack's angular momentum (body + wheels) under
joint and wheel torques; Delta h and Delta p equal to the thrusters' integrated wrench; the
free-floating stack's final spin I_sys(q_T)^-1 h_G with I_sys summed body by body (parallel axes);
the joint-momentum estimate max_j |(H* q-dot_0)_j| / tau_j.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap.cli import main
from vmscap.config.actuation import ActuationSpec
from vmscap.detumble import aghili_moment
from vmscap.detumble.run import run_law
from vmscap.detumble.stack import Stack
from vmscap.engine import Multibody
from vmscap.errors import NotConverged, UserError

VYAS = SCENARIOS / "vyas_detumble.toml"


def with_actuation(sc, spec: ActuationSpec):
    return dataclasses.replace(sc, spec=dataclasses.replace(sc.spec, actuation=spec))


# --- Aghili's closed form: a target alone under a bounded moment ------------------------------------


class _Alone:
    """A free rigid body (asymmetric, tumbling) under Aghili's moment, evaluated continuously; the
    last millisecond dead-beat."""

    sampled = False

    def __init__(self, body: Multibody, inertia, bound, norm):
        self.body, self.inertia, self.bound, self.norm = body, inertia, bound, norm

    def momentum(self, q, v):
        R = pin.Quaternion(q[3:7]).matrix()
        return R @ self.inertia @ v[3:]  # about the centre (at the joint's origin), world axes

    def __call__(self, t, q, v):
        R = pin.Quaternion(q[3:7]).matrix()
        n = aghili_moment(self.momentum(q, v), self.bound, self.norm, dt=1e-3)
        return np.concatenate([np.zeros(3), R.T @ n])  # a free-flyer's generalized force: body axes


@pytest.mark.parametrize("norm", ["2", "inf"])
def test_a_target_alone_stops_in_aghilis_time(norm):
    inertia = np.array([[3.0, 0.2, -0.1], [0.2, 4.0, 0.3], [-0.1, 0.3, 5.0]])
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
    model.appendBodyToJoint(joint, pin.Inertia(50.0, np.zeros(3), inertia), pin.SE3.Identity())
    body = Multibody(model)
    q0 = np.array([0, 0, 0, *pin.Quaternion(0.9, 0.1, -0.3, 0.2).normalized().coeffs()])
    v0 = np.array([0.0, 0.0, 0.0, 0.3, -0.2, 0.25])
    tau = 0.1
    law = _Alone(body, inertia, tau, norm)
    h0 = law.momentum(q0, v0)
    samples = run_law(body, law, q0, v0, 0.05, 60.0, lambda q, v: np.linalg.norm(law.momentum(q, v)) <= 1e-6 * np.linalg.norm(h0),
                      0.0, 1e-11, 1e-13)
    expected = (np.linalg.norm(h0) if norm == "2" else np.abs(h0).max()) / tau
    assert samples.reached == pytest.approx(expected, rel=5e-3)
    h = np.array([law.momentum(q, v) for q, v in zip(samples.Q, samples.V)])
    early = samples.t < 0.95 * expected
    if norm == "2":  # constant moment opposing h: h keeps its direction, its size falls at tau
        assert np.abs(np.cross(h[early], h0)).max() <= 1e-9 * np.linalg.norm(h0) ** 2
        assert np.abs(np.linalg.norm(h[early], axis=1) - (np.linalg.norm(h0) - tau * samples.t[early])).max() <= 1e-8
    else:  # each world component falls at tau until it is spent
        left = np.maximum(np.abs(h0) - tau * samples.t[early, None], 0)
        assert np.abs(np.abs(h[early]) - left).max() <= 1e-3 * tau  # the dead-beat millisecond of spent axes


# --- free-floating: rigidise, the stack then turns at I_sys^-1 h ----------------------------------


def _locked_inertia(stack, q):
    """The stack's inertia about its centre of mass, body by body (parallel axes)."""
    model = stack.pinocchio_model
    data = model.createData()
    pin.forwardKinematics(model, data, q)
    bodies = [(data.oMi[j], model.inertias[j]) for j in range(1, model.njoints)]
    mass = sum(Y.mass for _, Y in bodies)
    centre = sum(Y.mass * (M.act(Y.lever)) for M, Y in bodies) / mass
    out = np.zeros((3, 3))
    for M, Y in bodies:
        r = M.act(Y.lever) - centre
        out += M.rotation @ Y.inertia @ M.rotation.T + Y.mass * (r @ r * np.eye(3) - np.outer(r, r))
    return out, centre


def test_free_floating_rigidise_leaves_the_stack_turning_at_i_sys_inverse_h(robot):
    result = robot.detumble("qp", joint_torque_limit=5.0, tolerance=1e-9)
    stack = Stack(robot.captured("weld"), robot.vms, robot.spec.actuation)
    q, v = result.q[-1], result.v[-1]
    I_sys, centre = _locked_inertia(stack, q)
    p = stack.momentum(q, v)[0]
    h_G = result.angular_momentum[-1] - np.cross(centre, p)
    omega = stack.base_rotation(q) @ v[stack.base_angular]
    expected = np.linalg.solve(I_sys, h_G)
    assert np.linalg.norm(omega - expected) <= 1e-6 * np.linalg.norm(expected)
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])  # joint torques change no momentum
    assert np.all(result.peak_joint_torque <= 5.0 * (1 + 1e-9))


def test_joint_limited_rigidising_near_the_joint_momentum_estimate(vyas):
    result = vyas.detumble("qp", actuation="none")
    assert result.time_to_rest == pytest.approx(result.estimate, rel=0.10)
    # the estimate recomputed from the capture state by (4.25)'s Schur complement, not M^-1's block
    stack = Stack(vyas.captured("weld"), vyas.vms, ActuationSpec())
    M = stack.mass_matrix(result.q[0])
    a = stack.arm_v
    t = np.setdiff1d(np.arange(stack.nv), a)
    H_star = M[np.ix_(a, a)] - M[np.ix_(a, t)] @ np.linalg.solve(M[np.ix_(t, t)], M[np.ix_(t, a)])  # (4.25)
    assert result.estimate == pytest.approx(np.max(np.abs(H_star @ result.v[0, a]) / 0.5), rel=1e-12)


# --- wheels and thrusters ------------------------------------------------------------------------


def test_wheels_conserve_body_plus_wheel_momentum_and_stop_the_stack(robot):
    spec = ActuationSpec("wheels", wheel_torque=(5.0,) * 3, wheel_capacity=(60.0,) * 3, wheel_inertia=0.05)
    result = with_actuation(robot, spec).detumble("qp", joint_torque_limit=5.0)
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])
    assert np.abs(result.v[-1, result.target_v]).max() <= 1e-3
    assert np.abs(result.final_satellite_angular_velocity).max() <= 1e-3
    assert np.all(np.abs(result.wheel_momentum) <= 60.0 * 1.01)
    wheel_torque = result.u[:, -3:]
    assert np.all(np.abs(wheel_torque) <= 5.0 * (1 + 1e-9)) and np.abs(wheel_torque).max() > 1.0
    assert result.to_dict()["actuation"] == "wheels"


def test_thrusters_change_momentum_by_their_integrated_wrench(vyas):
    result = vyas.detumble("qp")

    stack = Stack(vyas.captured("weld"), vyas.vms, vyas.spec.actuation)
    h = result.angular_momentum
    p0, p1 = stack.momentum(result.q[0], result.v[0])[0], stack.momentum(result.q[-1], result.v[-1])[0]
    impulse = result.thruster_impulse
    assert np.abs(h[-1] - h[0] - impulse["moment"]).max() <= 1e-9 * np.linalg.norm(h[0])
    # against the largest impulse the force limit allows over the run (the capture leaves p ~ 0)
    assert np.abs(p1 - p0 - impulse["force"]).max() <= 1e-9 * 2.0 * result.t[-1]
    assert np.abs(h[0]).max() > 0.2 and np.abs(h[-1]).max() <= 1e-3 * np.abs(h[0]).max() * 10
    assert result.propellant_delta_v > 0
    box = np.abs(result.u[:, :3])  # the plane's base coordinates: F_x, F_y, tau_z
    assert np.all(box <= np.array([2.0, 2.0, 2.5]) * (1 + 1e-9))


def test_grasp_bounds_hold_at_every_sample(vyas):
    """At each step's start and end (the force held over it): within 1 % of the bounds."""
    result = vyas.detumble("qp", actuation="none", grasp_force_limit=0.5, grasp_moment_limit=0.3, horizon=20.0)
    assert result.peak_grasp_force <= 0.5 * 1.01 and result.peak_grasp_moment <= 0.3 * 1.01
    assert np.all(result.peak_joint_torque <= 0.5 * (1 + 1e-9))
    free = vyas.detumble("qp", actuation="none")
    assert free.peak_grasp_force > 0.5 * 1.3 and free.peak_grasp_moment > 0.3 * 1.3  # the bounds bind
    assert result.time_to_rest > free.time_to_rest


def test_aghili_on_the_free_floating_space_robot_holds_its_moment_bound(robot):
    """Aghili's law through a 7-DoF arm of +-5 N m joints at a 5 N m grasp-moment bound: the moment
    within 1 % of it at each step's start and end, the satellite's spin stopped no sooner than
    Aghili's |h_s0| / tau_b (a lower bound: no moment within the bound does it faster), the stack's
    momentum untouched by the joint torques."""
    result = robot.detumble("aghili", joint_torque_limit=5.0, grasp_moment_limit=5.0)
    assert result.peak_grasp_moment <= 5.0 * 1.01
    assert np.all(result.peak_joint_torque <= 5.0 * (1 + 1e-9))
    stack = Stack(robot.captured("weld"), robot.vms, robot.spec.actuation)
    k = int(np.searchsorted(result.t, result.time_to_rest))
    h0, hT = (np.linalg.norm(stack.satellite_angular_momentum(result.q[i], result.v[i])) for i in (0, k))
    assert result.time_to_rest * 5.0 * 1.01 >= h0 - hT  # |dh_s / dt| = |moment| <= tau_b
    assert result.time_to_rest <= 1.05 * h0 / 5.0  # measured 0.98 x Aghili's time (the 1e-3 rad/s tolerance ends it short)
    assert np.abs(result.final_satellite_angular_velocity).max() <= result.tolerance
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])


# --- the command and bad input -------------------------------------------------------------------


KEYS = ("law", "actuation", "time_to_rest", "bound", "estimate", "final_joint_rates", "final_satellite_angular_velocity",
        "angular_momentum", "peak_joint_torque", "joint_torque_limit", "peak_grasp_force", "peak_grasp_moment",
        "resimulation_gap", "solve_s")


def test_detumble_json_has_the_issues_keys(capsys, tmp_path):
    code = main(["detumble", str(VYAS), "--actuation", "none", "--json", "--out", str(tmp_path)])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    for key in KEYS:
        assert key in data
    assert set(data["angular_momentum"]) == {"before", "after"}
    assert list(data["joint_torque_limit"].values()) == [0.5, 0.5, 0.5]  # the URDF's effort
    assert (tmp_path / "detumble.png").stat().st_size > 1000
    header = (tmp_path / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert "grasp_force_x" in header and header[-3:] == ["torque_q1", "torque_q2", "torque_q3"]


@pytest.mark.parametrize("args,needle", [
    (["--joint-torque-limit", "0"], "--joint-torque-limit"),
    (["--joint-torque-limit", "nan"], "--joint-torque-limit"),
    (["--joint-torque-limit", "1,2"], "one per joint"),
    (["--grasp-moment-limit", "-1"], "--grasp-moment-limit"),
    (["--grasp-force-limit", "nan"], "--grasp-force-limit"),
    (["--tolerance", "0"], "--tolerance"),
    (["--law", "aghili", "--actuation", "none"], "--grasp-moment-limit"),
    (["--actuation", "wheels"], "wheel_torque"),
    (["--target", "rest", "--actuation", "none"], "unactuated base cannot stop"),
])
def test_bad_input_is_one_line_exit_2(capsys, args, needle):
    code = main(["detumble", str(VYAS), *args])
    err = capsys.readouterr().err
    assert code == 2 and needle in err and err.count("\n") == 1


def test_infeasible_requests_are_user_errors(robot, vyas):
    with pytest.raises(UserError, match="unactuated base cannot stop"):
        robot.detumble("qp", joint_torque_limit=5.0, target="rest")
    tiny = ActuationSpec("wheels", wheel_torque=(1.0,) * 3, wheel_capacity=(1.0,) * 3)
    with pytest.raises(UserError, match="exceeds what the wheels hold"):
        with_actuation(robot, tiny).detumble("qp", joint_torque_limit=5.0)
    with pytest.raises(UserError, match="horizon"):
        vyas.detumble("aghili", actuation="none", grasp_moment_limit=0.01, horizon=1.0)
    with pytest.raises(UserError, match="pinv"):  # no satellite body in the tree (hinge: test_detumble_hinge.py)
        vyas.with_simulation(capture="pinv").detumble("qp")


def test_a_law_that_misses_the_horizon_says_so_exit_3(vyas):
    with pytest.raises(NotConverged, match="residual") as info:
        vyas.detumble("hold", actuation="none", horizon=0.2)
    assert info.value.exit_code == 3


@pytest.mark.parametrize("lines,needle", [
    ('actuation = "jets"', "base.actuation"),
    ('actuation = "wheels"\nwheel_torque = 1.0', "base.wheel_capacity"),
    ('actuation = "wheels"\nwheel_torque = 0.0\nwheel_capacity = 1.0', "base.wheel_torque"),
    ('actuation = "thrusters"\nthruster_force = [1.0, 2.0, 3.0]\nthruster_torque = 1.0', "base.thruster_force"),
    ('actuation = "thrusters"\nthruster_force = nan\nthruster_torque = 1.0', "base.thruster_force"),
    ('mass = 100.0', "base"),  # a planar VMS's base is its URDF's: only actuators here
])
def test_base_actuation_keys_are_checked(tmp_path, lines, needle):
    text = VYAS.read_text().replace("../", str(SCENARIOS.parent) + "/")
    start, end = text.index("[base]"), text.index("[initial]")
    path = tmp_path / "case.toml"
    path.write_text(text[:start] + "[base]\n" + lines + "\n\n" + text[end:])
    with pytest.raises(UserError, match=needle.replace(".", r"\.")):
        vmscap.Scenario.load(path)


@pytest.mark.parametrize("guess", [25.0, 100.0])
def test_a_wrong_satellite_mass_in_the_law_still_rigidises_the_plant(vyas, guess):
    """The law's stack holds half or twice the true 50 kg; the plant (the true stack) still comes to
    rest, and the plant's momentum is still conserved (the law's model error is no external force)."""
    result = vyas.detumble("qp", actuation="none", guess_mass=guess)
    assert np.abs(result.v[-1, result.target_v]).max() <= 1e-3
    h = result.angular_momentum
    assert np.abs(h - h[0]).max() <= 1e-9 * np.linalg.norm(h[0])


def test_the_optimal_law_is_given_the_bounds_and_the_satellite_s_inertia(vyas, monkeypatch):
    """`Scenario.detumble("optimal", ...)` hands the solver the stack's box, the grasp bounds and the
    satellite's inertia at its frame (without it a grasp bound had no body to bound: a UserError).
    The solver itself is proven in test_detumble_optimal; here only what reaches it."""
    import vmscap.detumble.optimal as optimal

    seen = {}

    class Stop(Exception):
        pass

    def fake(model, q0, v0, lower, upper, **kw):
        seen.update(kw, lower=np.asarray(lower), upper=np.asarray(upper))
        raise Stop

    monkeypatch.setattr(optimal, "plan_min_time", fake)
    with pytest.raises(Stop):
        vyas.detumble("optimal", actuation="none", grasp_moment_limit=0.1, grasp_force_limit=5.0)
    assert seen["grasp_moment_limit"] == 0.1 and seen["grasp_force_limit"] == 5.0
    body = seen["grasp_inertia"]
    assert body.mass == pytest.approx(50.0) and np.allclose(np.diag(body.rotational)[2], 3.0)  # Vyas's target
    assert np.all(seen["upper"][:3] == 0) and np.all(seen["lower"][:3] == 0)  # the free-floating base: no force
    assert np.allclose(seen["upper"][3:], 0.5) and np.allclose(seen["lower"][3:], -0.5)  # the joints' 0.5 N m
