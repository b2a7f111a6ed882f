"""A whole space robot in one URDF, SPART's style (models/space_robot.urdf: the root link a 1.5 t
spacecraft, a 7-DoF arm whose revolute joints carry no <limit>, joint origins turned by rpy, a
fixed end-effector link), loaded as `[vms] urdf = ...` on a free-flyer, checked against an
independent recursive Newton-Euler in numpy (tests/urdf_oracle.py) that shares nothing with
Pinocchio but the file."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS
from urdf_oracle import FreeFloatingRobot

import vmscap
from vmscap.cli import main

SCENARIO = SCENARIOS / "space_robot_capture.toml"


@pytest.fixture(scope="module")
def robot():
    return vmscap.Scenario.load(SCENARIO), FreeFloatingRobot(ROOT / "models" / "space_robot.urdf")


def _states(sc, n: int, seed: int = 3):
    rng = np.random.default_rng(seed)
    for _ in range(n):
        q = sc.p0.copy()
        q[:3] = rng.normal(size=3)
        quat = rng.normal(size=4)
        q[3:7] = quat / np.linalg.norm(quat)
        q[7:] = rng.uniform(-np.pi, np.pi, size=sc.vms.nv - 6)
        yield q, rng.normal(size=sc.vms.nv)


def test_it_loads_on_a_free_flyer_with_its_joints_unlimited(robot):
    sc, _ = robot
    assert not sc.kinematics.planar
    assert sc.vms.joint_names == ("spacecraft", *(f"joint{i}" for i in range(1, 8)))
    assert sc.vms.arm_joints == tuple(f"joint{i}" for i in range(1, 8)) and sc.vms.base_v == slice(0, 6)
    import xml.etree.ElementTree as ET

    joints = list(ET.parse(ROOT / "models" / "space_robot.urdf").getroot().iter("joint"))
    assert len(joints) == 8 and not any(j.find("limit") is not None for j in joints)
    mass = sum(sc.vms.pinocchio_model.inertias[j].mass for j in range(sc.vms.pinocchio_model.njoints))
    assert mass == pytest.approx(1581.0, rel=1e-14)


def test_mass_matrix_and_bias_equal_an_independent_newton_euler(robot):
    sc, oracle = robot
    worst_M = worst_C = 0.0
    for q, v in _states(sc, 6):
        M = sc.vms.mass_matrix(q)
        M_ref = oracle.mass_matrix(q)
        worst_M = max(worst_M, np.abs(M - M_ref).max() / np.abs(M_ref).max())
        C_ref = oracle.rnea(q, v, np.zeros(sc.vms.nv))
        worst_C = max(worst_C, np.abs(sc.vms.bias(q, v) - C_ref).max() / np.abs(C_ref).max())
    print(f"mass matrix {worst_M:.1e}, bias {worst_C:.1e} (relative)")
    assert worst_M <= 1e-12 and worst_C <= 1e-12


def test_impacts_conserve_6d_momentum(robot):
    sc, _ = robot
    for capture in ("weld", "hinge"):
        for e in (0.0, 0.5, 1.0):
            hit = sc.impact(capture, e)
            before = np.concatenate([hit.linear_momentum.before, hit.angular_momentum.before])
            after = np.concatenate([hit.linear_momentum.after, hit.angular_momentum.after])
            assert np.abs(after - before).max() <= 1e-12 * np.abs(before).max()
            assert hit.energy_loss >= -1e-12 * hit.kinetic_energy.before


def test_generalized_jacobian_gives_the_end_effector_twist_of_a_zero_momentum_motion(robot):
    """At zero momentum the base's velocity follows the arm's: v_b = -H_b^-1 H_m q-dot (H from the
    oracle), and then J* q-dot is the end-effector's twist (the oracle's kinematics)."""
    sc, oracle = robot
    worst = 0.0
    for q, v in _states(sc, 6, seed=7):
        H = oracle.momentum_matrix(q)
        v[:6] = -np.linalg.solve(H[:, :6], H[:, 6:] @ v[6:])
        assert np.abs(H @ v).max() <= 1e-12 * np.abs(H[:, 6:] @ v[6:]).max()
        twist = oracle.frame_twist(q, v, "end_effector")
        worst = max(worst, np.abs(sc.generalized_jacobian(q) @ v[6:] - twist).max() / np.abs(twist).max())
    print(f"generalized Jacobian: largest relative twist error {worst:.1e}")
    assert worst <= 1e-12


def test_the_commands_run_on_it(tmp_path, capsys):
    assert main(["impact", str(SCENARIO), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["vms_velocity"]) == 13
    assert np.allclose(out["satellite_velocity_before"], [0.04, -0.03, 0.02, 0.03, -0.02, 0.04], rtol=0, atol=1e-16)
    assert main(["simulate", str(SCENARIO), "--duration", "1", "--out", str(tmp_path / "run"), "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["control"]["actuated"] == [f"joint{i}" for i in range(1, 8)]
    assert {p.name for p in (tmp_path / "run").iterdir()} == {"trajectory.csv", "trajectory.json", "coordinates.png",
                                                              "satellite.png", "energy_momentum.png",
                                                              "end_effector.png", "torques.png"}
