"""Computed torque after the capture: the error ODE (4.31), momentum under internal and external
torques, the guessed-mass damping ratio (5.13), the thesis's critically damped peak."""

from __future__ import annotations

import json

import numpy as np
import oracles
import pytest
from conftest import SCENARIOS, assert_one_line_error
from scipy.integrate import cumulative_simpson
from scipy.linalg import expm

import vmscap
from vmscap.cli import main
from vmscap.config import ControlSpec
from vmscap.engine import reduced_dynamics

ARM = ("theta0", "q1", "q2")


def error_by_expm(e0, edot0, kp, kd, t):
    """Solution of e'' + kd e' + kp e = 0 by the matrix exponential of its state matrix (4.32)."""
    A = np.array([[0.0, 1.0], [-kp, -kd]])
    return np.array([(expm(A * ti) @ [e0, edot0])[0] for ti in t])


def test_schur_complement_is_the_inverse_of_the_inverse_block(sim1):
    """M~ = ((M^-1)_rr)^-1 and C~ = M~ (M^-1 C)_r: the reduced model (4.25) reproduces the plant's
    actuated accelerations under any u, with the unactuated coordinates free."""
    M = sim1.captured("weld").mass_matrix(sim1.p0)
    C = np.arange(1.0, 6.0)
    for r in ([2, 3, 4], [3, 4], [4]):
        Mr, Cr = reduced_dynamics(M, C, r)
        Minv = np.linalg.inv(M)
        assert np.allclose(Mr, np.linalg.inv(Minv[np.ix_(r, r)]), rtol=1e-9)
        assert np.allclose(Cr, Mr @ (Minv @ C)[r], rtol=1e-9)


@pytest.mark.parametrize("capture", ["pinv", "weld", "hinge"])
@pytest.mark.parametrize("actuated", [ARM, ("q1", "q2")])
def test_exact_model_error_obeys_the_linear_ode(sim1, capture, actuated):
    """e'' + K_d e' + K_p e = 0 (4.31) for xi = 0.5, 1, 1.5: simulated vs exact, <= 1e-6 rad over 10 s."""
    for xi in (0.5, 1.0, 1.5):
        spec = ControlSpec(actuated=actuated, kp=1.0, damping_ratio=xi)
        traj = sim1.simulate(capture=capture, duration=10.0, control=spec, output_step=0.05)
        kd = 2 * xi
        for j, name in enumerate(actuated):
            i = traj.coordinate_names.index(name)
            e = traj.desired[:, j] - traj.p[:, i]
            expected = error_by_expm(0.0, -traj.pdot[0, i], 1.0, kd, traj.t)
            assert np.abs(e - expected).max() <= 1e-6, (xi, name)


def test_per_coordinate_gains(sim1):
    spec = ControlSpec(actuated=("q1", "q2"), kp=(1.0, 4.0), damping_ratio=(0.7, 1.2))
    traj = sim1.simulate(duration=8.0, control=spec, output_step=0.05)
    for j, (kp, xi) in enumerate(((1.0, 0.7), (4.0, 1.2))):
        i = traj.coordinate_names.index(spec.actuated[j])
        e = traj.desired[:, j] - traj.p[:, i]
        assert np.abs(e - error_by_expm(0.0, -traj.pdot[0, i], kp, 2 * xi * np.sqrt(kp), traj.t)).max() <= 1e-6


@pytest.mark.parametrize("capture", ["weld", "hinge"])
def test_momentum_under_joint_and_base_torques(sim1, capture):
    """Joint torques are internal: linear momentum is kept. A torque on theta0 acts on the base from
    outside: the angular momentum changes by its integral; without it, it is kept."""
    with_base = sim1.simulate(capture=capture, duration=10.0, output_step=0.002,
                              control=ControlSpec(actuated=ARM, guess_mass=2000.0))
    arm_only = sim1.simulate(capture=capture, duration=10.0, output_step=0.01,
                             control=ControlSpec(actuated=("q1", "q2"), guess_mass=2000.0))
    for traj in (with_base, arm_only):
        P = traj.linear_momentum
        assert np.linalg.norm(P - P[0], axis=1).max() <= 1e-8 * np.linalg.norm(P[0])
    L = with_base.angular_momentum[:, 2]
    integral = cumulative_simpson(with_base.torque[:, 0], x=with_base.t, initial=0.0)
    assert np.abs(L - L[0]).max() > 1.0  # the base torque does change it
    assert np.abs((L - L[0]) - integral).max() <= 1e-6 * np.abs(integral).max()
    L = arm_only.angular_momentum
    assert np.linalg.norm(L - L[0], axis=1).max() <= 1e-8 * np.linalg.norm(L[0])


