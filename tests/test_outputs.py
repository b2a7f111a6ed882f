"""Outputs under contention and failure: two writers of one folder, a full disk, a signal
repeated while a command stops, a target that is a folder. Each set of files arrives whole (one
run's) or not at all, a failure is one line naming the user's file, and what a killed run leaves
is hidden and removed by the next run at once."""

from __future__ import annotations

import contextlib
import errno
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest
from conftest import ROOT, assert_one_line_error

from vmscap.cli import main
from vmscap.safeio import atomic_write, output_set

NAMES = ("trajectory.csv", "coordinates.png", "torques.png")


def _listing(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob("*"))


def test_two_sets_committed_into_one_folder_at_once_never_mix(tmp_path, monkeypatch):
    """Run A's final moves are slowed down; run B commits in the middle of them. B waits for A's
    set to be in place (a lock on the target folder), then puts its own whole: every file is B's.
    (Deciding file by file, as before, left A's CSV beside B's figures.)"""
    import vmscap.safeio as safeio

    out = tmp_path / "out"
    real = os.replace
    a_moving = threading.Event()

    def slow(src, dst):
        if threading.current_thread().name == "A" and Path(dst).parent == out:  # A's final moves
            a_moving.set()
            time.sleep(0.2)
        real(src, dst)

    monkeypatch.setattr(safeio.os, "replace", slow)

    def commit(tag: str):
        with output_set() as files:
            for name in NAMES:
                atomic_write(files.path(out / name), f"{name} of {tag}")

    a = threading.Thread(target=commit, args=("A",), name="A")
    a.start()
    assert a_moving.wait(10)
    commit("B")
    a.join(10)
    assert [(out / n).read_text() for n in NAMES] == [f"{n} of B" for n in NAMES]
    assert _listing(tmp_path) == sorted(["out", *(f"out/{n}" for n in NAMES)])  # no stage, no lock file


def test_a_target_that_is_a_folder_refuses_the_whole_set(tmp_path, capsys):
    """Found at the commit (another program made the folder during the run): nothing of the set
    arrives; found before the work (simulate --out --force): refused at once."""
    from vmscap.errors import UserError

    out = tmp_path / "out"
    (out / "coordinates.png").mkdir(parents=True)
    with pytest.raises(UserError, match="coordinates.png: is a folder"):
        with output_set() as files:
            for name in NAMES:
                atomic_write(files.path(out / name), name)
    assert _listing(tmp_path) == ["out", "out/coordinates.png"]
    code = main(["simulate", "--duration", "0.2", "--out", str(out), "--force"])
    assert_one_line_error(code, *capsys.readouterr(), [f"--out {out}", "coordinates.png is a folder"])
    assert _listing(tmp_path) == ["out", "out/coordinates.png"]  # no trajectory.csv


def test_a_write_that_fails_without_a_file_name_names_the_user_s_folder(tmp_path, monkeypatch, capsys):
    """ENOSPC from inside a writer (matplotlib's, here injected) carries no file name: the
    message names the output folder, never the hidden stage, and nothing is left."""
    import vmscap.figures as figures

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(figures, "plot_coordinates", full)
    out = tmp_path / "out"
    code = main(["simulate", "--duration", "0.2", "--out", str(out)])
    out_text, err = capsys.readouterr()
    assert_one_line_error(code, out_text, err, [str(out), "No space left on device"])
    assert ".vmscap-" not in err
    assert _listing(tmp_path) == []


@contextlib.contextmanager
def tiny_disk(folder: Path, size: str = "64k"):
    """A tmpfs of `size` mounted at `folder` (root only: skipped elsewhere)."""
    folder.mkdir()
    done = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(folder)], capture_output=True)
    if done.returncode != 0:
        pytest.skip("mounting a small tmpfs needs root")
    try:
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], check=False)


def test_a_full_disk_is_one_line_and_leaves_nothing(tmp_path, capsys):
    """On a 64 kB file system: a simulation's outputs (its CSV alone is larger) and a sweep whose
    journal finds no room (the disk filled to its last page) end in one line naming the user's
    file, with nothing of theirs left."""
    with tiny_disk(tmp_path / "disk") as disk:
        out = disk / "out"
        code = main(["simulate", "--duration", "10", "--out", str(out)])
        _, err = capsys.readouterr()
        assert_one_line_error(code, "", err, [str(out), "No space left on device"])
        assert ".vmscap-" not in err
        assert _listing(disk) == []

        spec = tmp_path / "sweep.toml"
        spec.write_text(f'scenario = "{ROOT / "models" / "scenarios" / "thesis_sim1_control.toml"}"\n'
                        "[grid]\nmass = [2500.0]\n")
        filler = disk / "filler"
        with open(filler, "wb", buffering=0) as fh:  # all but a page: sweep.json fits, the journal row not
            with contextlib.suppress(OSError):
                while True:
                    fh.write(b"x" * 4096)
        size = filler.stat().st_size
        os.truncate(filler, size - 4096)
        code = main(["sweep", str(spec), "--out", str(disk / "sweep"), "--workers", "1", "--quiet"])
        _, err = capsys.readouterr()
        assert_one_line_error(code, "", err, [str(disk / "sweep"), "No space left on device"])
        assert _listing(disk) == ["filler"]


STOPPING = """
import sys
from vmscap.cli import main
sys.exit(main(["simulate", "--duration", "2", "--out", sys.argv[1], "--force", "--quiet"]))
"""


@pytest.mark.parametrize("delay", [0.0, 0.002, 0.02])
def test_a_signal_repeated_while_stopping_leaves_what_the_next_run_removes_at_once(tmp_path, delay):
    """SIGTERM every half millisecond from the moment the outputs are staged: the folder holds the
    whole set or none of it, and hidden files only, which the next run removes at once (not kept
    for a minute as a stage without its lock was)."""
    out = tmp_path / "out"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen([sys.executable, "-c", STOPPING, str(out)], env=env,
                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        deadline = time.monotonic() + 120
        while proc.poll() is None and time.monotonic() < deadline:
            if any(p.name.startswith(".vmscap-") for p in tmp_path.iterdir()):
                break
            time.sleep(0.0005)
        time.sleep(delay)
        while proc.poll() is None and time.monotonic() < deadline:
            with contextlib.suppress(ProcessLookupError):
                os.kill(proc.pid, signal.SIGTERM)
            time.sleep(0.0005)
        proc.wait(30)
    finally:
        if proc.poll() is None:
            proc.kill()
    visible = [p for p in _listing(tmp_path) if not any(part.startswith(".") for part in Path(p).parts)]
    assert visible in ([], ["out"], sorted(["out", *(f"out/{n}" for n in NAMES)])), visible
    assert main(["simulate", "--duration", "0.1", "--out", str(out), "--force", "--quiet"]) == 0
    assert [p for p in _listing(tmp_path) if ".vmscap-" in p] == []
