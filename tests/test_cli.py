"""The command line as a user runs it: JSON keys, files, and one-line errors with exit code 2."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest
from conftest import ROOT, SCENARIOS, assert_one_line_error

from vmscap.cli import main


def run(capsys, *argv):
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_impact_json_keys_and_thesis_numbers(capsys):
    code, out, err = run(capsys, "impact", str(SCENARIOS / "thesis_sim1.toml"), "--capture", "pinv", "--json")
    assert code == 0 and err == ""
    data = json.loads(out)
    for key in ("capture", "vms_velocity", "satellite_velocity", "kinetic_energy", "linear_momentum", "angular_momentum"):
        assert key in data
    for key in ("kinetic_energy", "linear_momentum", "angular_momentum"):
        assert set(data[key]) >= {"before", "after"}
    assert data["capture"] == "pinv"
    assert len(data["vms_velocity"]) == 5 and len(data["satellite_velocity"]) == 3
    assert data["vms_velocity"][3] == pytest.approx(-0.157864, abs=5e-7)


def test_default_scenario_is_simulation_1(capsys):
    code, out, _ = run(capsys, "impact", "--json", "--capture", "pinv")
    assert code == 0 and json.loads(out)["vms_velocity"][4] == pytest.approx(0.157862, abs=5e-7)


def test_simulate_json_and_out_dir(capsys, tmp_path):
    out_dir = tmp_path / "run"
    code, out, err = run(capsys, "simulate", "--duration", "2", "--out", str(out_dir), "--json")
    assert code == 0, err
    data = json.loads(out)
    assert data["t_final"] == pytest.approx(2.0)
    assert len(data["final_vms_position"]) == 5 and len(data["final_vms_velocity"]) == 5
    assert data["impact"]["capture"] == "weld"
    assert (out_dir / "trajectory.csv").is_file() and (out_dir / "coordinates.png").stat().st_size > 1000
    table = np.loadtxt(out_dir / "trajectory.csv", delimiter=",", skiprows=1)
    assert table[-1, 1:6] == pytest.approx(data["final_vms_position"])
    # a second run does not overwrite the result unless told to
    code, _, err = run(capsys, "simulate", "--duration", "2", "--out", str(out_dir))
    assert code == 2 and "--force" in err and len(err.strip().splitlines()) == 1
    code, _, _ = run(capsys, "simulate", "--duration", "1", "--out", str(out_dir), "--force")
    assert code == 0


def test_human_output(capsys):
    code, out, _ = run(capsys, "impact")
    assert code == 0 and "kinetic energy" in out and "angular momentum" in out


def test_console_script_runs_in_a_subprocess():
    proc = subprocess.run([sys.executable, "-m", "vmscap", "impact", "--json"], capture_output=True, text=True,
                          cwd=ROOT / "tests", timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["capture"] == "weld"


# --- bad input: one line naming file, key and value; exit code 2 -------------------------------

BASE = (SCENARIOS / "thesis_sim1.toml").read_text()
URDF_DIR = ROOT / "models"


def _variant(text: str) -> str:
    return text.replace('"../vms_planar.urdf"', f'"{URDF_DIR / "vms_planar.urdf"}"').replace(
        '"../satellite_disk.urdf"', f'"{URDF_DIR / "satellite_disk.urdf"}"')


BAD_FILES = {
    # name: (transformation of the scenario text, words the message must contain)
    "negative mass": (lambda s: s.replace("mass = 3000.0", "mass = -5.0"), ["satellite.mass", "-5.0", "> 0"]),
    "zero mass": (lambda s: s.replace("mass = 3000.0", "mass = 0"), ["satellite.mass", "> 0"]),
    "nan mass": (lambda s: s.replace("mass = 3000.0", "mass = nan"), ["satellite.mass", "nan", "finite"]),
    "string mass": (lambda s: s.replace("mass = 3000.0", 'mass = "heavy"'), ["satellite.mass", "heavy", "number"]),
    "boolean radius": (lambda s: s.replace("radius = 0.12", "radius = true"), ["satellite.radius", "True", "number"]),
    "zero radius": (lambda s: s.replace("radius = 0.12", "radius = 0.0"), ["satellite.radius", "> 0"]),
    "inf angle": (lambda s: s.replace("contact_angle = 0.5", "contact_angle = inf"), ["satellite.contact_angle", "finite"]),
    "restitution > 1": (lambda s: s.replace("restitution = 0.0", "restitution = 1.5"), ["simulation.restitution", "1.5", "[0, 1]"]),
    "restitution < 0": (lambda s: s.replace("restitution = 0.0", "restitution = -0.1"), ["simulation.restitution", "[0, 1]"]),
    "unknown capture": (lambda s: s.replace('capture = "weld"', 'capture = "glue"'), ["simulation.capture", "glue", "pinv"]),
    "pinv with restitution": (lambda s: s.replace('capture = "weld"', 'capture = "pinv"').replace("restitution = 0.0", "restitution = 0.5"),
                              ["simulation.restitution", "plastic"]),
    "negative duration": (lambda s: s.replace("duration = 10.0", "duration = -1.0"), ["simulation.duration", "> 0"]),
    "unknown key": (lambda s: s.replace("mass = 3000.0", "mass = 3000.0\ncolour = 1"), ["satellite.colour", "unknown key"]),
    "unknown section": (lambda s: s + "\n[gravity]\ng = 9.81\n", ["gravity", "unknown section"]),
    "short position": (lambda s: s.replace("vms_position = [4.0, 2.0, ", "vms_position = ["), ["initial.vms_position", "expected 5"]),
    "long satellite velocity": (lambda s: s.replace("[1.0, 0.0, 0.01]", "[1.0, 0.0, 0.01, 2.0]"),
                                ["initial.satellite_velocity", "expected 3"]),
    "vector of strings": (lambda s: s.replace("[1.0, 0.0, 0.01]", '[1.0, "a", 0.01]'), ["initial.satellite_velocity[1]", "number"]),
    "scalar for vector": (lambda s: s.replace("[1.0, 0.0, 0.01]", "1.0"), ["initial.satellite_velocity", "list"]),
    "missing key": (lambda s: s.replace("satellite_velocity", "#satellite_velocity"), ["initial.satellite_velocity", "missing"]),
    "missing urdf": (lambda s: s.replace("vms_planar.urdf", "nowhere.urdf"), ["vms.urdf", "nowhere.urdf", "no such file"]),
    "missing frame": (lambda s: s.replace('ee_frame = "ee"', 'ee_frame = "gripper"'), ["vms.ee_frame", "gripper", "no such frame"]),
    "invalid toml": (lambda s: s.replace("[vms]", "[vms"), ["invalid TOML"]),
    "section not a table": (lambda s: "simulation = 3\n" + s.replace("[simulation]", "[other]"), ["simulation", "table"]),
    "satellite not touching": (lambda s: s.replace("satellite_velocity = [1.0, 0.0, 0.01]",
                                                   "satellite_velocity = [1.0, 0.0, 0.01]\nsatellite_position = [0.0, 0.0, 0.0]"),
                               ["initial.satellite_position", "end-effector"]),
}


@pytest.mark.parametrize("name", sorted(BAD_FILES))
def test_bad_scenario_gives_one_line_and_exit_2(name, tmp_path, capsys):
    change, words = BAD_FILES[name]
    path = tmp_path / "bad.toml"
    path.write_text(change(_variant(BASE)))
    for command in ("impact", "simulate"):
        code, out, err = run(capsys, command, str(path), "--json")
        assert_one_line_error(code, out, err, [str(path), *words])


BAD_OPTIONS = {
    "missing file": (["impact", "nowhere.toml"], ["nowhere.toml", "no such file"]),
    "directory": (["impact", str(ROOT)], ["directory"]),
    "restitution option": (["impact", "--restitution", "2"], ["--restitution", "2.0", "[0, 1]"]),
    "capture option": (["impact", "--capture", "glue"], ["--capture", "glue"]),
    "duration option": (["simulate", "--duration", "0"], ["--duration", "> 0"]),
    "duration not a number": (["simulate", "--duration", "ten"], ["--duration", "ten"]),
    "unknown option": (["impact", "--colour", "red"], ["--colour"]),
}


def test_vmscap_alone_prints_its_usage(capsys):
    assert main([]) == 0
    out = capsys.readouterr().out
    assert "usage: vmscap" in out and all(c in out for c in ("impact", "simulate", "identify", "sweep", "replay"))


@pytest.mark.parametrize("name", sorted(BAD_OPTIONS))
def test_bad_options_give_one_line_and_exit_2(name, capsys):
    argv, words = BAD_OPTIONS[name]
    assert_one_line_error(*run(capsys, *argv), words)


def test_bad_input_from_the_real_command_has_no_traceback(tmp_path):
    path = tmp_path / "bad.toml"
    path.write_text(_variant(BASE).replace("mass = 3000.0", "mass = -1.0"))
    proc = subprocess.run([sys.executable, "-m", "vmscap", "simulate", str(path), "--out", str(tmp_path / "o")],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert not (tmp_path / "o").exists()  # nothing half-written


BAD_URDFS = {
    "not xml": ("this is not a URDF", ["not well-formed XML"]),
    "unclosed tag": ("<robot><link", ["not well-formed XML"]),
    "broken tree": ('<robot name="x"><link name="a"/><joint name="j" type="revolute"><parent link="zz"/>'
                    '<child link="a"/></joint></robot>', ["cannot load the VMS URDF"]),
    "planar joint in the tree": ((URDF_DIR / "vms_planar.urdf").read_text().replace('type="revolute"', 'type="planar"'),
                                 ["is a planar joint", "revolute, continuous, prismatic"]),
}


@pytest.mark.parametrize("name", sorted(BAD_URDFS))
def test_bad_urdf_gives_one_line_and_exit_2(name, tmp_path, capfd):
    text, words = BAD_URDFS[name]
    urdf = tmp_path / "arm.urdf"
    urdf.write_text(text)
    path = tmp_path / "bad.toml"
    path.write_text(_variant(BASE).replace(str(URDF_DIR / "vms_planar.urdf"), str(urdf)))
    code = main(["impact", str(path)])
    out, err = capfd.readouterr()  # capfd: the native parser's own stderr must stay silent too
    assert_one_line_error(code, out, err, [str(urdf), *words])


def test_satellite_urdf_of_the_wrong_shape(tmp_path, capsys):
    path = tmp_path / "bad.toml"
    path.write_text(_variant(BASE).replace(str(URDF_DIR / "satellite_disk.urdf"), str(URDF_DIR / "vms_planar.urdf")))
    code, _, err = run(capsys, "impact", str(path))
    assert code == 2 and "3 joints" in err and len(err.strip().splitlines()) == 1


def test_an_integration_is_bounded_in_wall_time(monkeypatch, capsys, tmp_path):
    """Whatever the duration, an integration stops after MAX_WALL_S of wall time, in one line that
    says where it got to (here a 2 s bound on 1e5 s of free motion)."""
    import vmscap.simulate as simulate

    monkeypatch.setattr(simulate, "MAX_WALL_S", 2.0)
    code = main(["simulate", "--no-control", "--duration", "1e5", "--quiet"])
    assert_one_line_error(code, *capsys.readouterr(), ["--duration = 100000.0", "1e+07 samples", "at most 1000000"])
    path = tmp_path / "long.toml"
    path.write_text((SCENARIOS / "thesis_sim1.toml").read_text().replace('"../', f'"{ROOT / "models"}/').replace(
        "duration = 10.0", "duration = 1e5\noutput_step = 1.0"))
    code = main(["simulate", str(path), "--quiet"])
    assert_one_line_error(code, *capsys.readouterr(), ["integration stopped at t =", "of 100000 s", "wall time"])
