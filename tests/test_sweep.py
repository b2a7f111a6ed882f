"""Sweeps: the spec's cases, one-line errors, resuming after SIGKILL, Dask equal to the pool."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from conftest import SCENARIOS, assert_one_line_error
from vmscap.cli import main
from vmscap.sweep import JOURNAL, TABLE, load_sweep

SCENARIO = SCENARIOS / "thesis_sim1_control.toml"


def write_spec(tmp_path, body: str, name="sweep.toml") -> Path:
    path = tmp_path / name
    path.write_text(f'scenario = "{SCENARIO}"\n' + body)
    return path


def read_table(path: Path) -> list[dict]:
    with open(path) as fh:
        return list(csv.DictReader(fh))


def without_wall(rows):
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in rows]


GRID = """
[grid]
mass = [2000.0, 3000.0]
guess_mass = [1500.0, 4000.0]
x_O_dot = [0.8, 1.2]
[identify]
noise = 0.005
"""


def test_grid_and_random_cases(tmp_path):
    grid = load_sweep(write_spec(tmp_path, GRID))
    assert len(grid.cases) == 8 and grid.cases[0] == {"mass": 2000.0, "guess_mass": 1500.0, "x_O_dot": 0.8}
    assert len({tuple(sorted(c.items())) for c in grid.cases}) == 8
    rnd = load_sweep(write_spec(tmp_path, "[random]\nsamples = 50\nseed = 3\nmass = [1000.0, 2000.0]\n"
                                           'capture = ["weld", "hinge"]\nq2 = 1.2\n', "r.toml"))
    masses = [c["mass"] for c in rnd.cases]
    assert len(rnd.cases) == 50 and 1000 <= min(masses) and max(masses) <= 2000
    assert {c["capture"] for c in rnd.cases} == {"weld", "hinge"} and all(c["q2"] == 1.2 for c in rnd.cases)
    again = load_sweep(write_spec(tmp_path, "[random]\nsamples = 50\nseed = 3\nmass = [1000.0, 2000.0]\n"
                                             'capture = ["weld", "hinge"]\nq2 = 1.2\n', "r2.toml"))
    assert again.cases == rnd.cases  # the seed decides the sample


def test_a_case_row_is_the_case_run_alone(tmp_path, capsys):
    """The table's numbers are those of the API on that case: impact energy loss, identification."""
    import vmscap
    from vmscap.identify import identify, simulate_measurements

    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\nguess_mass = [2000.0]\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    (row,) = read_table(tmp_path / "out" / TABLE)
    sc = vmscap.Scenario.load(SCENARIO).with_satellite(mass=2500.0)
    assert float(row["energy_loss"]) == pytest.approx(sc.impact().energy_loss, rel=1e-12)
    est = identify(sc, simulate_measurements(sc, 2000.0), 2000.0, "nonlinear")
    assert float(row["mass_estimate"]) == pytest.approx(est.mass, rel=1e-9)
    assert abs(float(row["mass_error"])) < 1e-4 and row["status"] == "ok"


@pytest.mark.parametrize("body, words", [
    ("[grid]\nmass = [-1.0]\n", "grid.mass = -1.0: expected a number > 0"),
    ("[grid]\nspeed = [1.0]\n", "grid.speed"),
    ("[grid]\ncapture = [\"glue\"]\n", "grid.capture = 'glue'"),
    ("[random]\nsamples = 0\nmass = [1.0, 2.0]\n", "random.samples = 0"),
    ("[random]\nsamples = 3\nmass = [2.0, 1.0]\n", "expected low < high"),
    ("[grid]\nmass = 1.0\n[random]\nsamples = 2\nmass = [1.0, 2.0]\n", "exactly one of [grid] and [random]"),
    ("[grid]\nmass = [1.0]\n[identify]\nmethod = \"magic\"\n", "identify.method = 'magic'"),
])
def test_bad_sweep_files(tmp_path, capsys, body, words):
    spec = write_spec(tmp_path, body)
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out")])
    assert_one_line_error(code, *capsys.readouterr(), [words])
    assert not (tmp_path / "out" / TABLE).exists()


def test_another_sweep_in_the_same_folder_is_refused(tmp_path, capsys):
    first = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    assert main(["sweep", str(first), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    second = write_spec(tmp_path, "[grid]\nmass = [2600.0]\n", "other.toml")
    code = main(["sweep", str(second), "--out", str(tmp_path / "out"), "--workers", "1"])
    assert_one_line_error(code, *capsys.readouterr(), ["holds another sweep"])
    assert main(["sweep", str(second), "--out", str(tmp_path / "out"), "--workers", "1", "--force", "--quiet"]) == 0
    assert [r["mass"] for r in read_table(tmp_path / "out" / TABLE)] == ["2600.0"]


def test_a_sweep_killed_mid_run_resumes_with_every_case_exactly_once(tmp_path):
    """SIGKILL to the whole process group (the CLI and its workers) once some cases are written,
    a line cut in half on top; the second run completes the table, each case once."""
    spec = write_spec(tmp_path, GRID.replace("x_O_dot = [0.8, 1.2]", "x_O_dot = [0.8, 1.0, 1.2]"))
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "vmscap", "sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet"]
    proc = subprocess.Popen(cmd, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    journal = out / JOURNAL
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if journal.exists() and journal.read_text().count("\n") >= 3:
            break
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    lines = journal.read_text().count("\n")
    assert 3 <= lines < 12, "the kill came too late to test a resume"
    assert not (out / TABLE).exists()
    with open(journal, "a") as fh:  # a line the kill cut short
        fh.write('{"case": 11, "mass": 30')
    done = subprocess.run(cmd[:-1] + ["--json"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    summary = json.loads(done.stdout)
    assert summary["resumed"] == lines and summary["ran"] == 12 - lines
    rows = read_table(out / TABLE)
    assert [int(r["case"]) for r in rows] == list(range(12))
    assert all(r["status"] == "ok" for r in rows)
    ids = [json.loads(line)["case"] for line in journal.read_text().splitlines()]
    assert sorted(ids) == list(range(12))


def test_dask_cluster_gives_the_pool_s_table(tmp_path):
    distributed = pytest.importorskip("distributed")
    spec = write_spec(tmp_path, GRID)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "pool"), "--workers", "2", "--quiet"]) == 0
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                                  dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert main(["sweep", str(spec), "--out", str(tmp_path / "dask"), "--scheduler", cluster.scheduler_address,
                     "--quiet"]) == 0
    pool, dask = read_table(tmp_path / "pool" / TABLE), read_table(tmp_path / "dask" / TABLE)
    assert len(pool) == 8 and without_wall(pool) == without_wall(dask)


def test_unreachable_scheduler_is_a_one_line_error(tmp_path, capsys):
    pytest.importorskip("distributed")
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", "tcp://127.0.0.1:9"])
    assert_one_line_error(code, *capsys.readouterr(), ["--scheduler tcp://127.0.0.1:9: cannot connect"])
