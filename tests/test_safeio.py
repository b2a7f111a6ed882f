"""Outputs are whole or absent: an error or Ctrl-C during a write leaves no partial file and the
previous result untouched."""

from __future__ import annotations

import pytest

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
