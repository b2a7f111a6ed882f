"""The README's Python example and the scripts run as shown, so that they never rot."""

from __future__ import annotations

import re
import runpy

from conftest import ROOT


def readme_python_blocks() -> list[str]:
    return re.findall(r"```python\n(.*?)```", (ROOT / "README.md").read_text(), flags=re.S)


def test_readme_example_runs(tmp_path, monkeypatch, capsys):
    (tmp_path / "models").symlink_to(ROOT / "models")
    monkeypatch.chdir(tmp_path)
    blocks = readme_python_blocks()
    assert blocks, "the README shows a Python example"
    assert len(blocks[0].strip().splitlines()) <= 12
    exec(compile(blocks[0], "README.md", "exec"), {})
    assert (tmp_path / "trajectory.csv").is_file() and (tmp_path / "coordinates.png").is_file()
    out = capsys.readouterr().out
    rates = [float(x) for x in out.splitlines()[0].strip("[]").split()]
    assert abs(rates[0] + 0.157864) < 5e-7 and abs(rates[1] - 0.157862) < 5e-7  # as the comment says


def test_every_readme_python_block_runs(tmp_path, monkeypatch, capsys):
    """The README's other Python blocks (the 3D case among them) run as shown, in order."""
    (tmp_path / "models").symlink_to(ROOT / "models")
    monkeypatch.chdir(tmp_path)
    for k, block in enumerate(readme_python_blocks()[1:], start=2):
        exec(compile(block, f"README.md (Python block {k})", "exec"), {})
    assert (tmp_path / "panda.csv").is_file() and (tmp_path / "panda.png").is_file()


def test_capture_case_script(capsys):
    runpy.run_path(str(ROOT / "scripts" / "capture_case.py"), run_name="__main__")
    out = capsys.readouterr().out
    assert "pinv" in out and "-0.157864" in out and "+0.157862" in out


def test_scripting_example_finds_each_mass_and_says_so(tmp_path, monkeypatch, capsys):
    """The "Scripting capture cases" loop: each estimate within 3 of its standard deviations of the
    mass it simulated (the truth), and the numbers the README quotes are the ones it prints."""
    monkeypatch.chdir(tmp_path)
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Scripting capture cases"):]
    block = re.search(r"```python\n(.*?)```", section, flags=re.S).group(1)
    exec(compile(block, "README.md (Scripting capture cases)", "exec"), {})
    out = capsys.readouterr().out
    found = re.findall(r"^(\d+) kg -> ([\d.]+) \+- ([\d.]+) kg", out, flags=re.M)
    assert [m for m, _, _ in found] == ["1500", "3000", "6000"], out
    quoted = section[section.index("It prints"):section.index("kg (seed 1")]
    for mass, estimate, std in found:
        assert abs(float(estimate) - float(mass)) <= 3 * float(std)
        assert f"{estimate} ± {std}" in quoted
