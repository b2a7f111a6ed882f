"""The grasp load: the wrench the end-effector applies to the satellite, against independent truth.

The truth is the satellite's own motion, differentiated numerically from the sampled trajectory:
m_s a_c (its centre of mass's acceleration) and the rate of its angular momentum about its centre
of mass, R I R^T omega; Newton's third law against the VMS's own momentum (its model alone, without
the satellite); a free body's Newton-Euler wrench is zero unforced and the applied one when forced.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap.engine import Multibody
from vmscap.inertia import BodyInertia

STEP = 2e-3


def _derivative(y: np.ndarray, h: float) -> np.ndarray:
    """Fourth-order central differences at the interior samples 2 .. N-3."""
    return (-y[4:] + 8 * y[3:-1] - 8 * y[1:-3] + y[:-4]) / (12 * h)


def _run(name: str, capture: str, control: bool):
    sc = vmscap.Scenario.load(SCENARIOS / name)
    sc = sc.with_simulation(capture=capture, output_step=STEP, rtol=1e-13, atol=1e-14)
    traj = sc.simulate(duration=0.4, control=control)
    return sc, traj


def _satellite_momenta(sc, traj):
    """World position of the satellite's centre, its linear momentum and its angular momentum
    about its centre, from the sampled pose and twist."""
    kin, body = sc.kinematics, sc.satellite.inertia
    pos, vel, omega = [], [], []
    for psi, twist in zip(traj.satellite_position, traj.satellite_twist):
        R = kin.rotation(psi)
        if kin.planar:
            o, v, w = np.array([psi[0], psi[1], 0.0]), np.array([twist[0], twist[1], 0.0]), np.array([0, 0, twist[2]])
        else:
            o, v, w = psi[:3], twist[:3], twist[3:]
        r = R @ body.com
        pos.append(o + r)
        vel.append(v + np.cross(w, r))
        omega.append(R @ body.rotational @ R.T @ w)
    return np.array(pos), body.mass * np.array(vel), np.array(omega)


CASES = [("thesis_sim1_control.toml", "weld", True), ("thesis_sim1.toml", "hinge", False),
         ("space_robot_capture.toml", "weld", True), ("space_robot_capture.toml", "hinge", False)]


@pytest.mark.parametrize("name,capture,control", CASES)
def test_grasp_wrench_is_the_satellites_rate_of_momentum(name, capture, control):
    sc, traj = _run(name, capture, control)
    c, p, h = _satellite_momenta(sc, traj)
    f, n = traj.grasp_force[2:-2], traj.grasp_moment[2:-2]
    fd_f, fd_n = _derivative(p, STEP), _derivative(h, STEP)
    assert np.abs(f).max() > 1e-3  # a real load, not a zero compared with zero
    assert np.abs(f - fd_f).max() <= 1e-6 * np.abs(f).max()
    assert np.abs(n).max() > 1e-5  # the planar weld held by (4.30): ~1e-4 N m
    assert np.abs(n - fd_n).max() <= 1e-6 * np.abs(n).max()
    if capture == "hinge":  # the hinge transmits no moment about the grasp point
        grasp = np.array([sc.system.frame_placement(sc.system.ee_frame, np.concatenate([a, b]))[0]
                          for a, b in zip(traj.vms_position[2:-2], traj.satellite_position[2:-2])])
        about_grasp = n + np.cross(c[2:-2] - grasp, f)
        assert np.abs(about_grasp).max() <= 1e-9 * np.abs(f).max() * np.abs(c - c.mean(0)).max() + 1e-9


@pytest.mark.parametrize("name,capture,control", [("thesis_sim1.toml", "weld", False), *CASES[1:]])
def test_newtons_third_law_against_the_rest_of_the_stack(name, capture, control):
    """The VMS (its own model, no satellite) feels minus the grasp wrench: d/dt of its linear
    momentum is -f, of its angular momentum about the world origin -(n + c x f). (Joint torques
    only: thesis_sim1_control.toml actuates theta0, an external moment on the base.)"""
    sc, traj = _run(name, capture, control)
    c, _, _ = _satellite_momenta(sc, traj)
    lin, ang = zip(*(sc.vms.momentum(q, v) for q, v in zip(traj.vms_position, traj.vms_velocity)))
    f, n = traj.grasp_force[2:-2], traj.grasp_moment[2:-2]
    d_lin, d_ang = _derivative(np.array(lin), STEP), _derivative(np.array(ang), STEP)
    assert np.abs(d_lin + f).max() <= 1e-6 * np.abs(f).max()
    moment = n + np.cross(c[2:-2], f)
    assert np.abs(d_ang + moment).max() <= 1e-6 * np.abs(moment).max()


def test_free_body_wrench_zero_unforced_and_the_applied_one_forced():
    """The satellite alone on a free-flyer: unforced (torque-free tumbling, gyroscopic terms and
    all) the Newton-Euler wrench is zero; under a body wrench it is that wrench, shifted to the
    centre of mass and turned into world axes."""
    model = pin.Model()
    model.gravity = pin.Motion.Zero()
    joint = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "free")
    body = BodyInertia(5.0, np.array([0.1, -0.2, 0.3]), np.array([[2, 0.1, 0], [0.1, 3, 0.2], [0, 0.2, 4.0]]))
    model.appendBodyToJoint(joint, pin.Inertia(body.mass, body.com, body.rotational), pin.SE3.Identity())
    frame = model.addFrame(pin.Frame("b", joint, pin.SE3.Identity(), pin.FrameType.OP_FRAME), False)
    mb = Multibody(model)
    rng = np.random.default_rng(3)
    for _ in range(5):
        q = np.concatenate([rng.normal(size=3), pin.Quaternion(*rng.normal(size=4)).normalized().coeffs()])
        v = rng.normal(size=6) * 2
        W, w0 = mb.body_wrench_map(frame, body, q, v)
        assert np.abs(W @ mb.forward_dynamics(q, v, np.zeros(6)) + w0).max() <= 1e-12 * 50
        tau = rng.normal(size=6)  # force and moment at the joint's origin, body axes
        R = pin.Quaternion(q[3:7]).matrix()
        applied = np.concatenate([R @ tau[:3], R @ (tau[3:] - np.cross(body.com, tau[:3]))])
        assert np.abs(W @ mb.forward_dynamics(q, v, tau) + w0 - applied).max() <= 1e-12 * 50


def test_grasp_columns_round_trip_through_csv(tmp_path):
    sc, traj = _run("thesis_sim1_control.toml", "weld", True)
    path = traj.to_csv(tmp_path / "t.csv")
    from vmscap.trajectory import read_csv

    back = read_csv(path, sc)
    assert np.array_equal(back.grasp_wrench, np.array([[float(f"{x:.17g}") for x in r] for r in traj.grasp_wrench]))
    d = traj.to_dict()
    assert d["peak_grasp_force"] == pytest.approx(np.linalg.norm(traj.grasp_force, axis=1).max(), rel=0, abs=0)
