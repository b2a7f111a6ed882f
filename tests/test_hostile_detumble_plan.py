"""Hostile inputs to `vmscap detumble` and `vmscap plan` (and `Scenario.detumble`, `plan_capture`):
each case found to break (a traceback, a hang, a wrong exit code, a message naming the wrong key)
and fixed, kept as a cheap regression: refusals come before any integration, so each is
milliseconds."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import SCENARIOS

from vmscap import Scenario
from vmscap.cli import main
from vmscap.errors import UserError
from vmscap.rk import dop853, dop853_rows

VYAS = SCENARIOS / "vyas_detumble.toml"
SPACE = SCENARIOS / "space_robot_capture.toml"


def test_an_integration_over_a_span_of_round_off_returns_its_start():
    """2.2 -> 2.2000000000000006 (two sums of the same instant, the plan's search asks it): no step
    fits in the span; it was a StepFailure, an internal error of `vmscap plan --window 1,3`. The
    exact solution of x' = -x moves x by 6e-16 relative: the start state is it to round-off."""
    times = np.array([2.2, 2.2000000000000006])
    x = dop853(lambda t, x: -x, np.ones(2), times, 1e-12, 1e-14)
    assert np.allclose(x[-1], np.exp(-(times[1] - times[0])), rtol=1e-15, atol=0)
    rows = dop853_rows(lambda t, x: -x, np.ones((3, 2)), times, 1e-12, 1e-14)
    assert rows.shape == (2, 3, 2) and np.allclose(rows[-1], np.exp(-(times[1] - times[0])), rtol=1e-15, atol=0)


# --- detumble ------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def vyas():
    return Scenario.load(VYAS)


def _cli(capsys, *args) -> tuple[int, str]:
    code = main([str(a) for a in args])
    err = capsys.readouterr().err.strip()
    assert "internal error" not in err and len(err.splitlines()) <= 1, err
    return code, err


@pytest.mark.parametrize("limit, words", [
    ("1e-8", "the limits are too small"),  # 1e-300 made the default horizon 1e300 s: a loop without end
    ("1e-6", "longer than the longest run"),  # 1.2e6 s, 1e8 control steps: hours
])
def test_a_tiny_joint_torque_limit_is_refused_before_the_run(capsys, limit, words):
    code, err = _cli(capsys, "detumble", VYAS, "--actuation", "none", "--joint-torque-limit", limit)
    assert code == 2 and words in err and "joint-momentum estimate" in err


@pytest.mark.parametrize("options, words", [
    ({"horizon": 1e300}, "longer than the longest run"),  # ran for ever when the law never settled
    ({"control_step": 1e300}, "longer than the default horizon"),  # one step of 1e300 s: for ever
    ({"control_step": 1e-300}, "a longer control step"),
    ({"control_step": 100.0, "horizon": 1.0}, "longer than the horizon"),
    ({"joint_torque_limit": True}, "expected a number > 0"),  # was a limit of 1 N m
])
def test_run_lengths_beyond_the_caps_are_refused(vyas, options, words):
    with pytest.raises(UserError, match=words):
        vyas.detumble("qp", actuation="none", **options)


@pytest.mark.parametrize("args, words", [
    # 0.001 N m on the space robot: |dh| 11.8 N m s wants ~1.2e4 s; it searched to the 60 s cap, exit 3
    (("--law", "optimal", "--joint-torque-limit", "5", "--grasp-moment-limit", "0.001"), "beyond the horizon cap 60 s"),
    (("--law", "optimal", "--joint-torque-limit", "5", "--grasp-moment-limit", "1", "--horizon", "2"),
     "beyond the horizon cap 2 s"),
    (("--law", "qp", "--joint-torque-limit", "5", "--horizon", "-1"), "horizon = -1"),
])
@pytest.mark.filterwarnings("ignore::DeprecationWarning")  # crocoddyl's import of meshcat's zmq server, under pytest
def test_a_horizon_cap_a_grasp_bound_cannot_meet_is_refused(capsys, args, words):
    code, err = _cli(capsys, "detumble", SPACE, *args)
    assert code == 2 and words in err, err


def test_the_horizon_option_reaches_the_law(capsys):
    """--horizon shorter than Aghili's |h_s| / tau_b (1.335 s on Vyas's system at 0.1 N m): infeasible."""
    code, err = _cli(capsys, "detumble", VYAS, "--law", "aghili", "--actuation", "none", "--grasp-moment-limit", "0.1",
                     "--horizon", "1")
    assert code == 2 and "shorter than the bound on the time to rest" in err and "1.335 s" in err


@pytest.mark.parametrize("options, key", [
    ({"kp": float("nan")}, "kp"), ({"kp": -1.0}, "kp"), ({"kp": "x"}, "kp"),  # NaN, -1: hung; "x": ValueError
    ({"damping_ratio": -1.0}, "damping_ratio"), ({"damping_ratio": float("nan")}, "damping_ratio"),
    ({"kp": [1.0, 2.0]}, "kp"),  # two gains for three joints: numpy's broadcast error
])
def test_the_hold_laws_gains_are_checked(vyas, options, key):
    with pytest.raises(UserError, match=key):
        vyas.detumble("hold", actuation="none", **options)


# --- plan ----------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def robot():
    return Scenario.load(SPACE)


@pytest.mark.parametrize("objective, words", [
    ("impulse=1,impulse=2", "impulse appears twice"),  # was planned, the first weight lost
    ("impulse=0", "every weight is 0"),  # ranked every grasp alike: a plan of nothing
    ("impulse=0,energy=0", "every weight is 0"),
    ("impulse=1,,base-rate=1", "unknown objective ''"),
    ("", "unknown objective ''"),  # the API's "" was the [plan] default
    (3, "expected a string naming one of"),
])
def test_objectives_that_mean_nothing_are_refused(robot, objective, words):
    with pytest.raises(UserError, match=words):
        robot.plan_capture(objective, (1.0, 2.0))


def test_an_empty_objective_on_the_command_line_is_refused(capsys):
    code, err = _cli(capsys, "plan", SPACE, "--objective=", "--window", "1,2")
    assert code == 2 and "--objective = ''" in err


@pytest.mark.parametrize("line, key, words", [
    ('objective = "impulse=abc"', "plan.objective", "weight 'abc'"),  # was said of --objective
    ('objective = "impulse,impulse"', "plan.objective", "twice"),
    ("window = [1.0, 1e9]", "plan.window", "at most 600 s"),  # was said of --window
])
def test_a_plan_tables_errors_name_its_key(tmp_path, line, key, words):
    text = SPACE.read_text().replace('"../', f'"{SPACE.parent.parent}/')
    path = tmp_path / "bad.toml"
    path.write_text(text[: text.index("[plan]")] + "[plan]\n" + line + "\n")
    with pytest.raises(UserError, match=f"bad.toml: {key.replace('.', '[.]')} = .*{words}"):
        Scenario.load(path)


@pytest.mark.parametrize("options, key", [
    ({"samples": 2.5}, "samples"), ({"samples": True}, "samples"), ({"samples": -5}, "samples"),  # numpy's errors
    ({"samples": 1}, "samples"),  # the command line refused it, the API planned on one instant
    ({"samples": 10**9}, "samples"),  # hung on the grid
    ({"self_motion": "yes"}, "self_motion"), ({"soft": "no"}, "soft"), ({"simulate": None}, "simulate"),
    ({"measurements": "poses.csv"}, "measurements"),  # AttributeError deep in the estimator
    ({"noise": (0.001, 0.001)}, "noise"),  # weighed nothing without measurements: silently ignored
    ({"window": [True, 2.0]}, "window"), ({"window": ["1", "2"]}, "window"),
])
def test_plan_options_of_the_wrong_kind_are_refused(robot, options, key):
    options = {"window": (1.0, 2.0), **options}
    with pytest.raises(UserError, match=key):
        robot.plan_capture("impulse", **options)


def test_simulated_measurements_beyond_the_caps_are_refused(robot):
    from vmscap.plan import simulate_poses

    with pytest.raises(UserError, match="at most 1000000"):  # ValueError: maximum allowed size exceeded
        simulate_poses(robot, (0.0, 5.0), 1e300)
    with pytest.raises(UserError, match="T1 <= 100000"):  # MemoryError: 74.5 GiB
        simulate_poses(robot, (0.0, 1e9))
    with pytest.raises(UserError, match="--seed"):  # numpy's ValueError
        simulate_poses(robot, (0.0, 5.0), 10.0, (0.0, 0.0), -1)


def _poses(tmp_path, t, x=1.0):
    rows = ["t,x_O,y_O,z_O,qx_O,qy_O,qz_O,qw_O"] + [f"{ti!r},{x!r},0,0,0,0,0,1" for ti in t]
    path = tmp_path / "poses.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("t, x, words", [
    ([1e300 * (i + 1) for i in range(12)], 1.0, "line 2: t = 1e[+]300: expected at most"),  # einsum's ValueError
    ([1e-300 * (i + 1) for i in range(12)], 1.0, "line 3: .*closer than 1e-06 s"),  # hung on overflowing rates
    ([0.1 * i for i in range(12)], 1e300, "line 2: .*more than 1e[+]06 m"),  # a NotConverged of NaN
])
def test_measured_poses_the_fit_cannot_take_are_refused_by_line(robot, tmp_path, t, x, words):
    from vmscap.plan import read_poses

    with pytest.raises(UserError, match=words):
        read_poses(_poses(tmp_path, t, x), robot.kinematics)
    with pytest.raises(UserError, match="path = None"):
        read_poses(None, robot.kinematics)


