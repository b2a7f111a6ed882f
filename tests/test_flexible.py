"""Flexible links in motion (§4.2.1, §4.3): the assumed-modes VMS (a segments chain constrained to the
clamped-mass modes), conservation over 60 s, the rigid limit EI -> infinity, control with the
elastic coordinates free, the captured system's frequencies against the simulated motion's."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from conftest import SCENARIOS, assert_one_line_error

import vmscap
from vmscap.cli import main
from vmscap.config import parse_control
from vmscap.control import error_response
from vmscap.simulate import integrate

FLEX = SCENARIOS / "thesis_sim1_flexible.toml"


@pytest.fixture(scope="module")
def flex():
    return vmscap.Scenario.load(FLEX)


def with_rigidity(sc, EI):
    return vmscap.Scenario.from_spec(replace(sc.spec, flexible=replace(sc.spec.flexible, flexural_rigidity=(EI,))))


def flexible(sc, **changes):
    """The scenario with [flexible] settings changed."""
    return vmscap.Scenario.from_spec(replace(sc.spec, flexible=replace(sc.spec.flexible, **changes)))


def energy_and_momenta(body, Q, V):
    """Kinetic + elastic energy (N,), linear and angular momentum (N, 3) along a motion."""
    energy = np.array([body.kinetic_energy(q, v) + body.elastic_energy(q) for q, v in zip(Q, V)])
    momenta = [body.momentum(q, v) for q, v in zip(Q, V)]
    return energy, np.array([m[0] for m in momenta]), np.array([m[1] for m in momenta])


def relative_spread(x) -> float:
    """Largest peak-to-peak change of a conserved quantity's components, relative to its size."""
    x = np.atleast_2d(np.asarray(x).T).T
    return float(np.ptp(x, axis=0).max() / np.abs(x).max())


def test_elastic_coordinates_and_springs_are_the_modes(flex):
    """w_i = W_i(l) Q_i at each link's tip; the spring K_ii / W_i(l)^2 makes 1/2 k w^2 = (4.61)."""
    from vmscap.engine import VMS
    from vmscap.kinematics import PLANE
    from vmscap.model import build_vms
    from vmscap.modes import link_beams, modes

    assert flex.vms.coordinate_names == ("x_b", "y_b", "theta0", "q1", "w1_1", "q2", "w2_1")
    rigid = VMS(build_vms(flex.spec.vms, PLANE, FLEX))
    for i, beam in enumerate(link_beams(rigid, flex.satellite, flex.spec.flexible), start=1):
        m = modes(beam, 1)
        k, _ = flex.vms.built.springs[f"w{i}_1"]
        assert k == pytest.approx(m.stiffness()[0, 0] / m.tip_amplitude[0] ** 2, rel=1e-12)
    # the rigid inertia is the URDF's: at w = 0, the rigid block of M is the rigid model's
    names = flex.vms.coordinate_names
    rigid_rows = [names.index(n) for n in rigid.coordinate_names]
    M = flex.vms.mass_matrix(flex.p0)
    assert np.allclose(M[np.ix_(rigid_rows, rigid_rows)], rigid.mass_matrix(flex.p0[rigid_rows]), rtol=1e-12, atol=1e-9)


@pytest.mark.parametrize("sim, modes, capture, duration", [(1, 1, "weld", 60.0), (2, 2, "hinge", 5.0),
                                                         (1, 3, "hinge", 2.0), (2, 4, "weld", 1.0)])
def test_free_flexible_motion_conserves_energy_and_momentum(sim, modes, capture, duration):
    """Free and undamped, the assumed modes (any number) keep kinetic + elastic energy (4.61) to 1e-8
    and momentum to 1e-10 (60 s for one mode; the higher modes' faster vibration: shorter windows
    here, 60 s each in scripts/flexible_study.py)."""
    sc = flexible(vmscap.Scenario.load(SCENARIOS / f"thesis_sim{sim}_flexible.toml"), modes=modes)
    hit, dyn, _, t, Q, V = sc.with_simulation(duration=duration).run(capture=capture, control=False)
    energy, linear, angular = energy_and_momenta(dyn.tree, Q, V)
    elastic = np.array([dyn.tree.elastic_energy(q) for q in Q])
    assert elastic.max() > 1e-4 * energy[0]  # the links do vibrate
    assert relative_spread(energy) <= 1e-8
    assert relative_spread(linear) <= 1e-10 and relative_spread(angular) <= 1e-10
    assert np.allclose(linear[0], hit.linear_momentum.after, rtol=1e-12, atol=1e-9)


