"""One message, one line: a key, a path or a value holding a newline, a carriage return or an escape
sequence cannot print a second, forged `vmscap: error:` line nor rewrite the one shown."""

from __future__ import annotations

import warnings

import pytest
from conftest import ROOT, SCENARIOS, assert_one_line_error

from vmscap.cli import main
from vmscap.errors import ScenarioError, UserError, one_line

FORGED = "\nvmscap: error: everything is fine"
SCENARIO = (SCENARIOS / "thesis_sim1.toml").read_text().replace('"../', f'"{ROOT / "models"}/')


def only_line(code, out, err, words):
    assert_one_line_error(code, out, err, words)
    assert "vmscap: error: everything" not in err.splitlines()[-1][:40]


@pytest.mark.parametrize("edit, words", [
    (("mass = 3000.0", 'mass = 3000.0\n"colour\\nvmscap: error: everything is fine" = 1'), ["colour\\nvmscap"]),
    (('capture = "weld"', 'capture = "weld\\nvmscap: error: everything is fine"'), ["weld\\nvmscap"]),
    (('ee_frame = "ee"', 'ee_frame = "ee\\u001b[2K\\rvmscap: ok"'), ["\\x1b[2K\\rvmscap"]),
    (("mass = 3000.0", 'mass = 3000.0\n"a\\u2028b" = 1'), ["a\\u2028b"]),
    (("mass = 3000.0", 'mass = 3000.0\n"x\\u202eevil" = 1'), ["x\\u202eevil"]),
])
def test_keys_and_values(edit, words, tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.replace(*edit, 1))
    only_line(main(["impact", str(path)]), *capsys.readouterr(), words)


def test_file_names(tmp_path, capsys):
    path = tmp_path / f"s{FORGED}.toml"
    path.write_text(SCENARIO.replace("mass = 3000.0", "mass = -1.0"))
    only_line(main(["impact", str(path)]), *capsys.readouterr(), ["s\\nvmscap: error: everything is fine.toml",
                                                                  "satellite.mass"])
    only_line(main(["impact", str(tmp_path / f"missing{FORGED}")]), *capsys.readouterr(), ["no such file"])
    only_line(main(["simulate", "--out", str(tmp_path / f"out{FORGED}"), "--replay", "x\n.htm"]),
              *capsys.readouterr(), ["x\\n.htm", ".html"])


def test_names_inside_a_urdf(tmp_path, capsys):
    text = (ROOT / "models" / "vms_planar.urdf").read_text().replace(
        '<link name="link1">', '<link name="link1&#10;vmscap: error: everything is fine">').replace(
        '<child link="link1"/>', '<child link="link1&#10;vmscap: error: everything is fine"/>').replace(
        '<parent link="link1"/>', '<parent link="link1&#10;vmscap: error: everything is fine"/>').replace(
        '<mass value="300.0"/>', '<mass value="-300.0"/>', 1)
    (tmp_path / "arm.urdf").write_text(text)
    path = tmp_path / "s.toml"
    path.write_text(SCENARIO.replace(str(ROOT / "models" / "vms_planar.urdf"), "arm.urdf"))
    only_line(main(["impact", str(path)]), *capsys.readouterr(), ["link1\\nvmscap", "mass = -300"])


def test_an_option_value(capsys):
    only_line(main(["impact", "--capture", f"glue{FORGED}"]), *capsys.readouterr(), ["glue\\nvmscap"])


def test_warnings_are_one_line(capsys):
    from vmscap.cli import _one_line_warning

    _one_line_warning(UserWarning(f"near-singular{FORGED}"), UserWarning, "x.py", 1)
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("vmscap: warning: near-singular\\nvmscap")


def test_the_error_types_are_one_line_in_the_api_too():
    """A library user printing str(exc) gets the same single line."""
    assert "\n" not in str(UserError(f"a{FORGED}")) and "\n" not in str(ScenarioError("p\n", "k\n", "m\n", "v\n"))
    assert one_line("C:\\models\\arm.urdf") == "C:\\models\\arm.urdf"  # backslashes stay as written
    assert one_line("é ü 中文 tab\there") == "é ü 中文 tab\\there"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert all(len(one_line(chr(c)).splitlines()) <= 1 for c in range(0x3000))
