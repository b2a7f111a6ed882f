"""Continuous joints (URDF `type="continuous"`, Pinocchio's cos/sin joints) in a whole-robot URDF.

The truth is twofold: the same URDF with unlimited revolute joints (a continuous joint is a
revolute one without position limits, by URDF's definition), and Pinocchio's own continuous
joint, loaded from the file without vmscap, at (cos theta, sin theta).
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest
from conftest import ROOT, SCENARIOS

import vmscap
from vmscap.cli import main
from vmscap.identify import read_csv as read_measurements
from vmscap.trajectory import read_csv

CONTINUOUS = ("joint1", "joint3", "joint4", "joint7")


def continuous_copy(folder):
    """models/space_robot.urdf with four of its revolute joints continuous (one with the
    effort and velocity limits a ROS continuous joint carries), and its scenario beside it."""
    text = (ROOT / "models" / "space_robot.urdf").read_text()
    for name in CONTINUOUS:
        text = text.replace(f'<joint name="{name}" type="revolute">', f'<joint name="{name}" type="continuous">')
    text = text.replace('<joint name="joint4" type="continuous">',
                        '<joint name="joint4" type="continuous">\n    <limit effort="1e9" velocity="1e9"/>')
    assert text.count('type="continuous"') == len(CONTINUOUS)
    urdf = folder / "continuous_robot.urdf"
    urdf.write_text(text)
    scenario = (SCENARIOS / "space_robot_capture.toml").read_text()
    scenario = scenario.replace('"../space_robot.urdf"', f'"{urdf}"').replace(
        '"../satellite_box.urdf"', f'"{ROOT / "models" / "satellite_box.urdf"}"')
    path = folder / "continuous.toml"
    path.write_text(scenario)
    return path, urdf


@pytest.fixture(scope="module")
def pair(tmp_path_factory):
    path, urdf = continuous_copy(tmp_path_factory.mktemp("continuous"))
    return vmscap.Scenario.load(path), vmscap.Scenario.load(SCENARIOS / "space_robot_capture.toml"), urdf


def test_the_continuous_joints_are_angles_with_no_position_limit(pair):
    cont, rev, _ = pair
    assert cont.vms.coordinate_names == rev.vms.coordinate_names
    assert cont.vms.nq == rev.vms.nq == 7 + 7 and cont.vms.nv == 6 + 7
    limits = cont.vms.joint_limits()
    for name in CONTINUOUS:
        i = limits.names.index(name)
        assert limits.lower[i] == -np.inf and limits.upper[i] == np.inf


def test_dynamics_equal_pinocchios_own_continuous_joints(pair):
    """vmscap's M, ABA and end-effector placement at angles theta against Pinocchio's model of
    the file (continuous joints as (cos, sin)), built here without vmscap."""
    cont, _, urdf = pair
    # urdfdom needs a revolute joint's limits: the file's remaining revolute joints get wide ones
    text = urdf.read_text().replace('type="revolute">', 'type="revolute">\n    <limit lower="-1e6" upper="1e6" '
                                    'effort="1e9" velocity="1e9"/>')
    native = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    native.gravity = pin.Motion.Zero()  # space
    assert native.nq == 7 + 7 + len(CONTINUOUS)
    data = native.createData()
    ee = native.getFrameId("end_effector")
    rng = np.random.default_rng(5)
    worst = 0.0
    for _ in range(5):
        q = cont.p0.copy()
        q[7:] = rng.uniform(-7, 7, size=7)  # beyond one turn: the angle's chart must not matter
        v, tau = rng.normal(size=13), rng.normal(size=13)
        parts = [q[:7]]
        for j, name in enumerate(f"joint{i}" for i in range(1, 8)):
            theta = q[7 + j]
            parts.append(np.array([np.cos(theta), np.sin(theta)]) if name in CONTINUOUS else np.array([theta]))
        qn = np.concatenate(parts)
        M = pin.crba(native, data, qn).copy()  # data.M, which ABA overwrites
        a = pin.aba(native, data, qn, v, tau).copy()
        pin.framesForwardKinematics(native, data, qn)
        position, rotation = cont.vms.frame_placement(cont.vms.ee_frame, q)
        worst = max(worst, np.abs(cont.vms.mass_matrix(q) - M).max() / np.abs(M).max(),
                    np.abs(cont.vms.forward_dynamics(q, v, tau) - a).max() / np.abs(a).max(),
                    np.abs(position - data.oMf[ee].translation).max(), np.abs(rotation - data.oMf[ee].rotation).max())
    print(f"vmscap vs Pinocchio's continuous joints: {worst:.1e}")
    assert worst <= 1e-12


def test_impacts_equal_the_revolute_robots(pair):
    cont, rev, _ = pair
    for capture in ("weld", "hinge"):
        a, b = cont.impact(capture, 0.3), rev.impact(capture, 0.3)
        assert np.abs(a.velocity - b.velocity).max() <= 1e-12 * max(1.0, np.abs(b.velocity).max())
        assert np.abs(a.impulse - b.impulse).max() <= 1e-12 * np.abs(b.impulse).max()


def test_ten_seconds_of_controlled_motion_equal_the_revolute_robots(pair, tmp_path):
    cont, rev, _ = pair
    a, b = cont.simulate("weld", 10.0), rev.simulate("weld", 10.0)
    assert a.t[-1] == b.t[-1] == 10.0
    assert np.abs(a.q - b.q).max() <= 1e-9 and np.abs(a.v - b.v).max() <= 1e-9
    assert np.abs(a.torque - b.torque).max() <= 1e-9 * max(1.0, np.abs(b.torque).max())
    # the CSV writes each continuous joint's angle under its name, and reads it back
    names, table = a.columns()
    for name in CONTINUOUS:
        assert names.count(name) == 1 and names.count(f"{name}_dot") == 1
    back = read_csv(a.to_csv(tmp_path / "trajectory.csv"), cont)
    assert np.abs(back.vms_position - a.vms_position).max() <= 1e-15 * max(1.0, np.abs(a.vms_position).max())
    assert np.abs(back.vms_twist - a.vms_twist).max() <= 1e-15 * max(1.0, np.abs(a.vms_twist).max())
    # identification's reader takes the same file's joint angles: the revolute robot's
    meas = read_measurements(tmp_path / "trajectory.csv", cont, list(CONTINUOUS))
    index = [rev.vms.coordinate_names.index(n) for n in CONTINUOUS]
    assert meas.names == CONTINUOUS and np.abs(meas.values - b.vms_position[:, index]).max() <= 1e-9


def test_the_cli_simulates_it(pair, tmp_path, capsys):
    path, _ = continuous_copy(tmp_path)
    assert main(["impact", str(path), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["vms_position"][7:] == [0.3, 0.8, -0.2, 1.2, 0.1, 0.7, 0.0]  # the angles, as the scenario gives them


def test_the_planar_vms_with_continuous_joints_impacts_as_the_thesis_one(tmp_path):
    """The thesis's planar VMS (θ0, q1, q2 continuous): the same impact as with revolute joints."""
    urdf = tmp_path / "vms_planar.urdf"
    urdf.write_text((ROOT / "models" / "vms_planar.urdf").read_text().replace('type="revolute"', 'type="continuous"'))
    scenario = (SCENARIOS / "thesis_sim1.toml").read_text().replace('"../vms_planar.urdf"', f'"{urdf}"').replace(
        '"../', f'"{ROOT / "models"}/')
    path = tmp_path / "sim1.toml"
    path.write_text(scenario)
    cont, rev = vmscap.Scenario.load(path), vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml")
    assert cont.vms.coordinate_names == rev.vms.coordinate_names == ("x_b", "y_b", "theta0", "q1", "q2")
    for capture in ("pinv", "weld", "hinge"):
        a, b = cont.impact(capture), rev.impact(capture)
        assert np.abs(a.velocity - b.velocity).max() <= 1e-12 * np.abs(b.velocity).max()


