"""3D capture: real arms (example-robot-data) on a free-flying spacecraft, a tumbling satellite.

Umetani-Yoshida's generalized Jacobian against free-floating motion, control with the base free,
the planar VMS built in 3D against the planar model, the 3D commands, identification of the 10
inertial parameters. (Momentum and energy across impacts and free motion: `test_laws.py`, over the
plane and space alike.)"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from conftest import SCENARIOS, assert_one_line_error

import vmscap
from vmscap.cli import main
from vmscap.config import ControlSpec
from vmscap.engine import Multibody
from vmscap.errors import NotIdentifiable
from vmscap.identify import identify, simulate_measurements
from vmscap.inertia import BodyInertia

ARMS = {"panda": SCENARIOS / "panda_capture.toml", "ur5": SCENARIOS / "ur5_capture.toml"}


@pytest.fixture(scope="module", params=sorted(ARMS))
def scene(request):
    return vmscap.Scenario.load(ARMS[request.param])


def test_arms_load_with_fingers_locked(scene):
    assert not scene.kinematics.planar
    names = scene.vms.joint_names
    assert names[0] == "spacecraft" and not any("finger" in n for n in names)
    assert scene.vms.nv == 6 + len(names) - 1 and scene.vms.nq == scene.vms.nv + 1
    # the satellite is placed with its grapple frame on the end-effector frame
    pos_ee, rot_ee = scene.system.frame_placement(scene.system.ee_frame, scene.q0)
    pos_g, rot_g = scene.system.frame_placement(scene.system.contact_frame, scene.q0)
    assert np.allclose(pos_ee, pos_g, atol=1e-12) and np.allclose(rot_ee, rot_g, atol=1e-12)


def _free_floating_states(body: Multibody, q, v, torques, dt=1e-4, steps=2000):
    """RK4 on the configuration manifold (pin.integrate) of a free-floating system under joint
    torques only: its momentum stays zero if it starts at zero."""
    model = body.pinocchio_model
    states = []
    f = lambda q, v, tau: body.forward_dynamics(q, v, tau)  # noqa: E731
    for k in range(steps):
        tau = torques(k * dt)
        a1 = f(q, v, tau)
        q2, v2 = pin.integrate(model, q, v * dt / 2), v + a1 * dt / 2
        a2 = f(q2, v2, tau)
        q3, v3 = pin.integrate(model, q, v2 * dt / 2), v + a2 * dt / 2
        a3 = f(q3, v3, tau)
        q4, v4 = pin.integrate(model, q, v3 * dt), v + a3 * dt
        a4 = f(q4, v4, tau)
        q = pin.integrate(model, q, (v + 2 * v2 + 2 * v3 + v4) * dt / 6)
        v = v + (a1 + 2 * a2 + 2 * a3 + a4) * dt / 6
        states.append((q.copy(), v.copy()))
    return states


def _at_rest_momentum(body: Multibody, q, arm_rates, base: slice):
    """The base velocity that makes the total momentum (about the world origin) zero, from the
    momentum function itself: it is linear in v, so column by column."""
    n = body.nv
    cols = []
    for e in np.eye(n):
        lin, ang = body.momentum(q, e)
        cols.append(np.concatenate([lin, ang]))
    H = np.column_stack(cols)
    idx = np.arange(n)
    b, m = idx[base], np.setdiff1d(idx, idx[base])
    v = np.zeros(n)
    v[m] = arm_rates
    v[b] = -np.linalg.lstsq(H[:, b], H[:, m] @ arm_rates, rcond=None)[0]
    return v


def test_generalized_jacobian_maps_joint_rates_to_the_end_effector_twist(scene):
    body = scene.vms
    rng = np.random.default_rng(4)
    q = scene.q0[: body.nq]
    n_arm = body.nv - 6
    v = _at_rest_momentum(body, q, 0.2 * rng.normal(size=n_arm), slice(0, 6))
    gains = rng.normal(size=n_arm)
    tau = lambda t: np.concatenate([np.zeros(6), 5.0 * gains * np.cos(3 * t)])  # noqa: E731
    frame = scene.vms.ee_frame
    arm_only = v.copy()
    arm_only[:6] = 0.0
    scale = np.abs(np.concatenate(body.momentum(q, arm_only))).max()  # the momentum the arm alone would have
    worst = 0.0
    for qk, vk in _free_floating_states(body, q, v, tau)[::200]:
        lin, ang = body.momentum(qk, vk)
        assert np.abs(np.concatenate([lin, ang])).max() < 1e-10 * scale  # at rest momentum, by physics
        twist = body.frame_velocity(frame, qk, vk)
        Jg = body.generalized_jacobian(qk, frame, slice(0, 6))
        worst = max(worst, np.abs(Jg @ vk[6:] - twist).max() / np.abs(twist).max())
    print(f"largest relative twist error {worst:.2e}")
    assert worst <= 1e-10


def test_generalized_jacobian_of_the_planar_vms(sim1):
    """The same map for the thesis's planar VMS: base (x_b, y_b, theta0) from momentum conservation."""
    vms = sim1.vms
    v = _at_rest_momentum(vms, sim1.p0, np.array([0.1, -0.2]), slice(0, 3))
    from vmscap.simulate import integrate

    t = np.linspace(0.0, 2.0, 11)
    _, Q, V = integrate(vms, sim1.p0, v, t, 1e-12, 1e-14,
                        torque=lambda t, q, v: np.array([0, 0, 0, 300 * np.sin(t), -200 * np.cos(2 * t)]))
    for q, qd in zip(Q, V):
        twist = vms.frame_velocity(vms.ee_frame, q, qd)[[0, 1, 5]]
        Jg = vms.generalized_jacobian(q, vms.ee_frame, slice(0, 3), rows=(0, 1, 5))
        assert np.allclose(Jg @ qd[3:], twist, rtol=0, atol=1e-10 * np.abs(twist).max())


