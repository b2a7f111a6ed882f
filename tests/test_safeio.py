"""Outputs are whole or absent: an error or Ctrl-C during a write leaves no partial file and the
previous result untouched."""

from __future__ import annotations

import pytest

from vmscap.cli import main
from vmscap.safeio import atomic_path, atomic_write


@pytest.mark.parametrize("interrupt", [KeyboardInterrupt, RuntimeError])
def test_interrupted_write_leaves_nothing_behind(tmp_path, interrupt):
    target = tmp_path / "result.csv"
    target.write_text("old result\n")
    with pytest.raises(interrupt):
        with atomic_path(target) as tmp:
            tmp.write_text("half of a new res")
            raise interrupt()
    assert target.read_text() == "old result\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.csv"]  # no temporary file left


def test_complete_write_replaces(tmp_path):
    target = atomic_write(tmp_path / "a" / "b.txt", "new\n")
    assert target.read_text() == "new\n" and sorted(p.name for p in target.parent.iterdir()) == ["b.txt"]


def test_ctrl_c_during_a_simulation_writes_no_output(tmp_path, monkeypatch, capsys):
    """Ctrl-C in the middle of `vmscap simulate --out`: exit 130, no trajectory file at all."""
    import vmscap.simulate as sim
    from vmscap.cli import main

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(sim, "dop853", interrupted)
    assert main(["simulate", "--out", str(tmp_path / "out")]) == 130
    assert "interrupted" in capsys.readouterr().err
    assert not (tmp_path / "out" / "trajectory.csv").exists()


# --- inputs: regular files of bounded size, one line otherwise ----------------------------------

import contextlib  # noqa: E402
import os  # noqa: E402
import signal  # noqa: E402
import subprocess  # noqa: E402
import sys  # noqa: E402

from conftest import ROOT, SCENARIOS, assert_one_line_error  # noqa: E402


@contextlib.contextmanager
def watchdog(seconds=20):
    """A blocked open() or an endless read fails the test instead of hanging the suite."""
    def fire(*_):
        raise TimeoutError("the command blocked")

    old = signal.signal(signal.SIGALRM, fire)
    signal.alarm(seconds)
    try:
        yield
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)


def _argv(kind: str, path) -> list[str]:
    control = str(SCENARIOS / "thesis_sim1_control.toml")
    return {"scenario": ["impact", str(path)], "sweep": ["sweep", str(path), "--out", str(path) + "-out"],
            "data CSV": ["identify", control, "--guess-mass", "2000", "--data", str(path)],
            "trajectory CSV": ["replay", str(path), "--out", str(path) + ".html"]}[kind]


@pytest.fixture
def specials(tmp_path):
    folder = tmp_path / "in"
    folder.mkdir()
    os.mkfifo(folder / "fifo")  # no writer: open() for reading would wait for one for ever
    (folder / "loop-a").symlink_to(folder / "loop-b")
    (folder / "loop-b").symlink_to(folder / "loop-a")
    (folder / "zero").symlink_to("/dev/zero")
    (folder / "dir").mkdir()
    return folder


KINDS = ["scenario", "sweep", "data CSV", "trajectory CSV"]
BAD = {"fifo": "FIFO", "/dev/zero": "character device", "zero": "character device", "dir": "directory",
       "loop-a": "symbolic link loop", "long": "too long", "missing": "no such file"}


@pytest.mark.parametrize("kind", KINDS)
@pytest.mark.parametrize("name", list(BAD))
def test_inputs_that_are_not_regular_files(kind, name, specials, capsys):
    path = {"/dev/zero": "/dev/zero", "long": specials / ("x" * 5000), "missing": specials / "nothing"}.get(
        name, specials / name)
    with watchdog():
        code = main(_argv(kind, path))
    assert_one_line_error(code, *capsys.readouterr(), [BAD[name]])
    assert sorted(p.name for p in specials.iterdir()) == ["dir", "fifo", "loop-a", "loop-b", "zero"]  # nothing written


@pytest.mark.parametrize("kind, what", [("scenario", "scenario"), ("data CSV", "CSV"), ("sweep", "sweep")])
def test_inputs_larger_than_their_cap(kind, what, tmp_path, capsys, monkeypatch):
    import vmscap.safeio as safeio

    monkeypatch.setitem(safeio.LIMITS, what, 1000)
    path = tmp_path / "big"
    path.write_text("# padding\n" * 200)
    assert_one_line_error(main(_argv(kind, path)), *capsys.readouterr(), ["2000 bytes", "at most 1000"])


def test_a_file_that_grows_past_its_cap_while_read(tmp_path):
    """/proc files report size 0; the cap holds while reading too."""
    from vmscap.errors import UserError
    from vmscap.safeio import read_input

    with pytest.raises(UserError, match="more than 4096 bytes"):
        read_input("/proc/self/maps" if len(open("/proc/self/maps").read()) > 4096 else "/proc/self/smaps", "CSV",
                   limit=4096)


# --- outputs: a command's files together or not at all --------------------------------------------


def _listing(folder):
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_an_output_set_appears_whole_or_not_at_all(tmp_path):
    from vmscap.safeio import atomic_write, output_set

    out = tmp_path / "new" / "deeper"
    with pytest.raises(RuntimeError):
        with output_set() as files:
            atomic_write(files.path(out / "a.csv"), "a")
            atomic_write(files.path(tmp_path / "b.html"), "b")
            raise RuntimeError("the figure failed")
    assert _listing(tmp_path) == []  # no file, no stage, no folder
    with output_set() as files:
        atomic_write(files.path(out / "a.csv"), "a")
        atomic_write(files.path(tmp_path / "b.html"), "b")
        atomic_write(files.folder(out) / "c.png", "c")
    assert _listing(tmp_path) == ["b.html", "new", "new/deeper", "new/deeper/a.csv", "new/deeper/c.png"]


