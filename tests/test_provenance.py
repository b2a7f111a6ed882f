"""A trajectory knows where it came from: `simulate --out` writes its sidecar JSON in the same
output set as the CSV and the figures, and `replay` finds the scenario through it."""

from __future__ import annotations

import json
import shutil

import pytest
from conftest import SCENARIOS, assert_one_line_error

import vmscap
from vmscap.cli import main

SPACE = SCENARIOS / "space_robot_capture.toml"
FIGURES = ("coordinates.png", "satellite.png", "energy_momentum.png", "end_effector.png", "torques.png")


@pytest.fixture(scope="module")
def space_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("space") / "run"
    assert main(["simulate", str(SPACE), "--duration", "1", "--out", str(out), "--quiet", "--json"]) == 0
    return out


def test_simulate_writes_the_figures_and_the_sidecar(space_out, capsys):
    from matplotlib.image import imread

    capsys.readouterr()
    for name in FIGURES:
        image = imread(space_out / name)
        assert image.shape[0] < 1300 and image.shape[1] < 1400, name  # not 3192 px of stacked panels
    side = json.loads((space_out / "trajectory.json").read_text())
    header = (space_out / "trajectory.csv").read_text().split("\n", 1)[0].split(",")
    assert side["columns"] == header  # the sidecar describes the very columns
    assert side["scenario"] == str(SPACE.resolve()) and side["capture"] == "weld"
    assert side["vmscap_version"] == vmscap.__version__ and side["kinematics"] == "space"
    assert side["samples"] == len((space_out / "trajectory.csv").read_text().splitlines()) - 1
    assert side["control"]["actuated"] == [f"joint{i}" for i in range(1, 8)]
    assert side["restitution"] == 0.0 and side["t_final"] == pytest.approx(1.0)