# --- files ---------------------------------------------------------------------------------------


def test_a_typo_in_a_planar_base_table_is_named(tmp_path):
    """`thruster_forc` made the file 3D (a [base] key beyond the actuators'), and the message was
    about the planar satellite's `radius`, which the 3D schema refuses."""
    text = VYAS.read_text().replace('"../', f'"{VYAS.parent.parent}/').replace("thruster_force", "thruster_forc")
    path = tmp_path / "typo.toml"
    path.write_text(text)
    with pytest.raises(UserError, match=r"typo.toml: base\.thruster_forc: unknown key; expected one of actuation"):
        Scenario.load(path)


def test_a_replay_that_is_a_folder_is_refused_before_the_work(capsys, tmp_path):
    """With --force the folder was found only when the finished run moved its files in."""
    (tmp_path / "motion.html").mkdir()
    code, err = _cli(capsys, "detumble", VYAS, "--actuation", "none", "--joint-torque-limit", "1e-300",
                     "--replay", tmp_path / "motion.html", "--force")
    assert code == 2 and "motion.html: is a folder" in err  # before the limit's refusal: before any work


def test_measured_poses_from_a_spreadsheet_with_a_byte_order_mark_are_read(robot, tmp_path):
    """Its first column read "\\ufefft": "no column 't'", of a file whose header shows t."""
    from vmscap.plan import read_poses

    path = _poses(tmp_path, [0.1 * i for i in range(12)])
    path.write_bytes(b"\xef\xbb\xbf" + path.read_bytes())
    poses = read_poses(path, robot.kinematics)
    assert np.array_equal(poses.t, [0.1 * i for i in range(12)]) and np.allclose(poses.position[:, 0], 1.0)


