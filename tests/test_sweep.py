"""Sweeps: the spec's cases, one-line errors, resuming after SIGKILL, Dask equal to the pool."""

from __future__ import annotations

import contextlib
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


# --- hardening: one sweep per folder, every case a row, clean stops ---------------------------------

import fcntl  # noqa: E402

import psutil  # noqa: E402

from vmscap.sweep import LOCK  # noqa: E402

PY = [sys.executable, "-m", "vmscap"]
FAST = "[grid]\nmass = [2500.0, 2600.0, 2700.0, 2800.0, 2900.0, 3000.0]\nguess_mass = 2000.0\n"


def _wait_for(predicate, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if predicate():
            return True
        time.sleep(0.05)
    return False


def _lines(path) -> int:
    return path.read_text().count("\n") if path.exists() else 0


def _journal_ok(path) -> list[int]:
    """Every line of the journal a whole row: the case numbers."""
    return [json.loads(line)["case"] for line in path.read_text().splitlines()]


def test_two_sweeps_on_one_folder_one_runs_one_refuses(tmp_path, capsys):
    spec = write_spec(tmp_path, FAST)
    out = tmp_path / "out"
    first = subprocess.Popen([*PY, "sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"],
                             stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: (out / LOCK).exists() and (out / LOCK).read_text().strip() == str(first.pid))
        code = main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"])
        assert_one_line_error(code, *capsys.readouterr(), [f"--out {out}", f"another sweep (pid {first.pid})"])
        other = write_spec(tmp_path, FAST.replace("2000.0", "2100.0"), "other.toml")  # --force does not break in
        code = main(["sweep", str(other), "--out", str(out), "--force", "--quiet"])
        assert_one_line_error(code, *capsys.readouterr(), ["another sweep"])
        assert first.wait(timeout=300) == 0, first.stderr.read()
    finally:
        if first.poll() is None:
            first.kill()
    rows = read_table(out / TABLE)
    assert [int(r["case"]) for r in rows] == list(range(6)) and {r["guess_mass"] for r in rows} == {"2000.0"}
    assert sorted(_journal_ok(out / JOURNAL)) == list(range(6))


def test_the_lock_is_the_kernel_s_not_a_file_s(tmp_path, capsys):
    """A lock file left by a killed sweep does not block: the lock is a flock, gone with its holder."""
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK).write_text("999999\n")
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    assert not (out / LOCK).exists()  # gone with its holder
    with open(out / LOCK, "a") as fh:  # and a live holder does block, whoever it is
        fcntl.flock(fh, fcntl.LOCK_EX)
        assert_one_line_error(main(["sweep", str(spec), "--out", str(out), "--quiet"]), *capsys.readouterr(),
                              ["another sweep"])


def test_one_rule_for_duplicate_journal_lines(tmp_path, capsys):
    """A case's first complete line counts for the resume and for the table alike; a line of a case
    this sweep does not have (another sweep's) is dropped."""
    from vmscap.sweep import load_sweep, read_journal

    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0, 2600.0]\n")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    lines = (out / JOURNAL).read_text().splitlines()
    first = json.loads(lines[0])
    forged = {**first, "mass_estimate": 1.0}
    stranger = {**json.loads(lines[1]), "mass": 9999.0}
    (out / JOURNAL).write_text("\n".join([lines[0], json.dumps(forged), json.dumps(stranger), lines[1]]) + "\n")
    done, dirty = read_journal(load_sweep(spec), out)
    assert dirty and done[0]["mass_estimate"] == first["mass_estimate"] and done[1]["mass"] == 2600.0
    (out / TABLE).unlink()
    summary = json.loads(_cli_json(["sweep", str(spec), "--out", str(out), "--quiet", "--json"], capsys))
    assert summary["ran"] == 0 and summary["resumed"] == 2
    rows = read_table(out / TABLE)
    assert float(rows[0]["mass_estimate"]) == first["mass_estimate"]
    assert len((out / JOURNAL).read_text().splitlines()) == 2  # the journal now says what the table says


def _cli_json(argv, capsys) -> str:
    assert main(argv) == 0
    return capsys.readouterr().out