def test_continuous_and_prismatic_joints_against_an_independent_newton_euler(tmp_path):
    """Continuous, revolute and prismatic joints in one robot: vmscap's M and bias forces against
    tests/urdf_oracle.py, a recursive Newton-Euler in numpy that reads the same file."""
    from urdf_oracle import FreeFloatingRobot

    path, urdf = continuous_copy(tmp_path)
    text = urdf.read_text().replace('<joint name="joint6" type="revolute">',
                                    '<joint name="joint6" type="prismatic">\n    <limit lower="-1" upper="1" '
                                    'effort="100" velocity="1"/>')
    urdf.write_text(text)
    sc, oracle = vmscap.Scenario.load(path), FreeFloatingRobot(urdf)
    assert sc.vms.joint_limits().upper[sc.vms.arm_joints.index("joint6")] == 1.0
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(4):
        q = sc.p0.copy()
        quat = rng.normal(size=4)
        q[:3], q[3:7] = rng.normal(size=3), quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(-4, 4, size=7)
        v = rng.normal(size=13)
        M_ref, C_ref = oracle.mass_matrix(q), oracle.rnea(q, v, np.zeros(13))
        worst = max(worst, np.abs(sc.vms.mass_matrix(q) - M_ref).max() / np.abs(M_ref).max(),
                    np.abs(sc.vms.bias(q, v) - C_ref).max() / np.abs(C_ref).max())
    assert worst <= 1e-12
    hit = sc.impact("weld")
    before = np.concatenate([hit.linear_momentum.before, hit.angular_momentum.before])
    after = np.concatenate([hit.linear_momentum.after, hit.angular_momentum.after])
    assert np.abs(after - before).max() <= 1e-12 * np.abs(before).max()
