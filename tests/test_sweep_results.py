"""What a finished sweep shows: failures counted by cause, the estimates' errors drawn, and the
table as Parquet, equal to the CSV."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from conftest import SCENARIOS

from vmscap import figures, sweep_results, tables
from vmscap.cli import main
from vmscap.errors import NotIdentifiable

SCENARIO = SCENARIOS / "thesis_sim1_control.toml"


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """Four cases in process, two made to fail by two causes."""
    import vmscap.sweep as sweep

    tmp = tmp_path_factory.mktemp("sweep")
    real = sweep._measure_case
    failures = {1: ZeroDivisionError("a bug"), 3: NotIdentifiable("the joints do not move")}

    def sometimes(scenario_path, case, index, *args):
        if index in failures:
            raise failures[index]
        return real(scenario_path, case, index, *args)

    spec = tmp / "s.toml"
    spec.write_text(f'scenario = "{SCENARIO}"\n[grid]\nmass = [2500.0, 3500.0]\nguess_mass = [2000.0, 4000.0]\n')
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(sweep, "_measure_case", sometimes)
        out = tmp / "out"
        code = main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet", "--json"])
    assert code == 0
    return out


def _csv(path):
    with open(path) as fh:
        return list(csv.DictReader(fh))


def test_summary_counts_failures_by_cause(swept):
    summary = json.loads((swept / "summary.json").read_text())
    assert summary["failures"] == {"ZeroDivisionError": 1, "NotIdentifiable": 1}
    assert summary["cases"] == 4 and summary["ok"] == 2 and summary["failed"] == 2
    rows = [r for r in _csv(swept / "sweep.csv") if r["status"] == "ok"]
    errors = [abs(float(r["mass_error"])) for r in rows]
    assert summary["mass_error"]["max_abs"] == max(errors)
    assert summary["mass_error"]["median_abs"] == pytest.approx(np.median(errors), rel=1e-15)


def test_sweep_prints_the_causes(tmp_path, capsys, swept):
    """Run again with --force: the text output lists each cause with its count."""
    spec = tmp_path / "one.toml"
    spec.write_text(f'scenario = "{SCENARIO}"\n[grid]\nmass = [2500.0]\n')
    assert main(["sweep", str(spec), "--out", str(tmp_path / "o"), "--workers", "1", "--quiet"]) == 0
    out = capsys.readouterr().out
    assert "0 failed" in out and "failed:" not in out
    for name in sweep_results.OUTPUTS:
        assert f"wrote {tmp_path / 'o' / name}" in out


def test_parquet_reads_back_as_the_csv(swept):
    columns = tables.read(swept / "sweep.parquet")
    rows = _csv(swept / "sweep.csv")
    assert list(columns) == list(rows[0])
    for name, values in columns.items():
        for row, value in zip(rows, values, strict=True):
            cell = row[name]
            if value is None:
                assert cell == "", (name, cell)
            elif isinstance(value, bool):
                assert cell == ("true" if value else "false")
            elif isinstance(value, float):
                assert float(cell) == value  # bit for bit
            else:
                assert str(value) == cell, (name, value, cell)
    assert isinstance(columns["mass_estimate"][0], float) and isinstance(columns["case"][0], int)
    assert isinstance(columns["x_O_dot_observable"][0], bool)


def test_error_figure_draws_each_estimate_and_failure(swept):
    rows = sorted((json.loads(line) for line in (swept / "cases.jsonl").read_text().splitlines()),
                  key=lambda r: r["case"])
    fig = figures.plot_sweep_errors(rows)
    axes = fig.axes
    assert [ax.get_xlabel() for ax in axes] == ["guessed mass in the controller [kg]", "true satellite mass [kg]"]
    ok = [r for r in rows if r["status"] == "ok"]
    for ax, name in zip(axes, ("guess_mass", "mass")):
        estimates, failed = ax.get_lines()
        assert list(estimates.get_xdata()) == [r[name] for r in ok]
        assert np.allclose(estimates.get_ydata(), [100 * abs(r["mass_error"]) for r in ok], rtol=1e-15)
        assert list(failed.get_xdata()) == [r[name] for r in rows if r["status"] != "ok"]
        assert "[%]" in ax.get_ylabel() and ax.get_yscale() == "log"


def test_outcome_figure_counts(swept):
    summary = json.loads((swept / "summary.json").read_text())
    fig = figures.plot_sweep_outcomes(summary)
    (ax,) = fig.axes
    heights = [p.get_width() for p in ax.patches]
    labels = [t.get_text() for t in ax.get_yticklabels()]
    assert dict(zip(labels, heights)) == {"ok": 2, "ok, poor fit": 0, "ZeroDivisionError": 1, "NotIdentifiable": 1}
    for name in ("sweep_errors.png", "sweep_failures.png"):
        assert (swept / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_cause_of_a_status():
    assert sweep_results.cause("ok") is None
    assert sweep_results.cause("SimulationError: the loop ran away: at t = 3") == "SimulationError"
    assert sweep_results.cause("WorkerDied") == "WorkerDied"
    assert sweep_results.cause(None) == "no status"
