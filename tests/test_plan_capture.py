"""A planned capture end to end: the approach flown by vmscap with the base reacting reaches the
grasp pose at the planned instant, the impact that happens is the predicted one, momentum holds,
and `vmscap plan` says what it did (or why not) in JSON or in one line."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap.plan.planner import CapturePlan

ROBOT = SCENARIOS / "space_robot_capture.toml"


@pytest.fixture(scope="module")
def plan(robot) -> CapturePlan:
    return robot.plan_capture("impulse", (2.0, 5.0), samples=4)


def _rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def test_the_simulated_approach_reaches_the_grasp_and_the_predicted_impact_happens(plan):
    position, rotation = plan.reached
    assert position <= 1e-3 and rotation <= 1e-3  # the 1 mm, 1 mrad (it is ~1e-9 noise-free)
    assert _rel(plan.predicted.impulse, plan.simulated.impulse) <= 1e-6
    assert _rel(plan.predicted.vms_velocity, plan.simulated.vms_velocity) <= 1e-6
    assert abs(plan.predicted.energy_loss - plan.simulated.energy_loss) <= 1e-6 * plan.simulated.energy_loss
    assert 2.0 <= plan.grasp_time <= 5.0


def test_momentum_is_conserved_across_the_planned_impacts(plan, robot):
    for hit in (plan.predicted, plan.simulated):
        q = np.concatenate([hit.vms_position, hit.satellite_position])
        lin_b, ang_b = robot.system.momentum(q, hit.velocity_before)
        lin_a, ang_a = robot.system.momentum(q, hit.velocity)
        scale = np.linalg.norm(lin_b) + np.linalg.norm(ang_b)
        assert np.linalg.norm(lin_a - lin_b) <= 1e-12 * scale and np.linalg.norm(ang_a - ang_b) <= 1e-12 * scale


def test_the_approach_is_free_floating_the_base_reacting(plan, robot):
    """The VMS starts at rest: its momentum stays zero all the way while the arm moves, and so the
    base turns (the reaction the generalized Jacobian accounts for)."""
    vms = robot.vms
    app = plan.approach
    arm_speed, worst, scale = 0.0, 0.0, 0.0
    for q, v in zip(app.q, app.v):
        lin, ang = vms.momentum(q, v)
        held = v.copy()
        held[vms.base_v] = 0.0  # the momentum the arm's motion would have on a held base
        lin_h, ang_h = vms.momentum(q, held)
        arm_speed = max(arm_speed, float(np.abs(v[vms.base_v.stop:]).max()))
        worst = max(worst, float(np.linalg.norm(lin) + np.linalg.norm(ang)))
        scale = max(scale, float(np.linalg.norm(lin_h) + np.linalg.norm(ang_h)))
    assert worst <= 1e-7 * scale  # zero but for the integration error (tolerances 1e-12)
    assert arm_speed > 0.05
    turned = np.linalg.norm(app.q[-1][vms.base_q][3:6] - app.q[0][vms.base_q][3:6])
    assert turned > 1e-4
    assert np.max(np.abs(app.q[-1][vms.base_q.stop:] - app.arm_end)) <= 1e-8  # the joints did follow the plan


def test_the_planned_scenario_plugs_into_simulate(plan):
    sc = plan.scenario()
    hit = sc.impact(plan.capture)
    assert _rel(hit.impulse, plan.simulated.impulse) <= 1e-12
    traj = sc.simulate(duration=1.0, control=False)
    assert traj.t[-1] == pytest.approx(1.0)


def test_a_soft_capture_matches_the_grasp_frame_velocity(robot):
    soft = robot.plan_capture("impulse", (2.0, 4.0), samples=3, soft=True)
    shipped = np.linalg.norm(soft.shipped.impulse)
    assert np.linalg.norm(soft.predicted.impulse) <= 1e-6 * shipped
    assert np.linalg.norm(soft.simulated.impulse) <= 1e-6 * shipped


def test_the_panda_approach_keeps_its_joint_limits(panda):
    plan = panda.plan_capture("base-rate", (2.0, 5.0), samples=4)
    limits = panda.vms.joint_limits()
    assert np.all(plan.approach.peak_rate <= limits.velocity)
    assert np.all(plan.approach.peak_torque <= limits.effort)
    arm = plan.approach.q[:, panda.vms.base_q.stop:]
    assert np.all(arm >= limits.lower) and np.all(arm <= limits.upper)


def _cli(*args):
    return subprocess.run([sys.executable, "-m", "vmscap", "plan", *map(str, args)], capture_output=True, text=True,
                          timeout=900)


def test_cli_json_keys(tmp_path):
    out = _cli(ROBOT, "--objective", "base-rate", "--window", "2,4", "--samples", "3", "--json", "--out", tmp_path / "o")
    assert out.returncode == 0, out.stderr
    result = json.loads(out.stdout)
    for key in ("objective", "grasp_time", "arm_position", "predicted", "simulated", "shipped", "landscape", "solve_s"):
        assert key in result
    for block in ("predicted", "simulated", "shipped"):
        assert set(result[block]) >= {"impulse", "base_angular_velocity_after", "max_joint_rate_after", "energy_loss"}
    assert result["objective"] == "base-rate"
    assert (tmp_path / "o" / "plan.json").exists() and (tmp_path / "o" / "landscape.png").exists()


@pytest.mark.parametrize("args, code, words", [
    (("--objective", "speed"), 2, "unknown objective"),
    (("--window", "200,210", "--samples", "3"), 3, "nearest miss"),
    (("--noise", "0.005,0.003", "--measure", "0,0.5"), 2, "at least"),
    (("--noise", "0.01,0.01", "--measure", "0,20", "--window", "30,40", "--seed", "1"), 2,
     "beyond the prediction's validity"),
    (("--window", "5,2"), 2, "0 < T0 < T1"),
], ids=["objective", "unreachable", "too few", "validity", "window"])
def test_cli_bad_inputs_are_one_line(args, code, words):
    out = _cli(ROBOT, *args)
    assert out.returncode == code, out.stderr
    assert words in out.stderr and len(out.stderr.strip().splitlines()) == 1


def test_cli_self_motion_without_redundancy():
    out = _cli(SCENARIOS / "ur5_capture.toml", "--self-motion", "--window", "1,2")
    assert out.returncode == 2 and "no redundancy" in out.stderr


@pytest.mark.parametrize("table, key", [('objective = "speed"', "plan.objective"), ("window = [5.0, 2.0]", "plan.window"),
                                        ("soft = 1", "plan.soft"), ("horizon = 3", "plan.horizon")])
def test_a_bad_plan_table_names_its_key(tmp_path, table, key):
    text = ROBOT.read_text().replace("../", f"{ROBOT.parent.parent}/")
    start = text.index("[plan]")
    path = tmp_path / "bad.toml"
    path.write_text(text[:start] + "[plan]\n" + table + "\n")
    with pytest.raises(vmscap.errors.ScenarioError, match=key.replace(".", r"\.")):
        vmscap.Scenario.load(path)


def test_the_plan_table_sets_the_defaults(tmp_path):
    text = ROBOT.read_text().replace("../", f"{ROBOT.parent.parent}/")
    path = tmp_path / "planned.toml"
    path.write_text(text[: text.index("[plan]")] + '[plan]\nobjective = "base-rate"\nwindow = [2.0, 3.0]\nsamples = 2\n')
    plan = vmscap.Scenario.load(path).plan_capture(simulate=False)
    assert plan.objective == "base-rate" and 2.0 <= plan.grasp_time <= 3.0 and plan.simulated is None
    assert len(plan.landscape.times) == 2


def test_plot_and_replay_write_their_files(plan, tmp_path):
    fig = plan.plot(tmp_path / "landscape.png")
    assert len(fig.axes) == 2 and (tmp_path / "landscape.png").stat().st_size > 1000
    pytest.importorskip("meshcat")
    html = plan.replay(tmp_path / "plan.html", duration=1.0).read_text()
    assert "vmscap capture plan" in html and len(html) > 10_000


def test_a_plan_on_estimated_motion_misses_by_no_more_than_its_validity(robot, tmp_path):
    """Poses with noise, 0-20 s at 2 Hz: the plan on the fitted motion, flown against vmscap's true
    satellite, meets the grasp frame within the prediction's validity bound (3 sigma <= 1 cm)."""
    from vmscap.plan import read_poses, simulate_poses
    from vmscap.plan.planner import VALIDITY

    poses = simulate_poses(robot, (0.0, 20.0), rate=2.0, noise=(0.001, 0.0005), seed=3)
    poses.to_csv(tmp_path / "poses.csv")
    meas = read_poses(tmp_path / "poses.csv", robot.kinematics)  # as `--measurements` reads them
    plan = robot.plan_capture("impulse", (21.0, 23.0), samples=2, measurements=meas, noise=(0.001, 0.0005))
    assert plan.estimate is not None and 0.5 < plan.estimate.residual_over_noise < 2.0
    position, rotation = plan.reached
    assert position <= VALIDITY and rotation <= 0.01
    error = _rel(plan.predicted.impulse, plan.simulated.impulse)
    print(f"miss {1e3 * position:.2f} mm, {1e3 * rotation:.2f} mrad; impulse predicted within {100 * error:.2f} %")
    assert error < 0.1
    std = plan.to_dict()["estimate"]["grasp_point_std"]
    assert len(std["times"]) == 2 and 3 * max(std["std"]) <= VALIDITY