def test_replay_finds_its_scenario_through_the_sidecar(space_out, tmp_path, capsys):
    target = tmp_path / "r.html"
    assert main(["replay", str(space_out / "trajectory.csv"), "--out", str(target), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["files"] == [str(target)]
    assert target.stat().st_size > 10_000


def test_a_moved_folder_finds_its_scenario_relative_to_it(tmp_path, capsys):
    """The sidecar also records the scenario relative to the table: a project folder copied
    elsewhere with its scenario (and its URDFs) still replays."""
    project = tmp_path / "project"
    shutil.copytree(SCENARIOS.parent, project / "models")
    out = project / "run"
    scenario = project / "models" / "scenarios" / "space_robot_capture.toml"
    assert main(["simulate", str(scenario), "--duration", "0.5", "--out", str(out), "--quiet"]) == 0
    moved = tmp_path / "elsewhere"
    shutil.move(project, moved)
    capsys.readouterr()
    assert main(["replay", str(moved / "run" / "trajectory.csv"), "--out", str(tmp_path / "m.html")]) == 0


def test_a_table_without_scenario_or_sidecar_says_what_to_pass(space_out, tmp_path, capsys):
    lone = tmp_path / "lone.csv"
    shutil.copy(space_out / "trajectory.csv", lone)
    code = main(["replay", str(lone), "--out", str(tmp_path / "x.html")])
    out, err = capsys.readouterr()
    assert_one_line_error(code, out, err, [str(lone), "lone.json", "thesis_sim1.toml", "pass the scenario",
                                           f"vmscap replay {lone} SCENARIO.toml"])
    assert "missing column" not in err and not (tmp_path / "x.html").exists()
    # named, it replays
    assert main(["replay", str(lone), str(SPACE), "--out", str(tmp_path / "x.html")]) == 0


@pytest.mark.parametrize("content, words", [
    ("{not json", ["lone.json", "not JSON"]),
    ('{"format": "other"}', ["lone.json", "not a vmscap trajectory sidecar"]),
    ('{"format": "vmscap-trajectory", "scenario": "/nowhere/s.toml"}', ["/nowhere/s.toml", "not there", "pass"]),
])
def test_a_bad_sidecar_is_one_line(space_out, tmp_path, capsys, content, words):
    lone = tmp_path / "lone.csv"
    shutil.copy(space_out / "trajectory.csv", lone)
    (tmp_path / "lone.json").write_text(content)
    code = main(["replay", str(lone), "--out", str(tmp_path / "x.html")])
    out, err = capsys.readouterr()
    assert_one_line_error(code, out, err, words)


def test_no_sidecar_without_its_csv(tmp_path, monkeypatch, capsys):
    """A figure that fails after the CSV and the sidecar were staged: neither appears."""
    import vmscap.figures as figures

    def broken(*args, **kwargs):
        raise RuntimeError("no path today")

    monkeypatch.setattr(figures, "plot_end_effector_path", broken)
    code = main(["simulate", "--duration", "0.5", "--out", str(tmp_path / "out")])
    assert code == 1 and "no path today" in capsys.readouterr().err
    assert not (tmp_path / "out").exists()


def test_the_default_scenario_note_is_on_stderr(capsys):
    """stdout is the result (a user may pipe it); the note about the default goes to stderr."""
    assert main(["impact"]) == 0
    out, err = capsys.readouterr()
    assert "scenario: the thesis's Simulation 1" in err and "scenario:" not in out
    assert "kinetic energy" in out


# --- Parquet beside CSV -----------------------------------------------------------------------------


def test_parquet_trajectory_reads_back_bit_for_bit(tmp_path):
    import numpy as np

    from vmscap.trajectory import read_csv

    sc = vmscap.Scenario.load(SPACE)
    traj = sc.simulate(duration=0.5, output_step=0.05)
    traj.to_parquet(tmp_path / "t.parquet")
    traj.to_csv(tmp_path / "t.csv")
    names, table = traj.columns()
    from vmscap.tables import read_array

    header, values = read_array(tmp_path / "t.parquet")
    assert header == names and np.array_equal(values, table)  # float64 both ways: bit for bit
    back, again = read_csv(tmp_path / "t.parquet", sc), read_csv(tmp_path / "t.csv", sc)
    for name in ("t", "vms_position", "vms_twist", "satellite_position", "satellite_twist", "angular_momentum"):
        assert np.array_equal(getattr(back, name), getattr(again, name)), name


def test_simulate_format_parquet_and_replay_it(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["simulate", str(SPACE), "--duration", "0.5", "--format", "parquet", "--out", str(out), "--quiet",
                 "--json"]) == 0
    files = json.loads(capsys.readouterr().out)["files"]
    assert str(out / "trajectory.parquet") in files and not (out / "trajectory.csv").exists()
    side = json.loads((out / "trajectory.json").read_text())
    from vmscap.tables import read

    assert side["columns"] == list(read(out / "trajectory.parquet"))
    assert main(["replay", str(out / "trajectory.parquet"), "--out", str(tmp_path / "p.html")]) == 0


def test_a_long_run_writes_parquet_beside_its_csv(tmp_path, monkeypatch, capsys):
    """Past `tables.PARQUET_ROWS` samples (here lowered, not to run 1e5 samples) both appear."""
    import numpy as np

    from vmscap import tables

    monkeypatch.setattr(tables, "PARQUET_ROWS", 50)
    out = tmp_path / "run"
    assert main(["simulate", "--duration", "1", "--out", str(out), "--quiet"]) == 0  # 101 samples
    csv_rows = np.loadtxt(out / "trajectory.csv", delimiter=",", skiprows=1)
    assert np.array_equal(tables.read_array(out / "trajectory.parquet")[1], csv_rows)
    monkeypatch.setattr(tables, "PARQUET_ROWS", 1000)
    assert main(["simulate", "--duration", "1", "--out", str(tmp_path / "short"), "--quiet"]) == 0
    assert not (tmp_path / "short" / "trajectory.parquet").exists()


def test_a_bad_parquet_file_is_one_line(tmp_path, capsys):
    bad = tmp_path / "t.parquet"
    bad.write_bytes(b"PAR1 not really")
    code = main(["replay", str(bad), str(SCENARIOS / "thesis_sim1.toml"), "--out", str(tmp_path / "x.html")])
    out, err = capsys.readouterr()
    assert_one_line_error(code, out, err, [str(bad), "not a readable Parquet file"])