def test_a_detumble_trajectory_names_its_scenario_for_replay(capsys, tmp_path):
    """`vmscap replay DIR/trajectory.csv` of a detumble run took the default scenario (the thesis's
    2-link robot, whose columns Vyas's 3-joint table also holds) and animated the wrong robot."""
    from vmscap import provenance

    code, _ = _cli(capsys, "detumble", VYAS, "--actuation", "none", "--out", tmp_path)
    assert code == 0 and provenance.scenario_of(tmp_path / "trajectory.csv") == VYAS.resolve()


def test_a_urdf_effort_of_zero_asks_for_a_torque_limit(tmp_path):
    """effort="0" (how many URDFs say "not stated") gave a divide-by-zero warning and `horizon = inf`."""
    models = SCENARIOS.parent.parent / "tests" / "models"
    urdf = (models / "box_robot_5.urdf").read_text().replace(
        '<axis xyz="0 0 1"/></joint>', '<axis xyz="0 0 1"/><limit effort="0" velocity="1" lower="-3" upper="3"/></joint>')
    (tmp_path / "robot.urdf").write_text(urdf)
    text = (models / "box_robot_capture.toml").read_text().replace('"box_robot_5.urdf"', '"robot.urdf"').replace(
        '"box_satellite_200.urdf"', f'"{models / "box_satellite_200.urdf"}"')
    (tmp_path / "case.toml").write_text(text)
    with pytest.raises(UserError, match="joint 'joint1' has effort 0 in its URDF: give --joint-torque-limit"):
        Scenario.load(tmp_path / "case.toml").detumble("qp")