DISK = SCENARIOS / "thesis_sim1.toml"  # the thesis's planar VMS and its disk (2R arm: the hinge's branches)


def test_cli_plans_on_the_planar_targets_estimated_motion(tmp_path):
    """`--noise` simulates the disk's poses, `--measurements` reads them back: both plan, the
    estimate reports the plane's twist and no inertia ratios, and the plan written twice agrees."""
    first = _cli(DISK, "--capture", "hinge", "--noise", "0.0005,0.0002", "--measure", "0,3", "--window", "3.5,5",
                 "--samples", "3", "--seed", "1", "--json", "--out", tmp_path / "a")
    assert first.returncode == 0, first.stderr
    est = json.loads(first.stdout)["estimate"]
    assert len(est["twist"]) == 3 and est["inertia_ratios"] is None
    truth = vmscap.Scenario.load(DISK).satellite_twist
    assert np.all(np.abs(np.array(est["twist"]) - truth) <= 4 * np.array(est["twist_std"]))
    again = _cli(DISK, "--capture", "hinge", "--measurements", tmp_path / "a" / "measurements.csv", "--noise",
                 "0.0005,0.0002", "--window", "3.5,5", "--samples", "3", "--json")
    assert again.returncode == 0, again.stderr
    back = json.loads(again.stdout)
    assert np.max(np.abs(np.array(back["estimate"]["twist"]) - est["twist"])) <= 1e-9
    assert back["grasp_time"] == pytest.approx(json.loads(first.stdout)["grasp_time"], abs=1e-6)


def test_cli_planar_bad_measurements_are_one_line(tmp_path):
    few = _cli(DISK, "--capture", "hinge", "--noise", "0.001,0.001", "--measure", "0,0.5", "--window", "1,2")
    assert few.returncode == 2 and "at least" in few.stderr and len(few.stderr.strip().splitlines()) == 1
    rows = ["t,x_O,y_O,theta_O"] + [f"{0.1 * k:.1f},{-1.71 + 0.1 * k + (0.3 if k > 20 else 0.0)},7.59,-0.5"
                                    for k in range(40)]  # a 0.3 m jump: no free body does it
    path = tmp_path / "jump.csv"
    path.write_text("\n".join(rows) + "\n")
    out = _cli(DISK, "--capture", "hinge", "--measurements", path, "--noise", "0.001,0.001", "--window", "4.5,5",
               "--out", tmp_path / "o")
    assert out.returncode == 2, out.stderr
    assert "do not fit a torque-free rigid body" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "o").exists()  # no half-written output