def test_simulate_writes_no_csv_when_a_figure_fails(tmp_path, monkeypatch, capsys):
    import vmscap.figures as figures

    def broken(*args, **kwargs):
        raise RuntimeError("no figure today")

    monkeypatch.setattr(figures, "plot_coordinates", broken)
    code = main(["simulate", "--duration", "0.5", "--out", str(tmp_path / "out"), "--replay", str(tmp_path / "r.html")])
    assert code == 1 and "no figure today" in capsys.readouterr().err
    assert _listing(tmp_path) == []


def test_identify_saves_no_data_when_it_fails(tmp_path, monkeypatch, capsys):
    import vmscap.identify as identify
    from vmscap.errors import NotIdentifiable

    def hidden(*args, **kwargs):
        raise NotIdentifiable("nothing to see")

    monkeypatch.setattr(identify, "identify", hidden)
    code = main(["identify", "--guess-mass", "2000", "--save-data", str(tmp_path / "d.csv")])
    assert code == 3 and _listing(tmp_path) == []
    capsys.readouterr()


KILLED_WRITER = """
import os, signal, sys
from pathlib import Path
from vmscap.safeio import atomic_path, atomic_write, output_set
target = Path(sys.argv[1])
if sys.argv[2] == "file":
    with atomic_path(target / "fig.png") as tmp:
        tmp.write_text("half a figure")
        os.kill(os.getpid(), signal.SIGKILL)
with output_set() as files:
    for name in ("a.csv", "b.png", "c.md"):
        atomic_write(files.path(target / "out" / name), name + " new")
    if sys.argv[2] == "set":
        os.kill(os.getpid(), signal.SIGKILL)
    replace, count = os.replace, []
    def dying(a, b):  # killed in the middle of the final moves, after the manifest
        if count and not str(b).endswith(".commit"):
            os.kill(os.getpid(), signal.SIGKILL)
        replace(a, b)
        count.append(b) if not str(b).endswith(".commit") else None
    os.replace = dying
"""


def _killed(tmp_path, how):
    done = subprocess.run([sys.executable, "-c", KILLED_WRITER, str(tmp_path), how], capture_output=True, text=True,
                          env={**os.environ, "PYTHONPATH": str(ROOT)}, timeout=60)
    assert done.returncode == -signal.SIGKILL, done.stderr


def test_a_killed_write_leaves_a_temporary_the_next_write_removes(tmp_path):
    from vmscap.safeio import atomic_write

    _killed(tmp_path, "file")
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".fig.png.")]  # the kill's leftover
    (tmp_path / ".fig.png.abcd1234.part.png").write_text("an earlier version's leftover")
    atomic_write(tmp_path / "fig.png", "whole")
    assert _listing(tmp_path) == ["fig.png"]


def test_a_live_writer_s_temporary_is_not_taken_for_stale(tmp_path):
    from vmscap.safeio import atomic_path, remove_stale_files

    with atomic_path(tmp_path / "x.csv") as tmp:
        tmp.write_text("being written")
        assert remove_stale_files(tmp_path, "x.csv") == [] and tmp.exists()
    assert _listing(tmp_path) == ["x.csv"]


def test_a_set_killed_before_its_commit_is_removed_by_the_next_run(tmp_path):
    from vmscap.safeio import atomic_write, output_set

    _killed(tmp_path, "set")
    assert [p for p in tmp_path.iterdir() if p.name.startswith(".vmscap-stage-")]
    with output_set() as files:
        atomic_write(files.path(tmp_path / "other.txt"), "x")
    assert _listing(tmp_path) == ["other.txt"]  # the killed set: no file of it, no stage


def test_a_set_killed_during_its_commit_is_finished_by_the_next_run(tmp_path):
    from vmscap.safeio import atomic_write, output_set

    _killed(tmp_path, "commit")
    assert len(list((tmp_path / "out").iterdir())) == 1  # one of three moved when the kill came
    with output_set() as files:
        atomic_write(files.path(tmp_path / "other.txt"), "x")
    assert _listing(tmp_path) == ["other.txt", "out", "out/a.csv", "out/b.png", "out/c.md"]
    assert (tmp_path / "out" / "c.md").read_text() == "c.md new"


@pytest.mark.parametrize("argv, words", [
    (["simulate", "--out", "/proc/vmscap-out"], ["--out /proc/vmscap-out", "cannot write"]),
    (["simulate", "--out", "/dev/full"], ["--out /dev/full", "not a directory"]),
    (["simulate", "--replay", "/proc/vmscap.html"], ["/proc/vmscap.html", "cannot write"]),
    (["identify", "--guess-mass", "2000", "--save-data", "/proc/vmscap.csv"], ["/proc/vmscap.csv", "cannot write"]),
    (["sweep", str(ROOT / "models" / "sweeps" / "thesis_masses.toml"), "--out", "/proc/vmscap-sweep"],
     ["/proc/vmscap-sweep", "cannot create"]),
])
def test_unwritable_outputs_are_refused_before_the_work(argv, words, capsys):
    assert_one_line_error(main(argv), *capsys.readouterr(), words)
