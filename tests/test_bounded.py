"""Bounded everything: a network peer that never answers, a journal that is no file, a sweep
refused after it took its folder's lock -- each a one-line refusal in bounded time, leaving
nothing behind."""

from __future__ import annotations

import os
import socket
import time

import pytest
from conftest import SCENARIOS, assert_one_line_error

from vmscap.cli import main
from vmscap.sweep import JOURNAL, LOCK, META, TABLE

SCENARIO = SCENARIOS / "thesis_sim1_control.toml"


def write_spec(folder, body: str, name="sweep.toml"):
    path = folder / name
    path.write_text(f'scenario = "{SCENARIO}"\n' + body)
    return path


def test_a_scheduler_that_accepts_but_never_answers(tmp_path, capsys, monkeypatch):
    """The kernel completes the TCP connection (the backlog) and nothing ever speaks: the whole
    handshake is under the probe's timeout."""
    pytest.importorskip("distributed")
    import vmscap.sweep as sweep

    monkeypatch.setattr(sweep, "PROBE_S", 1.0)
    server = socket.socket()
    server.bind(("127.0.0.1", 0))
    server.listen(8)  # never accepted, never answered
    address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    try:
        started = time.monotonic()
        code = main(["sweep", str(spec), "--out", str(tmp_path / "out"), "--scheduler", address])
        took = time.monotonic() - started
    finally:
        server.close()
    assert_one_line_error(code, *capsys.readouterr(), [f"--scheduler {address}", "no answer within 1 s"])
    assert took < 15.0, took
    assert not (tmp_path / "out").exists()


def test_a_journal_that_is_not_a_file_and_a_refused_sweep_leave_the_folder_as_it_was(tmp_path, capsys):
    """A resume reads cases.jsonl through the safe reader: a FIFO (which would hang) or a link to
    /dev/zero (read until memory runs out) is a one-line refusal naming it; a refusal after the
    lock was taken (another sweep's folder) leaves no lock file, and a finished sweep none either."""
    spec = write_spec(tmp_path, "[grid]\nmass = [2500.0]\n")
    out = tmp_path / "out"
    assert main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    capsys.readouterr()
    assert {p.name for p in out.iterdir()} == {META, JOURNAL, TABLE}  # no lock left by a run

    journal = out / JOURNAL
    kept = journal.read_bytes()
    for make, word in ((lambda: os.mkfifo(journal), "FIFO"), (lambda: journal.symlink_to("/dev/zero"), "device")):
        journal.unlink()
        make()
        started = time.monotonic()
        code = main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"])
        assert_one_line_error(code, *capsys.readouterr(), [str(journal), word])
        assert time.monotonic() - started < 30.0
        assert {p.name for p in out.iterdir()} == {META, JOURNAL, TABLE}
    journal.unlink()
    journal.write_bytes(kept)

    other = write_spec(tmp_path, "[grid]\nmass = [2600.0]\n", "other.toml")
    code = main(["sweep", str(other), "--out", str(out), "--workers", "1"])
    assert_one_line_error(code, *capsys.readouterr(), ["holds another sweep"])
    assert not (out / LOCK).exists()
    assert journal.read_bytes() == kept  # the earlier sweep's results untouched