@pytest.mark.parametrize("change, words", [
    (('arm = "example-robot-data:panda"', 'arm = "example-robot-data:nosuchbot"'), ["vms.arm", "no such robot"]),
    (('mount_frame = "spacecraft"', 'mount_frame = "deck"'), ["vms.mount_frame = 'deck'", "no such frame"]),
    (('base_pose = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0]', 'base_pose = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]'),
     ["initial.base_pose", "unit quaternion"]),
    (('grapple_frame = "grapple"', 'grapple_frame = "grapple"\ninertia = [[1.0, 0.0, 0.0], [0.0, -2.0, 0.0], [0.0, 0.0, 1.0]]'),
     ["satellite.inertia", "not positive definite"]),
    (('grapple_frame = "grapple"', 'grapple_frame = "grapple"\ninertia = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 5.0]]'),
     ["satellite.inertia", "triangle inequality"]),
])
def test_bad_3d_input(tmp_path, capsys, change, words):
    text = ARMS["panda"].read_text().replace('"../', f'"{SCENARIOS.parent}/')
    assert change[0] in text
    path = tmp_path / "bad.toml"
    path.write_text(text.replace(change[0], change[1]))
    code = main(["impact", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), words)


def test_impact_command_on_3d_scenarios_reports_world_twists(capsys):
    """The JSON's velocities are world-axis twists, as the scenario gives them: the satellite's
    before the impact is the scenario's satellite_twist, whatever its orientation."""
    import json

    assert main(["impact", str(ARMS["ur5"]), "--capture", "hinge", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["capture"] == "hinge" and len(out["vms_velocity"]) == 12 and len(out["satellite_velocity"]) == 6
    given = vmscap.Scenario.load(ARMS["ur5"]).spec.initial.satellite_velocity
    assert np.allclose(out["satellite_velocity_before"], given, rtol=0, atol=1e-15)
    assert np.allclose(out["vms_velocity_before"], 0.0)
    code = main(["modes", str(ARMS["panda"])])
    assert_one_line_error(code, *capsys.readouterr(), ["3D scenario", "planar only"])


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--kp", "0"], ["--kp = 0.0", "expected a number > 0"]),
    (["simulate", "--kp", "-1"], ["--kp = -1.0", "expected a number > 0"]),
    (["simulate", "--damping-ratio", "-0.5"], ["--damping-ratio = -0.5", "expected a number >= 0"]),
    (["impact", "--capture", "pinv"], ["--capture = 'pinv'", "planar only"]),
    (["impact", "--restitution", "2"], ["--restitution = 2.0", "[0, 1]"]),
    (["simulate", "--guess-mass", "-3"], ["--guess-mass = -3.0", "> 0"]),
])
def test_3d_options_are_checked_as_the_plane_s(capsys, argv, words):
    code = main([argv[0], str(ARMS["panda"]), *argv[1:], "--json"])
    assert_one_line_error(code, *capsys.readouterr(), words)