@pytest.mark.parametrize("line", ["wheel_inertia = 1e-300", "wheel_inertia = 1e300"])
def test_a_wheel_rotor_outside_physical_inertias_is_refused(tmp_path, line):
    """1e-300 kg m^2: warnings, then "integration failed at t = 0"; 1e300: "angular momentum inf"."""
    wheels = SCENARIOS / "space_robot_wheels.toml"
    path = tmp_path / "wheels.toml"
    path.write_text(wheels.read_text().replace('"../', f'"{SCENARIOS.parent}/').replace("wheel_inertia = 0.05", line))
    with pytest.raises(UserError, match=r"base\.wheel_inertia = 1e[+-]300: expected a number in \[1e-06, 1000\]"):
        Scenario.load(path)


@pytest.mark.parametrize("option", ["--grasp-force-limit", "--grasp-moment-limit", "--joint-torque-limit"])
def test_a_limit_below_the_qp_solvers_tolerance_is_refused(capsys, option):
    """--grasp-force-limit 1e-320: NaN cuts, every QP of the run at its iteration cap (no end in 120 s)."""
    code, err = _cli(capsys, "detumble", VYAS, "--actuation", "none", option, "1e-320")
    assert code == 2 and f"{option} = 1e-320: expected a limit >= 1e-09" in err


def test_a_plan_of_flexible_links_is_refused():
    """Pinocchio's frame Jacobian refused the reduced model: `vmscap plan thesis_sim1_flexible.toml`
    was an internal error."""
    flexible = Scenario.load(SCENARIOS / "thesis_sim1_flexible.toml")
    with pytest.raises(UserError, match="capture planning takes rigid links: remove \\[flexible\\]"):
        flexible.plan_capture("impulse", (1.0, 2.0))


def test_a_state_of_the_wrong_size_or_apart_is_a_user_error(robot):
    """`Scenario.at_state` (a plan's `scenario()`) raised bare ValueErrors."""
    with pytest.raises(UserError, match="q = .*expected"):
        robot.at_state(robot.q0[:-1], robot.v0)
    with pytest.raises(UserError, match="v\\[0\\] = nan|v = .*finite"):
        robot.at_state(robot.q0, np.full_like(robot.v0, np.nan))
    q = robot.q0.copy()
    q[robot.vms.nq] += 1.0  # the satellite a metre away
    with pytest.raises(UserError, match="1 m from the end-effector"):
        robot.at_state(q, robot.v0)
    assert robot.at_state(robot.q0, robot.v0).q0.tolist() == robot.q0.tolist()


def test_detumbles_help_names_its_default_scenario(capsys):
    """It said the thesis's Simulation 1; the command loads the space robot."""
    with pytest.raises(SystemExit):
        main(["detumble", "--help"])
    assert "space_robot_capture.toml" in " ".join(capsys.readouterr().out.split())


def test_a_detumble_figure_to_a_path_that_is_no_file_name_is_refused(vyas):
    """`result.plot(3)`: pathlib's TypeError from inside the atomic write."""
    result = vyas.detumble("qp", actuation="none")
    with pytest.raises(UserError, match="path = 3: expected a file name"):
        result.plot(3)


@pytest.mark.parametrize("args, words", [
    (("--seed", "1"), "--seed: shapes simulated measurements, which --noise"),  # ignored: a plan on the exact state
    (("--rate", "5"), "--rate: shapes simulated measurements, which --noise"),
    (("--rate", "5", "--measurements", "poses.csv"), "--rate: shapes simulated measurements; it cannot go"),
])
def test_options_of_simulated_measurements_alone_are_refused(capsys, args, words):
    code, err = _cli(capsys, "plan", SPACE, "--window", "1,2", *args)
    assert code == 2 and words in err