def test_guessed_mass_damping_ratio_follows_eq_5_13(write_scenario):
    """One decoupled joint (q2 actuated, everything else free), small motion: the closed loop is
    m~ e'' + m^ K_d e' + m^ K_p e = 0, so xi' = xi sqrt(m^/m~) (5.13), with m~ and m^ the reduced
    inertias of the true and the guessed system (from the oracle's weld mass matrix). The motion is
    kept small (|e| ~ 1e-4 rad): the deviation from (5.13) is the variation of m~(q2) along the
    motion, and it shrinks in proportion to the amplitude (2e-3 at 1e-3 rad)."""
    guess = 1200.0  # the true mass is the scenario's 3000 kg
    path = write_scenario(v_sat=(0.001, 0.0, 0.0), extra="duration = 30.0\n[control]\nactuated = [\"q2\"]\n"
                          f"kp = 1.0\ndamping_ratio = 1.0\nguess_mass = {guess}\n")
    sc = vmscap.Scenario.load(path)
    traj = sc.simulate(output_step=0.01)
    m_true = reduced_dynamics(oracles.weld_mass_matrix(sc.p0, sc.psi0, sc.p0), np.zeros(5), [4])[0][0, 0]
    guess_params = oracles.Params(mO=guess)
    m_hat = reduced_dynamics(oracles.weld_mass_matrix(sc.p0, sc.psi0, sc.p0, guess_params), np.zeros(5), [4])[0][0, 0]
    # fit e'' = -a e' - b e on the simulated motion
    e = traj.p[:, 4] - traj.desired[:, 0]
    edot = traj.pdot[:, 4]
    eddot = np.gradient(edot, traj.t, edge_order=2)
    (a, b), *_ = np.linalg.lstsq(np.column_stack([edot, e])[5:-5], -eddot[5:-5], rcond=None)
    xi_fit = a / (2 * np.sqrt(b))
    assert b == pytest.approx(m_hat / m_true, rel=1e-3)  # omega_n'^2 = (m^/m~) K_p
    assert xi_fit == pytest.approx(np.sqrt(m_hat / m_true), rel=1e-3)
    assert xi_fit < 0.9  # the guess really changed the damping