def test_stiff_links_follow_the_rigid_model(flex):
    """From the rigid model's post-impact state (elastic coordinates at rest), 3 s of free motion:
    the rigid coordinates' distance to the rigid trajectory falls like 1/EI."""
    rigid = vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml").with_simulation(duration=3.0)
    hit, dyn_r, _, t, Q_r, _ = rigid.run(capture="weld", control=False)
    errors = []
    for EI in (1.14e8, 1.14e9):
        sc = with_rigidity(flex, EI)
        dyn = sc.captured("weld")
        names = dyn.coordinate_names
        rows = [names.index(n) for n in rigid.vms.coordinate_names]
        q0, v0 = np.zeros(dyn.nv), np.zeros(dyn.nv)
        q0[rows], v0[rows] = Q_r[0], hit.vms_velocity
        _, Q, _ = integrate(dyn, q0, v0, t, 1e-10, 1e-12)
        errors.append(np.abs(Q[:, rows] - Q_r).max())
    assert errors[1] < 1e-6  # (1.4e-6 and 1.4e-7 rad or m at EI = 1.14e8, 1.14e9 N m^2)
    assert 9.0 < errors[0] / errors[1] < 11.0  # ~ 1/EI


def test_controlled_flexible_arm_holds_the_joints_while_the_links_ring_at_the_linearised_frequency(flex):
    """q1, q2 actuated (the exact model), base and elastic coordinates free (4.69)-(4.75): the joints
    return to the capture configuration, and w(t)'s dominant frequency is an eigenvalue of the
    closed loop linearised about it."""
    sc = flex.with_simulation(duration=20.0, rtol=1e-9, atol=1e-11)
    control = parse_control({"actuated": ["q1", "q2"], "kp": 1.0, "damping_ratio": 1.0}, sc.spec.path)
    hit, dyn, loop, t, Q, V = sc.run(capture="weld", control=control)
    names = dyn.coordinate_names
    r = [names.index("q1"), names.index("q2")]
    error = Q[:, r] - sc.p0[[sc.vms.coordinate_names.index("q1"), sc.vms.coordinate_names.index("q2")]]
    # computed torque with the exact model: each joint's error obeys e'' + 2 e' + e = 0 (4.31) from
    # the impact's rates, whatever the links do
    expected = np.column_stack([error_response(0.0, rate, 1.0, 2.0, t) for rate in hit.vms_velocity[r]])
    assert np.abs(error - expected).max() < 1e-9 * np.abs(expected).max()
    _, linear, angular = energy_and_momenta(dyn.tree, Q, V)  # the joint torques are internal
    assert relative_spread(linear) <= 1e-10 and relative_spread(angular) <= 1e-10
    w = Q[:, names.index("w1_1")]
    assert np.ptp(w) > 1e-3
    # dominant frequency, by the peak of a windowed spectrum refined by a parabola through it
    y = (w - w.mean()) * np.hanning(len(w))
    spectrum = np.abs(np.fft.rfft(y))
    k = int(np.argmax(spectrum[1:])) + 1
    a, b, c = np.log(spectrum[k - 1:k + 2])
    df = 1.0 / (t[-1] - t[0] + (t[1] - t[0]))
    omega = 2 * np.pi * df * (k + 0.5 * (a - c) / (a - 2 * b + c))
    n = dyn.nv
    q0, _ = dyn.initial_state(hit)

    def f(x):
        q, v = x[:n], x[n:]
        return np.concatenate([v, dyn.forward_dynamics(q, v, loop(0.0, q, v))])

    x0 = np.concatenate([q0, np.zeros(n)])
    J = np.column_stack([(f(x0 + 1e-7 * e) - f(x0 - 1e-7 * e)) / 2e-7 for e in np.eye(2 * n)])
    frequencies = np.abs(np.linalg.eigvals(J).imag)
    assert np.min(np.abs(frequencies[frequencies > 1e-3] - omega)) < 5e-3 * omega