def test_restitution_option_reaches_the_3d_impact(capsys):
    import json

    assert main(["impact", str(ARMS["panda"]), "--restitution", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["restitution"] == 0.5
    full = vmscap.Scenario.load(ARMS["panda"]).impact(restitution=0.0).energy_loss
    assert out["energy_loss"] == pytest.approx(0.75 * full, rel=1e-9)  # loss(e) = (1 - e^2) loss(0)


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_computed_torque_on_a_real_arm_with_the_base_free(scene, capture):
    """The arm's joints held at the capture configuration by (4.30) on the exact model, the
    free-flying base unactuated: each joint's error obeys e'' + 2 e' + e = 0 (K_p = 1, xi = 1), and the
    joint torques, internal, keep the linear momentum."""
    from vmscap.control import error_response

    traj = scene.simulate(capture, duration=10.0, control=ControlSpec(kp=1.0, damping_ratio=1.0))
    n = scene.vms.nv - 6
    assert traj.actuated == scene.vms.arm_joints and len(traj.actuated) == n
    error = traj.p[:, 7:7 + n] - scene.q0[7:7 + n]
    expected = np.column_stack([error_response(0.0, traj.v[0, 6 + i], 1.0, 2.0, traj.t) for i in range(n)])
    assert np.abs(error).max() > 1e-2 and np.abs(error - expected).max() <= 1e-6
    lin = traj.linear_momentum
    assert np.ptp(lin, axis=0).max() <= 1e-8 * np.abs(lin[0]).max()


def _planar_state(Q, V):
    """(x_b, y_b, theta0, q1, q2) and their rates from the 3D states of the thesis's VMS."""
    p, pdot = [], []
    for q, v in zip(Q, V):
        M = pin.XYZQUATToSE3(q[:7])
        yaw = np.arctan2(M.rotation[1, 0], M.rotation[0, 0])
        world = M.rotation @ v[:3]
        p.append([q[0], q[1], yaw, *q[7:9]])
        pdot.append([world[0], world[1], (M.rotation @ v[3:6])[2], *v[6:8]])
        assert abs(q[2]) < 1e-12 and abs(world[2]) < 1e-12  # it stays in the plane
    p = np.array(p)
    p[:, 2] = np.unwrap(p[:, 2])
    return p, np.array(pdot)


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_the_planar_thesis_vms_built_in_3d_is_the_planar_model(capture):
    """Free-flyer base, the thesis's arm and disk: impact velocities and 10 s of free and of
    controlled motion (q1, q2 held, the base free) equal the planar model's to 1e-8."""
    sc3 = vmscap.Scenario.load(SCENARIOS / "thesis_sim1_3d.toml").with_simulation(rtol=1e-12, atol=1e-14)
    sc2 = vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml").with_simulation(rtol=1e-12, atol=1e-14)
    arm = ControlSpec(actuated=("q1", "q2"), kp=1.0, damping_ratio=1.0)
    for control in (False, arm):
        hit, dyn, _, t, Q2, V2 = sc2.run(capture=capture, control=control)
        hit3, dyn3, _, t3, Q3, V3 = sc3.run(capture=capture, control=control, duration=10.0)
        p, pdot = _planar_state(*dyn3.vms_state(Q3, V3))
        assert np.allclose(pdot[0], hit.vms_velocity, rtol=0, atol=1e-12)
        p2, pdot2 = dyn.vms_state(Q2, V2)
        assert np.abs(p - p2).max() <= 1e-8 and np.abs(pdot - pdot2).max() <= 1e-8


#: Where the fit starts: an inertia wrong in all ten parameters (the controller holds 300 kg).
START = BodyInertia(300.0, np.zeros(3), np.diag([150.0, 80.0, 200.0]))
GUESS_MASS = 300.0


def _truth(sc):
    return np.concatenate([sc.satellite.inertia.dynamic_parameters(), sc.satellite_twist])


@pytest.mark.parametrize("arm, starts", [("ur5", [START]), ("panda", [])])
def test_identification_recovers_the_10_inertial_parameters_and_the_twist(arm, starts):
    """Noise-free arm joint angles over 10 s, the controller holding 300 kg (the truth: 460), the fit
    started from a satellite at rest and the controller's model (and, on the UR5, from an inertia
    wrong in every parameter as well): mass to 0.1 %, inertia tensor to 1 % (Frobenius), twist to
    0.1 %, every parameter identifiable (a tumbling satellite excites all ten). The lowest minimum
    wins; `details["starts"]` shows each start's."""
    scene = vmscap.Scenario.load(ARMS[arm])
    meas = simulate_measurements(scene, GUESS_MASS)
    est = identify(scene, meas, GUESS_MASS, starts=starts)
    assert len(est.details.get("starts", [None])) == 1 + len(starts)
    true = scene.satellite.inertia
    assert all(est.to_dict()["identifiable"].values()) and all(est.velocity.observable.values())
    assert abs(est.inertia.mass - true.mass) <= 1e-3 * true.mass
    assert np.linalg.norm(est.inertia.rotational - true.rotational) <= 1e-2 * np.linalg.norm(true.rotational)
    assert np.linalg.norm(est.inertia.com - true.com) <= 1e-3 * np.linalg.norm(true.com)
    twist = np.array(est.velocity.values)
    assert np.linalg.norm(twist - scene.satellite_twist) <= 1e-3 * np.linalg.norm(scene.satellite_twist)


def test_identification_with_noise_gives_intervals_that_hold_the_truth():
    """sigma = 1e-3 rad on the panda's joints: every parameter within 3 of its standard deviations
    (offline, seeds 0-2: all 16 within 1.96)."""
    sc = vmscap.Scenario.load(ARMS["panda"])
    meas = simulate_measurements(sc, GUESS_MASS, noise=1e-3, seed=1)
    est = identify(sc, meas, GUESS_MASS)
    out = est.to_dict()
    theta = np.array(out["inertial_parameters"] + out["satellite_velocity"])
    std = np.array(out["inertial_parameters_std"] + out["satellite_velocity_std"])
    z = (theta - _truth(sc)) / std
    assert np.all(np.isfinite(z)) and np.abs(z).max() < 3.0
    assert 0 < est.mass_std < 0.1 * est.mass  # a real interval: a few per cent of the mass


def test_mass_and_twist_of_a_3d_satellite(scene):
    """The planar question in space: the mass (its shape known) and the twist, from the joints."""
    meas = simulate_measurements(scene, GUESS_MASS)
    est = identify(scene, meas, GUESS_MASS, parameters="mass")
    assert est.mass == pytest.approx(scene.satellite.mass, rel=1e-6)
    assert np.allclose(est.velocity.values, scene.satellite_twist, rtol=0, atol=1e-6)


def test_simulate_command_on_a_3d_scenario_with_replay(tmp_path, capsys):
    """`vmscap simulate` on the panda scenario: the planar command's JSON keys, the trajectory CSV,
    and a replay that carries the arm's meshes."""
    import json

    html = tmp_path / "panda.html"
    assert main(["simulate", str(ARMS["panda"]), "--duration", "2", "--out", str(tmp_path / "out"),
                 "--replay", str(html), "--json", "--quiet"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("t_final", "final_vms_position", "final_vms_velocity", "final_satellite_position",
                "final_satellite_velocity", "kinetic_energy", "impact", "control", "files"):
        assert key in out
    assert out["t_final"] == 2.0 and len(out["final_vms_position"]) == 14 and out["control"]["guess_mass"] == 300.0
    header = (tmp_path / "out" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert header[:8] == ["t", "spacecraft_x", "spacecraft_y", "spacecraft_z", "spacecraft_qx", "spacecraft_qy",
                          "spacecraft_qz", "spacecraft_qw"] and "panda_joint7_dot" in header
    assert (tmp_path / "out" / "coordinates.png").stat().st_size > 10_000
    assert out["coordinates"][0] == "spacecraft_x" and len(out["coordinates"]) == len(out["final_vms_position"])
    text = html.read_text()
    assert "panda" in text and len(text) > 1_000_000  # the arm's meshes are in the file


def test_replay_command_reads_a_3d_trajectory(tmp_path, capsys):
    import json

    assert main(["simulate", str(ARMS["ur5"]), "--capture", "hinge", "--duration", "1", "--out", str(tmp_path),
                 "--quiet"]) == 0
    capsys.readouterr()
    assert main(["replay", str(tmp_path / "trajectory.csv"), str(ARMS["ur5"]), "--out", str(tmp_path / "r.html"),
                 "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["t_final"] == 1.0 and (tmp_path / "r.html").stat().st_size > 100_000
    code = main(["replay", str(tmp_path / "trajectory.csv"), str(SCENARIOS / "thesis_sim1_3d.toml"), "--out",
                 str(tmp_path / "x.html")])
    assert_one_line_error(code, *capsys.readouterr(), ["not this scenario's"])
    assert not (tmp_path / "x.html").exists()


def test_a_satellite_at_rest_tells_nothing_of_its_inertia():
    """No relative motion, no information: the inertia is not identifiable (a null direction of the
    sensitivities), and the fit says so instead of giving a number that looks like one."""
    sc = vmscap.Scenario.load(ARMS["ur5"]).with_satellite(velocity=np.zeros(6)).with_simulation(duration=2.0)
    meas = simulate_measurements(sc, GUESS_MASS)
    with pytest.raises(NotIdentifiable):
        identify(sc, meas, GUESS_MASS, starts=[START], resolution=1e-12)
