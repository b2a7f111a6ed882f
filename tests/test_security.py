"""Scenario and URDF files are data: they cannot make vmscap read files elsewhere."""

from __future__ import annotations

import pytest
from conftest import ROOT, SCENARIOS, assert_one_line_error

from vmscap.cli import main

BASE = (SCENARIOS / "thesis_sim1.toml").read_text()


@pytest.mark.parametrize("target", ["/etc/passwd", "../../../../../../etc/passwd", "/proc/self/environ"])
def test_a_file_the_user_names_that_is_no_urdf_is_a_one_line_error(target, tmp_path, capsys):
    """The files a scenario names are the user's (anywhere, absolute or relative to it); what is
    not a URDF is read as data and refused in one line, its text never shown."""
    (tmp_path / "sub").mkdir()
    path = tmp_path / "sub" / "s.toml"
    path.write_text(BASE.replace('"../vms_planar.urdf"', f'"{target}"').replace(
        '"../satellite_disk.urdf"', f'"{ROOT / "models" / "satellite_disk.urdf"}"'))
    code = main(["impact", str(path)])
    out, err = capsys.readouterr()
    assert_one_line_error(code, out, err, [target.rsplit("/", 1)[-1], "URDF"])
    assert "root:" not in err


def test_a_copy_of_a_shipped_scenario_elsewhere_loads(tmp_path):
    """A scenario names its URDFs relative to itself or absolutely, wherever it lives."""
    import vmscap

    path = tmp_path / "mine.toml"
    path.write_text(BASE.replace('"../', f'"{ROOT / "models"}/'))
    assert vmscap.Scenario.load(path).impact().capture == "weld"


@pytest.mark.parametrize("mesh", ["/etc/passwd", "../" * 40 + "etc/passwd", "file:///etc/passwd"])
def test_urdf_meshes_are_confined(mesh, tmp_path, capsys):
    urdf = tmp_path / "arm.urdf"
    urdf.write_text((ROOT / "models" / "vms_planar.urdf").read_text().replace(
        '<geometry><cylinder radius="0.05" length="5.59"/></geometry>', f'<geometry><mesh filename="{mesh}"/></geometry>', 1))
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace('"../vms_planar.urdf"', '"arm.urdf"').replace(
        '"../satellite_disk.urdf"', f'"{ROOT / "models" / "satellite_disk.urdf"}"'))
    code = main(["impact", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), [str(urdf), "mesh", "refused"])  # more: test_urdfcheck.py


def test_scenario_files_are_never_evaluated(tmp_path, capsys):
    marker = tmp_path / "pwned"
    path = tmp_path / "s.toml"
    path.write_text(BASE.replace('"../', f'"{ROOT / "models"}/').replace(
        "mass = 3000.0", f'mass = "__import__(\'os\').system(\'touch {marker}\')"'))
    code = main(["impact", str(path)])
    assert_one_line_error(code, *capsys.readouterr(), ["satellite.mass", "number"])
    assert not marker.exists()


def test_near_singular_configuration_warns_with_the_condition_number(write_scenario, capsys):
    import numpy as np

    path = write_scenario(p0=(4.0, 2.0, np.pi / 2, 0.0, 0.0), v_sat=(0.0, -1.0, 0.01))
    assert main(["impact", str(path), "--json"]) == 0
    err = capsys.readouterr().err
    assert "warning: near-singular configuration" in err and "condition number" in err