def test_captured_elastic_frequencies_are_the_simulated_motion_s(flex):
    """The captured system linearised about the capture configuration (eigenvalues of M_r^-1 K_r):
    joints free against the free motion's spectrum (2 s: the arm swings slowly meanwhile), q1, q2
    held against the spectrum once computed torque has brought them back (10-30 s); every strong
    peak within 1 % of a linearised frequency, and the strongest of each within 1e-3."""
    from vmscap.elastic import dominant_frequencies, elastic_frequencies

    control = parse_control({"actuated": ["q1", "q2"], "kp": 1.0, "damping_ratio": 1.0}, flex.spec.path)
    for sc, run, window, held in ((flexible(flex, modes=2), False, (0.0, 2.0), ()),
                                  (flex, control, (10.0, 30.0), ("q1", "q2"))):
        hit, dyn, _, t, Q, V = sc.with_simulation(duration=window[1], output_step=1e-3).run(capture="weld", control=run)
        linear = elastic_frequencies(dyn.tree, dyn.initial_state(hit)[0], held=held)
        elastic = [i for i, n in enumerate(dyn.coordinate_names) if n in sc.vms.built.elastic]
        k = t >= window[0]
        peaks = dominant_frequencies(t[k], Q[k][:, elastic], count=len(linear), floor=1e-2)
        assert len(peaks) >= 2
        errors = [np.min(np.abs(linear - w)) / w for w in peaks]
        assert max(errors) < 1e-2 and errors[0] < 1e-3


def test_more_modes_converge_to_the_segments_chain_s_frequencies(flex):
    """The full-coupling model's captured frequencies (joints free, then held) approach the segments
    chain's of the same pieces (N = 20) from above as modes are added (Rayleigh-Ritz: the modes'
    span grows inside the chain's)."""
    from vmscap.elastic import elastic_frequencies

    def lowest(sc, held=()):
        dyn = sc.captured("weld")
        return elastic_frequencies(dyn.tree, dyn.initial_state(sc.impact("weld"))[0], held=held)[:2]

    for held in ((), ("q1", "q2")):
        chain = lowest(flexible(flex, model="segments", segments=20), held)
        errors = np.array([lowest(flexible(flex, modes=n), held) / chain - 1 for n in (1, 2, 3, 4)])
        assert np.all(errors > -1e-9) and np.all(np.diff(errors, axis=0) <= 1e-9)
        assert errors[-1].max() < 2e-3


