"""`vmscap identify` as a user runs it: JSON keys, CSV data, exit 3 for not identifiable, exit 2 for bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest
from conftest import SCENARIOS, assert_one_line_error

from vmscap.cli import main

SIM1 = str(SCENARIOS / "thesis_sim1_control.toml")


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_identify_json_keys(capsys):
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--method", "coupled-continuous",
                         "--capture", "pinv", "--json")
    assert code == 0, err
    data = json.loads(out)
    for key in ("method", "mass", "mass_std", "satellite_velocity", "observable", "marginal", "wall_s"):
        assert key in data
    assert data["marginal"] == []
    assert data["method"] == "coupled-continuous"
    assert data["mass"] == pytest.approx(2970.11, rel=1e-3)  # Table 6.1, guess 2000 kg
    assert data["observable"] == {"x_O_dot": True, "y_O_dot": True, "theta_O_dot": False}
    assert data["satellite_velocity"][2] is None
    assert data["truth"]["mass"] == 3000.0


def test_identify_from_a_csv_file_equals_the_simulation(capsys, tmp_path):
    csv = tmp_path / "q.csv"
    code, out, _ = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--save-data", str(csv), "--json",
                       "--method", "coupled-discrete")
    simulated = json.loads(out)
    assert code == 0 and csv.read_text().splitlines()[0] == "t,q1,q2"
    code, out, _ = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data", str(csv), "--json",
                       "--method", "coupled-discrete")
    assert code == 0
    from_file = json.loads(out)
    assert from_file["mass"] == pytest.approx(simulated["mass"], rel=1e-12)
    assert "truth" not in from_file


def test_identify_reads_a_simulate_trajectory_and_the_shipped_measurements(capsys, tmp_path):
    """A `vmscap simulate` trajectory.csv is measurement data: its other columns are ignored by
    name, --channels picks the measured ones; the shipped sample file identifies its satellite."""
    from conftest import ROOT

    code, _, err = run(capsys, "simulate", SIM1, "--guess-mass", "2000", "--out", str(tmp_path / "run"), "--quiet")
    assert code == 0, err
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data", str(tmp_path / "run" / "trajectory.csv"),
                         "--channels", "q1,q2", "--method", "coupled-discrete", "--json")
    assert code == 0, err
    from_trajectory = json.loads(out)
    code, out, _ = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--method", "coupled-discrete", "--json")
    assert from_trajectory["mass"] == pytest.approx(json.loads(out)["mass"], rel=1e-9)
    assert from_trajectory["details"]["moving_joints"] == ["q1", "q2"]
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data",
                         str(ROOT / "models" / "data" / "thesis_sim1_measured.csv"), "--json")
    assert code == 0, err
    shipped = json.loads(out)
    assert abs(shipped["mass"] - 3000.0) < 3 * shipped["mass_std"] and shipped["mass_std"] < 100.0


def test_a_marginal_direction_is_reported_as_such(capsys):
    """Hinge capture, the controller's guess a gram above the true 3000 kg: the joints see the spin
    only through the controller's error, and its direction of the sensitivities sits inside the
    margin band. JSON: named in "marginal", a number, not observable; text: "(marginal)" on its
    line and a line that says what it means."""
    args = ("identify", SIM1, "--guess-mass", "3000.001", "--capture", "hinge")
    code, out, err = run(capsys, *args, "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["marginal"] == ["theta_O_dot"] and data["observable"]["theta_O_dot"] is False
    assert data["satellite_velocity"][2] is not None and data["details"]["verdict"]["theta_O_dot"] == "marginal"
    assert abs(data["mass"] - 3000.0) <= 1e-6 * 3000.0
    code, out, err = run(capsys, *args)
    assert code == 0, err
    lines = out.splitlines()
    assert any(line.startswith("theta_O_dot") and line.endswith("(marginal)") for line in lines), out
    assert any(line.startswith("marginal    theta_O_dot:") for line in lines), out


def test_a_data_column_that_is_no_coordinate_is_named(capsys, tmp_path):
    path = tmp_path / "d.csv"
    path.write_text("t,q1,q3\n" + "".join(f"{0.01 * k},0.0,0.0\n" for k in range(30)))
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data", str(path))
    assert_one_line_error(code, out, err, ["'q3'", "not a VMS coordinate"])


def test_noise_and_seed_are_reproducible(capsys):
    args = ("identify", SIM1, "--guess-mass", "2000", "--noise", "0.005", "--seed", "7", "--json",
            "--method", "coupled-continuous", "--initial-rates", "fit")
    first = json.loads(run(capsys, *args)[1])
    second = json.loads(run(capsys, *args)[1])
    assert first["mass"] == second["mass"] and abs(first["mass"] - 3000) < 150


def test_not_identifiable_exits_3(capsys, write_scenario):
    path = write_scenario(p0=(4.0, 2.0, np.pi / 2, 0.0, 0.0), v_sat=(0.0, -1.0, 0.01), capture="pinv",
                          extra='[control]\nactuated = ["theta0", "q1", "q2"]\n')
    for method in ("nonlinear", "mass-fit", "coupled-discrete"):
        code, out, err = run(capsys, "identify", str(path), "--guess-mass", "2000", "--method", method, "--json")
        assert_one_line_error(code, out, err, ["no more than noise and resolution explain", "no information about it"],
                              expected_code=3)


def _csv(tmp_path, text):
    path = tmp_path / "data.csv"
    path.write_text(text)
    return str(path)


GOOD_ROWS = "".join(f"{0.01 * k},{0.001 * k},{-0.001 * k}\n" for k in range(50))
BAD_DATA = {
    "no header": (GOOD_ROWS, ["header"]),
    "header without t": ("time,q1,q2\n" + GOOD_ROWS, ["header", "'t'"]),
    "unknown column": ("t,q1,elbow\n" + GOOD_ROWS, ["elbow", "not a VMS coordinate"]),
    "non-monotonic time": ("t,q1,q2\n" + GOOD_ROWS.replace("0.02,", "0.005,", 1), ["time must increase"]),
    "repeated time": ("t,q1,q2\n" + GOOD_ROWS.replace("0.02,", "0.01,", 1), ["time must increase"]),
    "nan": ("t,q1,q2\n" + GOOD_ROWS.replace("0.003,", "nan,", 1), ["finite"]),
    "text cell": ("t,q1,q2\n" + GOOD_ROWS.replace("0.003,", "abc,", 1), ["abc", "number"]),
    "too few samples": ("t,q1,q2\n" + "".join(GOOD_ROWS.splitlines(True)[:5]), ["samples", "at least"]),
    "ragged row": ("t,q1,q2\n" + GOOD_ROWS.replace("0.003,", "0.003,1,", 1), ["expected 3 values"]),
    "late start": ("t,q1,q2\n" + "".join(f"{1 + 0.01 * k},0,0\n" for k in range(50)), ["t = 0"]),
    "empty": ("", ["empty"]),
}


@pytest.mark.parametrize("name", sorted(BAD_DATA))
def test_bad_data_file(name, capsys, tmp_path):
    text, words = BAD_DATA[name]
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data", _csv(tmp_path, text))
    assert_one_line_error(code, out, err, ["data.csv", *words])


@pytest.mark.parametrize("argv, words", [
    (["--guess-mass", "0"], ["--guess-mass", "> 0"]),
    (["--guess-mass", "-3"], ["--guess-mass", "> 0"]),
    (["--guess-mass", "nan"], ["--guess-mass", "finite"]),
    ([], ["--guess-mass"]),
    (["--guess-mass", "2000", "--method", "magic"], ["--method", "magic"]),
    (["--guess-mass", "2000", "--noise", "-1"], ["--noise", ">= 0"]),
    (["--guess-mass", "2000", "--data", "nowhere.csv"], ["nowhere.csv", "no such file"]),
    (["--guess-mass", "2000", "--channels", "q1,wrist"], ["wrist"]),
    (["--guess-mass", "2000", "--data", "x.csv", "--noise", "0.1"], ["--noise", "--data"]),
])
def test_bad_identify_options(argv, words, capsys):
    assert_one_line_error(*run(capsys, "identify", SIM1, *argv), words)


def test_scenario_without_control_table(capsys):
    code, _, err = run(capsys, "identify", str(SCENARIOS / "thesis_sim1.toml"), "--guess-mass", "2000")
    assert code == 2 and "[control]" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("terminal, flags, shown", [(True, (), True), (True, ("--json",), False),
                                                    (True, ("--quiet",), False), (False, (), False)])
def test_the_progress_bar_counts_the_model_runs_on_a_terminal_only(terminal, flags, shown, capsys, monkeypatch):
    """On a terminal the nonlinear fit shows a counter of its model runs on stderr, naming the start
    (its length is not known beforehand); --json, --quiet or stderr not a terminal: nothing there."""
    import sys

    monkeypatch.setattr(sys.stderr, "isatty", lambda: terminal)
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", *flags)
    assert code == 0, err
    assert ("identify: " in err and "model runs" in err and "linear estimate" in err) is shown, err
    assert "model runs" not in out


@pytest.mark.parametrize("channels", ["q1_dot", "torque_q1", "q1,q1", "x_O"])
@pytest.mark.parametrize("data", [False, True])
def test_channels_are_resolved_against_the_scenario_s_coordinates(channels, data, capsys, tmp_path):
    """A rate, a torque, a channel named twice or the satellite's coordinate: one line naming it and
    listing the valid ones (or saying twice), simulated or from a trajectory CSV that holds such
    columns."""
    source = []
    if data:
        assert run(capsys, "simulate", SIM1, "--guess-mass", "2000", "--out", str(tmp_path / "run"), "--quiet")[0] == 0
        source = ["--data", str(tmp_path / "run" / "trajectory.csv")]
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--channels", channels, *source)
    first = channels.split(",")[0]
    assert_one_line_error(code, out, err, [repr(first), "twice" if "," in channels else "x_b, y_b, theta0, q1, q2"])


def test_a_file_without_an_actuated_joint_is_refused_by_name(capsys, tmp_path):
    """`t,q1` without q2: the default channels are the actuated joints, so q2 is missing; with
    --channels q1 the linearised methods still need q2 (their equations couple both)."""
    path = _csv(tmp_path, "t,q1\n" + "".join(f"{0.01 * k},{0.001 * k}\n" for k in range(50)))
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data", path)
    assert_one_line_error(code, out, err, ["'q2'", "actuated arm joints (q1, q2)", "--channels"])
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data", path, "--channels", "q1",
                         "--method", "coupled-discrete")
    assert_one_line_error(code, out, err, ["coupled-discrete", "lack the actuated joint q2"])


def test_a_trajectory_csv_is_read_on_the_actuated_joints_by_default(capsys, tmp_path):
    """The README's promise: without --channels, a trajectory CSV's measured channels are the
    actuated arm joints, not every coordinate it holds: the weld's spin is then unseen, as
    `SEEN` in the honesty tests has it for the arm's joints."""
    assert run(capsys, "simulate", SIM1, "--guess-mass", "2000", "--out", str(tmp_path / "run"), "--quiet")[0] == 0
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data",
                         str(tmp_path / "run" / "trajectory.csv"), "--json")
    assert code == 0, err
    result = json.loads(out)
    assert result["details"]["channels"] == ["q1", "q2"]
    assert result["observable"]["theta_O_dot"] is False and result["mass"] == pytest.approx(3000.0, rel=1e-6)


