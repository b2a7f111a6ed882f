"""Allowed roots as the README documents them: a mesh in the scenario's folder is accepted (the
URDF elsewhere), an empty folder name is refused wherever it is given, and VMSCAP_ALLOW_PATH's
entries are checked as --allow-path's are."""

from __future__ import annotations

import json

import pytest
from conftest import ROOT, SCENARIOS, assert_one_line_error

from vmscap.cli import main

MODELS = ROOT / "models"
VMS = (MODELS / "vms_planar.urdf").read_text()
BASE = (SCENARIOS / "thesis_sim1.toml").read_text()
CYLINDER = '<geometry><cylinder radius="0.05" length="5.59"/></geometry>'
OBJ = "v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n"


@pytest.fixture
def layout(tmp_path):
    """case/s.toml names robots/arm.urdf, whose mesh is case/m.obj: in the scenario's folder, not
    the URDF's; outside/secret.obj is in neither."""
    case, robots, outside = (tmp_path / n for n in ("case", "robots", "outside"))
    for folder in (case, robots, outside):
        folder.mkdir()
    (case / "m.obj").write_text(OBJ)
    (outside / "secret.obj").write_text(OBJ)
    (robots / "arm.urdf").write_text(VMS.replace(CYLINDER, f'<geometry><mesh filename="{case / "m.obj"}"/></geometry>', 1))
    (robots / "leak.urdf").write_text(
        VMS.replace(CYLINDER, f'<geometry><mesh filename="{outside / "secret.obj"}"/></geometry>', 1))
    for name, urdf in (("s.toml", "arm.urdf"), ("leak.toml", "leak.urdf")):
        (case / name).write_text(BASE.replace('"../vms_planar.urdf"', f'"{robots / urdf}"').replace(
            '"../satellite_disk.urdf"', f'"{MODELS / "satellite_disk.urdf"}"'))
    return case, outside


def test_a_mesh_in_the_scenario_s_folder_is_accepted(layout, capsys, monkeypatch):
    """The physics is the scenario's own (a visual mesh changes no mass): momentum through the
    capture is what the same scenario without the mesh gives."""
    case, _ = layout
    monkeypatch.delenv("VMSCAP_ALLOW_PATH", raising=False)
    assert main(["impact", str(case / "s.toml"), "--json"]) == 0
    with_mesh = json.loads(capsys.readouterr().out)
    assert main(["impact", str(SCENARIOS / "thesis_sim1.toml"), "--json"]) == 0
    plain = json.loads(capsys.readouterr().out)
    for when in ("before", "after"):
        assert with_mesh["linear_momentum"][when] == pytest.approx(plain["linear_momentum"][when], rel=1e-12, abs=1e-9)
    assert with_mesh["linear_momentum"]["after"] == pytest.approx(with_mesh["linear_momentum"]["before"], abs=1e-9)
    code = main(["impact", str(case / "leak.toml")])
    assert_one_line_error(code, *capsys.readouterr(), ["secret.obj", "outside the URDF's and the scenario's folders"])


@pytest.mark.parametrize("value, words", [
    ("", ["VMSCAP_ALLOW_PATH ''", "empty folder name"]),  # set but empty: nothing allowed, no error
    ("{outside}:", ["VMSCAP_ALLOW_PATH ''", "empty folder name"]),
    ("{outside}::{outside}", ["VMSCAP_ALLOW_PATH ''", "empty folder name"]),
    ("{outside}/secret.obj", ["VMSCAP_ALLOW_PATH", "secret.obj", "not a folder"]),
    ("/no/such/folder", ["VMSCAP_ALLOW_PATH /no/such/folder", "not a folder"]),
])
def test_the_environment_s_roots_are_checked_as_the_option_s(layout, capsys, monkeypatch, value, words):
    case, outside = layout
    monkeypatch.setenv("VMSCAP_ALLOW_PATH", value.format(outside=outside))
    code = main(["impact", str(case / "leak.toml")])
    if value == "":
        assert_one_line_error(code, *capsys.readouterr(), ["secret.obj", "refused"])  # an empty variable allows nothing
        return
    assert_one_line_error(code, *capsys.readouterr(), words)


def test_an_empty_allow_path_is_refused_and_a_real_one_admits(layout, capsys, monkeypatch):
    case, outside = layout
    monkeypatch.delenv("VMSCAP_ALLOW_PATH", raising=False)
    code = main(["impact", str(case / "leak.toml"), "--allow-path", ""])
    assert_one_line_error(code, *capsys.readouterr(), ["--allow-path ''", "empty folder name"])
    assert main(["impact", str(case / "leak.toml"), "--allow-path", str(outside)]) == 0
    capsys.readouterr()
    monkeypatch.setenv("VMSCAP_ALLOW_PATH", f"{case}:{outside}")
    assert main(["impact", str(case / "leak.toml")]) == 0