def test_simulate_and_modes_commands_on_a_flexible_scenario(tmp_path, capsys):
    assert main(["simulate", str(FLEX), "--json", "--duration", "2"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert len(out["final_vms_position"]) == 7
    assert out["coordinates"] == ["x_b", "y_b", "theta0", "q1", "w1_1", "q2", "w2_1"]
    assert out["elastic_coordinates"] == ["w1_1", "w2_1"]
    assert main(["modes", str(FLEX), "--urdf", str(tmp_path / "flex.urdf"), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["elastic_coordinates"] == ["w1_1", "w2_1"]
    text = (tmp_path / "flex.urdf").read_text()
    root = ET.fromstring(text)  # a plain URDF: any parser reads it, Pinocchio builds it
    assert root.tag == "robot" and len(root.findall(".//spring")) == 2
    assert pin.buildModelFromXML(text, mimic=True).nv == 7  # the modal joints, the chain mimicking them


def test_modes_option_is_the_files_modes(tmp_path, capsys):
    """`vmscap modes --modes 3` and [flexible] modes = 3 are the same model: coordinates, URDF, frequencies."""
    assert main(["modes", str(FLEX), "--modes", "3", "--json", "--urdf", str(tmp_path / "a.urdf")]) == 0
    by_option = json.loads(capsys.readouterr().out)
    text = FLEX.read_text().replace('"../', f'"{SCENARIOS.parent}/').replace("modes = 1  ", "modes = 3  ")
    path = tmp_path / "three.toml"
    path.write_text(text)
    assert main(["modes", str(path), "--json", "--urdf", str(tmp_path / "b.urdf")]) == 0
    by_file = json.loads(capsys.readouterr().out)
    assert by_option["elastic_coordinates"] == by_file["elastic_coordinates"] == [
        "w1_1", "w1_2", "w1_3", "w2_1", "w2_2", "w2_3"]
    assert by_option["captured_frequencies"] == by_file["captured_frequencies"]
    assert (tmp_path / "a.urdf").read_text() == (tmp_path / "b.urdf").read_text()
    assert main(["simulate", str(path), "--json", "--duration", "0.2"]) == 0
    assert json.loads(capsys.readouterr().out)["elastic_coordinates"] == by_file["elastic_coordinates"]


def test_modes_command_on_a_pinv_scenario_gives_the_welded_frequencies(tmp_path, capsys):
    text = FLEX.read_text().replace('"../', f'"{SCENARIOS.parent}/').replace('capture = "weld"', 'capture = "pinv"')
    path = tmp_path / "pinv.toml"
    path.write_text(text)
    assert main(["modes", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["captured_frequencies"]["capture"] == "weld"


def test_tip_lumped_model_refuses_modes_heavier_than_the_link(tmp_path, capsys):
    text = FLEX.read_text().replace('"../', f'"{SCENARIOS.parent}/').replace(
        'model = "assumed-modes"', 'model = "tip-lumped"').replace("modes = 1  ", "modes = 3  ")
    path = tmp_path / "lumped.toml"
    path.write_text(text)
    code = main(["simulate", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), ["'link1' is lighter (300 kg)", 'model = "assumed-modes"'])


def test_bad_flexible_scenario_in_simulate(tmp_path, capsys):
    text = FLEX.read_text().replace('"../', f'"{SCENARIOS.parent}/').replace("model = \"assumed-modes\"", "model = \"rubber\"")
    path = tmp_path / "bad.toml"
    path.write_text(text)
    code = main(["simulate", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), ["flexible.model = 'rubber'", "assumed-modes"])


def test_structural_damping_dissipates_and_only_that(flex):
    """damping_ratio > 0: kinetic + elastic energy never rises, the vibration decays; momentum stays."""
    sc = vmscap.Scenario.from_spec(replace(flex.spec, flexible=replace(flex.spec.flexible, damping_ratio=0.05)))
    sc = sc.with_simulation(duration=10.0)
    _, dyn, _, t, Q, V = sc.run(capture="weld", control=False)
    energy = np.array([dyn.tree.kinetic_energy(q, v) + dyn.tree.elastic_energy(q) for q, v in zip(Q, V)])
    assert np.all(np.diff(energy) <= 1e-9 * energy[0]) and energy[-1] < 0.999 * energy[0]
    w = Q[:, dyn.coordinate_names.index("w1_1")]
    assert np.abs(w[-100:]).max() < 0.1 * np.abs(w[:100]).max()
    lin = np.array([dyn.tree.momentum(q, v)[0] for q, v in zip(Q, V)])
    assert np.ptp(lin, axis=0).max() <= 1e-8 * np.abs(lin[0]).max()


def test_segments_vms_keeps_the_rigid_mass_and_momentum(flex):
    """model = "segments": N pieces per link, springs EI/dl; the URDF's mass, momentum across the
    impact and over a short window (its highest frequencies grow as N^2: a short window)."""
    n = 6
    sc = vmscap.Scenario.from_spec(replace(flex.spec, flexible=replace(flex.spec.flexible, model="segments", segments=n)))
    assert sc.vms.nv == 5 + 2 * n and len(sc.vms.built.springs) == 2 * n
    rigid = vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml")
    mass = lambda vms: sum(vms.pinocchio_model.inertias[j].mass for j in range(vms.pinocchio_model.njoints))  # noqa: E731
    assert mass(sc.vms) == pytest.approx(mass(rigid.vms), rel=1e-12)
    hit = sc.impact("weld")
    assert np.allclose(hit.linear_momentum.after, hit.linear_momentum.before, atol=1e-9 * 3000)
    assert np.allclose(hit.angular_momentum.after, hit.angular_momentum.before, atol=1e-9 * 3000 * 10)
    _, dyn, _, t, Q, V = sc.with_simulation(duration=0.5, output_step=0.005).run(capture="weld", control=False)
    energy = np.array([dyn.tree.kinetic_energy(q, v) + dyn.tree.elastic_energy(q) for q, v in zip(Q, V)])
    assert np.ptp(energy) <= 1e-8 * energy[0]


def test_replay_draws_the_chain_of_an_assumed_modes_trajectory(flex, tmp_path):
    """replay shows an assumed-modes trajectory: its reduced coordinates mapped to the chain that
    Pinocchio's model (and the meshcat scene) has."""
    traj = flex.with_simulation(duration=0.2).simulate(control=False)
    path = traj.replay(tmp_path / "flex.html")
    assert path.stat().st_size > 500_000  # the scene: every piece's cylinder, the animation