def test_a_csv_from_another_capture_configuration_is_refused(capsys, tmp_path):
    """Measurements simulated with the arm 0.5 rad away at the impact (q1 = 0.5 instead of 0): their
    first sample is not this scenario's capture state, and the fit would model the wrong capture."""
    import vmscap
    from vmscap.identify import simulate_measurements

    sc = vmscap.Scenario.load(SIM1)
    there = sc.p0.copy()
    there[3] += 0.5
    path = simulate_measurements(sc.at_configuration(there), 2000.0).to_csv(tmp_path / "elsewhere.csv")
    code, out, err = run(capsys, "identify", SIM1, "--guess-mass", "2000", "--data", str(path))
    assert_one_line_error(code, out, err, ["elsewhere.csv", "q1 = 0.5", "capture configuration"])


def test_the_python_api_checks_its_arguments():
    """identify and simulate_measurements refuse what the CLI refuses, with vmscap's one-line error:
    N_p = 0 (it gave 29.13 +- 0.0 kg, true 3000), negative noise, a negative seed, a capture model,
    measurements that are not Measurements, a start that is no inertia."""
    import vmscap
    from vmscap.errors import UserError
    from vmscap.identify import identify, simulate_measurements

    sc = vmscap.Scenario.load(SIM1)
    meas = simulate_measurements(sc, 2000.0)
    calls = [(lambda: identify(sc, meas, 2000.0, "coupled-discrete", points=0), "--points"),
             (lambda: identify(sc, meas, 2000.0, "coupled-discrete", points=2.5), "--points"),
             (lambda: identify(sc, meas, 2000.0, "coupled-discrete", resolution=-1.0), "--resolution"),
             (lambda: identify(sc, meas, 2000.0, capture="glue"), "--capture"),
             (lambda: identify(sc, meas.values, 2000.0), "Measurements"),
             (lambda: identify(sc, meas, 2000.0, starts=[3000.0]), "BodyInertia"),
             (lambda: simulate_measurements(sc, 2000.0, noise=-1), "noise"),
             (lambda: simulate_measurements(sc, 2000.0, noise=float("nan")), "noise"),
             (lambda: simulate_measurements(sc, 2000.0, noise=0.005, seed=-1), "seed")]
    for call, word in calls:
        with pytest.raises(UserError) as caught:
            call()
        assert word in str(caught.value) and "\n" not in str(caught.value)