def test_a_case_that_raises_anything_is_its_own_failed_row(tmp_path, capsys, monkeypatch):
    """In the worker processes, a case whose code raises something that is no vmscap error (here a
    ZeroDivisionError planted in the workers at their start, through a sitecustomize on their
    PYTHONPATH) is that case's row; a guess far outside the physics (1e-300 kg) is refused for its
    case alone; the other cases all run."""
    hooks = tmp_path / "hooks"
    hooks.mkdir()
    (hooks / "sitecustomize.py").write_text(
        "import vmscap.sweep as sweep\n"
        "real = sweep._measure_case\n"
        "import warnings\n"
        "def planted(base, case, index, *args):\n"
        "    if index in (2, 3):\n"
        "        warnings.warn('planted warning\\nof two lines', RuntimeWarning)\n"
        "    if index == 3:\n"
        "        raise ZeroDivisionError('planted\\nover two lines')\n"
        "    return real(base, case, index, *args)\n"
        "sweep._measure_case = planted\n")
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([str(hooks), *filter(None, [os.environ.get("PYTHONPATH")])]))
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0, 3000.0]\nguess_mass = [1e-300, 2000.0]\n")
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "2", "--quiet"])
    out, err = capsys.readouterr()
    assert code == 0, err
    rows = read_table(tmp_path / "out" / TABLE)
    status = {(r["mass"], r["guess_mass"]): r["status"] for r in rows}
    assert status[("2500.0", "1e-300")].startswith("ScenarioError: guess_mass = 1e-300")
    assert status[("3000.0", "2000.0")] == "ZeroDivisionError: planted\\nover two lines"  # case 3, one line
    assert status[("2500.0", "2000.0")] == "ok"
    assert len(rows) == 4 and "3 failed" in out
    # the workers' warnings: summarised on stderr by the parent, one line each, never raw
    assert all(line.startswith("vmscap: warning: ") for line in err.strip().splitlines()), err
    assert "case(s) (2, 3): RuntimeWarning: planted warning\\nof two lines" in err


def test_an_exception_of_any_kind_in_process(tmp_path, capsys, monkeypatch):
    import vmscap.sweep as sweep

    real = sweep._measure_case

    def sometimes(scenario_path, case, index, *args):
        if index == 1:
            raise ZeroDivisionError("a bug\nwith a second line")
        return real(scenario_path, case, index, *args)

    monkeypatch.setattr(sweep, "_measure_case", sometimes)
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0, 2600.0]\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    rows = read_table(tmp_path / "out" / TABLE)
    assert [r["status"] for r in rows] == ["ok", "ZeroDivisionError: a bug\\nwith a second line"]


def crash_on_three(x):
    """A task for the worker pool test (imported by the spawned workers)."""
    if x == 3:
        os.kill(os.getpid(), signal.SIGSEGV)
    return x * x


def test_a_worker_that_dies_fails_its_own_task_only(monkeypatch):
    from vmscap.workers import Pool, WorkerDied

    here = str(Path(__file__).resolve().parent)
    monkeypatch.setenv("PYTHONPATH", os.pathsep.join([here, str(Path(here).parent), os.environ.get("PYTHONPATH", "")]))
    with Pool(2) as pool:
        results = {key: (ok, value) for key, ok, value in pool.run((k, crash_on_three, (k,)) for k in range(6))}
    assert {k: v for k, (ok, v) in results.items() if ok} == {0: 0, 1: 1, 2: 4, 4: 16, 5: 25}
    ok, exc = results[3]
    assert not ok and isinstance(exc, WorkerDied) and "SIGSEGV" in str(exc)


def _children(pid) -> list:
    try:
        return psutil.Process(pid).children(recursive=True)
    except psutil.NoSuchProcess:
        return []


def _all_gone(procs, timeout=30.0) -> bool:
    def gone(p):
        try:
            return p.status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True

    return _wait_for(lambda: all(gone(p) for p in procs), timeout)