def test_simulation_1_critically_damped_peaks_at_one_second(capsys):
    """K_p = 1, xi = 1, exact model: e = v0 t e^-t peaks at t = 1 s with |e| = v0 / e."""
    code = main(["simulate", str(SCENARIOS / "thesis_sim1_control.toml"), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    v0 = data["impact"]["vms_velocity"]
    for name, i in (("q1", 3), ("q2", 4)):
        assert data["peak_time"][name] == pytest.approx(1.0, abs=1e-3)
        assert data["peak_deviation"][name] == pytest.approx(v0[i] / np.e, rel=1e-4)
    assert set(data["peak_deviation"]) == set(ARM)
    assert len(data["final_vms_position"]) == 5 and len(data["final_vms_velocity"]) == 5


def test_controller_with_another_capture_model_still_brings_the_arm_back(sim1):
    """The thesis's pinv model with a wrong mass inside the controller of a welded plant (two
    modelling errors): with the base's rotation held too, the joints return to the capture
    configuration."""
    traj = sim1.simulate(capture="weld", duration=40.0, output_step=0.5,
                         control=ControlSpec(actuated=ARM, guess_mass=2000.0, model="pinv"))
    assert np.abs(traj.p[:, 3:5] - sim1.p0[3:5]).max() > 0.03  # it did move
    assert np.abs(traj.p[-1, 2:5] - sim1.p0[2:5]).max() < 1e-9


def test_arm_only_control_with_a_wrong_mass_leaves_a_steady_offset(sim1):
    """With only q1, q2 actuated the locked system keeps spinning about its centre of mass (the
    impact's angular momentum), so C~ != 0 at steady state and a wrong guess leaves the offset
    e = (M^ K_p)^-1 (C~ - C^), which the exact model does not have."""
    spec = ControlSpec(actuated=("q1", "q2"), guess_mass=2000.0)
    wrong = sim1.simulate(duration=60.0, output_step=1.0, control=spec)
    exact = sim1.simulate(duration=60.0, output_step=1.0, control=ControlSpec(actuated=("q1", "q2")))
    assert abs(wrong.pdot[-1, 2]) > 1e-4  # the base turns at a steady rate
    assert np.abs(wrong.p[-1, 3:5] - sim1.p0[3:5]).max() > 1e-3
    assert np.abs(wrong.p[-1, 3:5] - wrong.p[-20, 3:5]).max() < 1e-6  # steady, not slow
    assert np.abs(exact.p[-1, 3:5] - sim1.p0[3:5]).max() < 1e-9


def test_damping_ratio_list_writes_the_comparison(capsys, tmp_path):
    code = main(["simulate", str(SCENARIOS / "thesis_sim2_control.toml"), "--damping-ratio", "0.5,1,1.5",
                 "--duration", "5", "--out", str(tmp_path), "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert [r["damping_ratio"] for r in data["runs"]] == [0.5, 1.0, 1.5]
    for name in ("trajectory_xi0.5.csv", "trajectory_xi1.csv", "trajectory_xi1.5.csv", "damping.png", "torques.png"):
        assert (tmp_path / name).is_file()
    header = (tmp_path / "trajectory_xi1.csv").read_text().splitlines()[0].split(",")
    assert header[-3:] == ["torque_theta0", "torque_q1", "torque_q2"]
    # underdamped peaks higher
    peaks = [abs(r["peak_deviation"]["q2"]) for r in data["runs"]]
    assert peaks[0] > peaks[1] > peaks[2]


def test_no_control_runs_free(capsys):
    code = main(["simulate", str(SCENARIOS / "thesis_sim1_control.toml"), "--no-control", "--json", "--duration", "2"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and "peak_deviation" not in data and "control" not in data


BAD_CONTROL = {
    "unknown coordinate": (["--actuated", "theta0,elbow"], ["control.actuated", "elbow", "not a VMS joint"]),
    "kp zero": (["--kp", "0"], ["--kp", "> 0"]),
    "kp negative": (["--kp", "-1"], ["--kp", "> 0"]),
    "xi negative": (["--damping-ratio", "-0.5"], ["--damping-ratio", ">= 0"]),
    "guess zero": (["--guess-mass", "0"], ["--guess-mass", "> 0"]),
    "guess negative": (["--guess-mass", "-10"], ["--guess-mass", "> 0"]),
    "every coordinate": (["--actuated", "x_b,y_b,theta0,q1,q2"], ["control.actuated", "base", "free"]),
    "repeated coordinate": (["--actuated", "q1,q1"], ["--actuated", "twice"]),
    "no-control with options": (["--no-control", "--kp", "2"], ["--no-control"]),
}


@pytest.mark.parametrize("name", sorted(BAD_CONTROL))
def test_bad_control_input(name, capsys):
    argv, words = BAD_CONTROL[name]
    code = main(["simulate", str(SCENARIOS / "thesis_sim1_control.toml"), *argv])
    assert_one_line_error(code, *capsys.readouterr(), words)


@pytest.mark.parametrize("table, words", [
    ('actuated = ["q3"]', ["control.actuated", "q3"]),
    ('actuated = []', ["control.actuated", "non-empty"]),
    ('actuated = []\nkp = 1.0', ["control.actuated", "non-empty"]),
    ('actuated = ["q1"]\nkp = -2.0', ["control.kp", "> 0"]),
    ('actuated = ["q1", "q2"]\nkp = [1.0]', ["control.kp", "one value per actuated"]),
    ('actuated = ["q1"]\ndamping_ratio = -1', ["control.damping_ratio", ">= 0"]),
    ('actuated = ["q1"]\nguess_mass = 0', ["control.guess_mass", "> 0"]),
    ('actuated = ["q1"]\nmodel = "glue"', ["control.model", "glue"]),
    ('actuated = ["q1"]\ngain = 3', ["control.gain", "unknown key"]),
])
def test_bad_control_table(table, words, write_scenario, capsys):
    path = write_scenario(extra="[control]\n" + table + "\n")
    code = main(["simulate", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and str(path) in err
    for word in words:
        assert word in err, (word, err)


def test_tracking_a_time_function_obeys_the_same_error_ode(sim1):
    """A desired motion q_d(t) (here a slow sine on q2 from the capture configuration): with the
    exact model the error e = q_d - q still follows e'' + K_d e' + K_p e = 0 from e(0) = 0,
    e'(0) = q_d'(0) - q'(0+)."""
    q20, amp, w = sim1.p0[4], 0.05, 0.7
    base = sim1.p0[2:4]

    def desired(t):
        return (np.array([base[0], base[1], q20 + amp * np.sin(w * t)]),
                np.array([0.0, 0.0, amp * w * np.cos(w * t)]),
                np.array([0.0, 0.0, -amp * w * w * np.sin(w * t)]))

    traj = sim1.simulate(duration=10.0, output_step=0.05, control=ControlSpec(actuated=ARM), desired=desired)
    e = traj.desired[:, 2] - traj.p[:, 4]
    expected = error_by_expm(0.0, amp * w - traj.pdot[0, 4], 1.0, 2.0, traj.t)
    assert np.abs(e - expected).max() <= 1e-6
    assert np.ptp(traj.p[-40:, 4]) > 0.05  # it does follow the sine


def test_a_runaway_closed_loop_is_reported_with_time_and_state(write_scenario, capsys):
    """A hinged 800 kg satellite under a controller that believes 2000 kg spins up without bound:
    the integration stops and says when and where, in one line, instead of running for ever."""
    path = write_scenario(mass=800.0, gamma=0.2, p0=(4.0, 2.0, np.pi / 2, 0.3, 1.2), capture="hinge",
                          v_sat=(0.6, -0.4, 0.02),
                          extra='[control]\nactuated = ["theta0", "q1", "q2"]\nguess_mass = 2000.0\n')
    code = main(["simulate", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), ["integration stopped at t =", "runs away", "state ="])


@pytest.mark.parametrize("scenario, capture", [("thesis_sim1_control.toml", "weld"), ("thesis_sim1_control.toml", "hinge"),
                                               ("thesis_sim1_control.toml", "pinv"), ("ur5_capture.toml", "hinge"),
                                               ("thesis_sim1_flexible_control.toml", "weld")])
def test_the_exact_closed_loop_in_one_pass_is_the_plant_under_the_laws_torques(scenario, capture):
    """With the exact model, the loop's accelerations come from the pass that gives u (M^-1's actuated
    columns, or the Schur complement's q-ddot_t): they equal the plant's forward dynamics under the
    law's torques to round-off (64 eps cond(M), relative: the base outweighs the hinged disk 1e4
    times), and the actuated ones are the commanded accelerations (4.31)."""
    sc = vmscap.Scenario.load(SCENARIOS / scenario)
    run = sc.run(capture=capture, duration=2.0, control=ControlSpec(kp=1.0, damping_ratio=0.7))  # no guess
    loop = run.loop
    assert loop is not None and loop.plant is loop.model
    for k in (0, len(run.t) // 2, -1):
        q, v = run.q[k], run.v[k] * 1.7  # off the path too: any state
        fused = loop.accelerations(0.3, q, v)
        separate = loop.plant.forward_dynamics(q, v, loop(0.3, q, v))
        round_off = 64 * np.finfo(float).eps * np.linalg.cond(loop.plant.mass_matrix(q))
        assert np.abs(fused - separate).max() <= round_off * max(1.0, np.abs(separate).max())
        actuated = [loop.plant.joint_index(n)[1] for n in loop.actuated]
        assert np.allclose(fused[actuated], loop.law.command(0.3, q, v), rtol=1e-10, atol=1e-12)


def test_a_guessed_pinv_controller_shares_the_plants_pass_and_its_numbers(sim1, write_scenario):
    """The pinv plant and a controller that differs in the satellite's mass only share (4.19)'s
    geometry per state: the same accelerations as the plant's forward dynamics under the guessed
    model's u, to round-off; a guessed satellite of another shape does not pair."""
    sc = sim1.with_control(guess_mass=2000.0)
    run = sc.run(capture="pinv", duration=2.0)
    loop = run.loop
    assert loop._paired and loop.model is not loop.plant
    for k in (0, -1):
        q, v = run.q[k], run.v[k] * 1.3
        separate = loop.plant.forward_dynamics(q, v, loop(0.2, q, v))
        round_off = 64 * np.finfo(float).eps * np.linalg.cond(loop.plant.mass_matrix(q))
        assert np.abs(loop.accelerations(0.2, q, v) - separate).max() <= round_off * max(1.0, np.abs(separate).max())
    from vmscap.capture import captured_dynamics

    wider = vmscap.Scenario.load(write_scenario(radius=0.2))
    assert not loop.plant.pairs_with(captured_dynamics(sim1.vms, wider.satellite, sim1.p0, wider.psi0, "pinv"))
