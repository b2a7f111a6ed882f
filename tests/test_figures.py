"""Every figure function draws the axes and lines it should; `vmscap reproduce` writes an index
whose every file exists."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest
from conftest import SCENARIOS

import vmscap
from vmscap import figures
from vmscap.cli import main
from vmscap.config import ControlSpec


@pytest.fixture
def drawn(monkeypatch):
    """Capture each figure before it is saved: (number of visible axes, lines per axes)."""
    seen = []
    save = figures._save

    def spy(fig, path):
        axes = [ax for ax in fig.axes if ax.get_visible()]
        seen.append((len(axes), [len(ax.get_lines()) for ax in axes]))
        return save(fig, path)

    monkeypatch.setattr(figures, "_save", spy)
    return seen


@pytest.fixture(scope="module")
def runs():
    sc = vmscap.Scenario.load(SCENARIOS / "thesis_sim1.toml")
    free = sc.simulate(duration=2.0, output_step=0.1)
    ctl = [sc.simulate(duration=2.0, output_step=0.1, control=ControlSpec(actuated=("theta0", "q1", "q2"), damping_ratio=x))
           for x in (0.5, 1.0)]
    return sc, free, ctl


def _png(figure, path):
    """A figure function returns its figure and writes a PNG where told."""
    from matplotlib.figure import Figure

    assert isinstance(figure, Figure)
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_figure_functions(runs, drawn, tmp_path):
    sc, free, ctl = runs
    _png(figures.plot_coordinates(free, tmp_path / "a.png"), tmp_path / "a.png")
    assert drawn[-1] == (5, [1] * 5)
    _png(figures.plot_coordinates(ctl, tmp_path / "b.png", ["0.5", "1"]), tmp_path / "b.png")
    assert drawn[-1] == (5, [2] * 5)
    _png(figures.plot_torques(ctl, tmp_path / "c.png"), tmp_path / "c.png")
    assert drawn[-1] == (3, [2] * 3)
    _png(figures.plot_configuration(sc.system, [free, ctl[0]], tmp_path / "d.png"), tmp_path / "d.png")
    assert drawn[-1][0] == 2 and all(n == 5 for n in drawn[-1][1])  # arm and centre, twice, and the path
    t = np.linspace(0, 1, 11)
    panels = {"a": {"x": t, "y": t**2}, "b": {"x": t}, "c": {"z": -t}}
    _png(figures.plot_curves(t, panels, tmp_path / "e.png", "y", "T"), tmp_path / "e.png")
    assert drawn[-1] == (3, [2, 1, 1])
    series = {"m": [1, 2, 3], "n": [3, 2, 1]}
    _png(figures.plot_versus_guess([1, 2, 3], series, tmp_path / "f.png", "y", "T", reference=2), tmp_path / "f.png")
    assert drawn[-1] == (1, [3])


def test_reproduce_writes_every_indexed_file(tmp_path, capsys):
    out = tmp_path / "rep"
    code = main(["reproduce", "--out", str(out), "--json", "--quiet"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    index = (out / "index.md").read_text()
    linked = re.findall(r"\]\(([^)]+)\)", index)
    assert len(set(linked)) >= 28
    for name in linked:
        assert (out / name).is_file() and (out / name).stat().st_size > 500, name
    for number in ("4.1", "4.2", "4.3", "4.5", "4.6", "5.2", "5.3", "6.2", "6.3", "6.4", "6.9", "6.10", "6.11",
                   "6.12", "C.1", "C.2"):
        assert f"Fig. {number} |" in index
    assert data["max_deviation"] <= 1e-3
    assert all(p in data["files"] for p in (str(out / "index.md"), str(out / "table_6_1.csv")))