def test_ctrl_c_in_a_terminal_stops_within_seconds(tmp_path):
    """The real thing: Ctrl-C typed in a pseudo-terminal reaches the whole foreground group. The
    sweep (10^7 cases: they start at once) stops, exit 130, its journal whole, no worker left; the
    README says 2 s typical, this allows 5."""
    import pty
    import select

    spec = write_spec(tmp_path, "[random]\nsamples = 10000000\nmass = [2500.0, 3500.0]\nguess_mass = 2000.0\n")
    out = tmp_path / "out"
    pid, fd = pty.fork()
    if pid == 0:  # pragma: no cover - the child
        os.execv(sys.executable, [*PY, "sweep", str(spec), "--out", str(out), "--workers", "2"])
    screen = bytearray()

    def drain(seconds):
        while select.select([fd], [], [], seconds)[0]:
            try:
                chunk = os.read(fd, 4096)
            except OSError:
                return
            if not chunk:
                return
            screen.extend(chunk)
            seconds = 0

    try:
        assert _wait_for(lambda: drain(0.05) or _lines(out / JOURNAL) >= 2, 180), bytes(screen)[-2000:]
        workers = _children(pid)
        assert len([w for w in workers if "multiprocessing" in " ".join(w.cmdline())]) >= 2
        start = time.monotonic()
        os.write(fd, b"\x03")  # the terminal's Ctrl-C: SIGINT to every process of the foreground group
        while True:
            drain(0.05)
            done, status = os.waitpid(pid, os.WNOHANG)
            if done:
                break
            assert time.monotonic() - start < 60, "Ctrl-C did not stop the sweep"
        stopped = time.monotonic() - start
    finally:
        with contextlib.suppress(ProcessLookupError, ChildProcessError):
            os.kill(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
        os.close(fd)
    assert os.waitstatus_to_exitcode(status) == 130, bytes(screen)[-2000:]
    assert stopped < 5.0, f"stopped after {stopped:.2f} s"
    assert _all_gone(workers, timeout=10)
    assert b"interrupted" in screen
    cases = _journal_ok(out / JOURNAL)
    assert len(cases) == len(set(cases)) >= 2
    print(f"Ctrl-C: stopped in {stopped:.2f} s")


@pytest.mark.parametrize("how", [signal.SIGINT, signal.SIGHUP, signal.SIGKILL])
def test_a_signal_to_the_parent_alone(how, tmp_path):
    """kill -INT or -HUP of vmscap alone stops it and its workers (exit 128 + signal); kill -9 leaves
    the workers to the kernel, which kills them too (PR_SET_PDEATHSIG)."""
    spec = write_spec(tmp_path, "[random]\nsamples = 1000\nmass = [2500.0, 3500.0]\nguess_mass = 2000.0\n")
    out = tmp_path / "out"
    proc = subprocess.Popen([*PY, "sweep", str(spec), "--out", str(out), "--workers", "2", "--quiet"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    try:
        assert _wait_for(lambda: _lines(out / JOURNAL) >= 1, 180)
        workers = _children(proc.pid)
        proc.send_signal(how)
        code = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert code == (-9 if how == signal.SIGKILL else 128 + how)
    assert workers and _all_gone(workers), [w.pid for w in workers]
    _journal_ok(out / JOURNAL)  # every line whole


def test_workers_are_capped_at_the_cores(tmp_path, capsys):
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    cores = len(os.sched_getaffinity(0))
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1000", "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"vmscap: warning: --workers 1000: more than the {cores} cores here; using {cores}" in err


def test_ten_million_cases_in_constant_memory(tmp_path):
    import tracemalloc

    from vmscap.sweep import load_sweep

    def peak_of(samples: int, name: str):
        spec = write_spec(tmp_path, f"[random]\nsamples = {samples}\nseed = 5\nmass = [1000.0, 5000.0]\n"
                                    'capture = ["weld", "hinge"]\n', name)
        load_sweep(spec)  # the scenario's models, loaded once, are the same for both
        tracemalloc.start()
        sweep = load_sweep(spec)
        last = sweep.case(samples - 1)
        sweep.fingerprint()
        _, peak = tracemalloc.get_traced_memory()
        tracemalloc.stop()
        return sweep, spec, last, peak

    _, _, _, small = peak_of(10, "small.toml")
    sweep, spec, last, peak = peak_of(10_000_000, "sweep.toml")
    assert len(sweep.cases) == 10_000_000 and peak - small < 1_000_000, (peak, small)
    assert load_sweep(spec).case(9_999_999) == last  # the same case on a resume
    grid = load_sweep(write_spec(tmp_path, "[grid]\nmass = [1.0, 2.0]\nq1 = [0.1, 0.2, 0.3]\n", "g.toml"))
    assert list(grid.cases) == [{"mass": m, "q1": q} for m in (1.0, 2.0) for q in (0.1, 0.2, 0.3)]


def test_a_refused_sweep_leaves_nothing(tmp_path, capsys):
    pytest.importorskip("distributed")
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    for argv in (["--scheduler", "tcp://127.0.0.1:9"], ["--scheduler", "not-an-address"], ["--workers", "0"]):
        code = main(["sweep", str(spec), "--out", str(tmp_path / "out"), *argv])
        assert_one_line_error(code, *capsys.readouterr(), [argv[0]])
        assert not (tmp_path / "out").exists()


def test_a_server_that_is_not_a_scheduler(tmp_path, capsys):
    """Its bytes read as a frame length made Dask allocate exabytes: MemoryError, now a user error."""
    import socket
    import threading

    pytest.importorskip("distributed")
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen()

    def answer():
        with contextlib.suppress(OSError):
            conn, _ = server.accept()
            conn.recv(100)
            conn.sendall(b"HTTP/1.1 400 Bad Request\r\n\r\n" * 4)
            time.sleep(2)
            conn.close()

    threading.Thread(target=answer, daemon=True).start()
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    code = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", address])
    server.close()
    assert_one_line_error(code, *capsys.readouterr(), [f"--scheduler {address}: cannot connect"])
    assert not (tmp_path / "out").exists()


def test_the_table_has_every_estimate_s_deviation_and_observability(tmp_path, capsys):
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    (row,) = read_table(tmp_path / "out" / TABLE)
    for name in ("x_O_dot", "y_O_dot", "theta_O_dot"):
        assert {f"{name}_estimate", f"{name}_std", f"{name}_observable"} <= set(row)
    assert row["x_O_dot_observable"] == "true" and float(row["x_O_dot_std"]) > 0
    assert row["theta_O_dot_observable"] == "false" and row["theta_O_dot_estimate"] == ""


def test_the_random_captures_case_that_raised(tmp_path, capsys):
    """Case 61 of models/sweeps/random_captures.toml (the sample generator of the time): the fit
    starts where the model's hinge spins away, and every residual there is infinite (numpy's SVD
    used to give up on them, the case's status an error). Now that start is recorded as running
    away and the continuation in time fits; no start brings the residual down to the noise (the
    whirl makes the cost many-valleyed here: 2.2 x the noise, the mass 10 % off), and the row's
    warnings say that its standard deviations do not hold."""
    spec = write_spec(tmp_path, "[grid]\nmass = 1794.0521780370213\nguess_mass = 2289.146898959327\n"
                                "x_O_dot = 0.5482655950018953\ny_O_dot = -0.4285914029465172\ncapture = \"hinge\"\n"
                                "seed = 61\n[identify]\nnoise = 0.005\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    (row,) = read_table(tmp_path / "out" / TABLE)
    assert row["status"] == "ok"
    assert "PoorFitWarning" in row["warnings"] and "standard deviations do not hold" in row["warnings"]
    assert abs(float(row["mass_error"])) > 1.96 * float(row["mass_std"]) / 1794.0521780370213  # what it warns of


def test_a_3d_sweep_writes_one_row_per_case(tmp_path, capsys):
    """The UR5 at four satellite masses (models/sweeps/ur5_masses.toml): each case's mass and twist
    identified from the arm's joints, noise-free, to 1e-6."""
    import json

    from conftest import ROOT

    assert main(["sweep", str(ROOT / "models" / "sweeps" / "ur5_masses.toml"), "--out", str(tmp_path / "ur5"),
                 "--json", "--quiet"]) == 0
    summary = json.loads(capsys.readouterr().out)
    assert summary["cases"] == summary["ran"] == 4 and summary["failed"] == 0
    lines = (tmp_path / "ur5" / "sweep.csv").read_text().splitlines()
    header = lines[0].split(",")
    assert len(lines) == 5 and header[:3] == ["case", "mass", "status"] and "wz_O_estimate" in header
    for line in lines[1:]:
        row = dict(zip(header, line.split(",")))
        assert row["status"] == "ok" and abs(float(row["mass_error"])) < 1e-6
        assert abs(float(row["vx_O_estimate"]) - 0.05) < 1e-6


def test_a_measured_motion_that_runs_away_is_told_within_the_fit_s_budget(tmp_path, capsys):
    """Case 19 of models/sweeps/random_captures.toml: a hinged satellite under a guess above its mass
    whirls up after the capture, and the case's own motion runs away. Its row says so after the
    fit's budget of right-hand sides (20 per sample: 20 020 for 1001), not the general 200 000, so
    a sweep that meets dozens of them does not spend seconds on each."""
    from conftest import ROOT

    case = load_sweep(ROOT / "models" / "sweeps" / "random_captures.toml").case(19)
    grid = "".join(f"{k} = {v!r}\n" if not isinstance(v, str) else f'{k} = "{v}"\n' for k, v in case.items())
    spec = write_spec(tmp_path, "[grid]\n" + grid + "seed = 19\n[identify]\nnoise = 0.005\n")
    assert main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    (row,) = read_table(tmp_path / "out" / TABLE)
    assert row["status"].startswith("SimulationError: integration stopped at t = ")
    assert "(20020 evaluations" in row["status"] and "runs away" in row["status"]
