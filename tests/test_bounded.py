"""Bounded everything: a network peer that never answers, a journal that is no file, a sweep
refused after it took its folder's lock -- each a one-line refusal in bounded time, leaving
nothing behind."""

from __future__ import annotations

import os
import socket
import time

import numpy as np
import pytest
from conftest import SCENARIOS, assert_one_line_error

from vmscap.cli import main
from vmscap.sweep import JOURNAL, LOCK, META, TABLE
from vmscap.sweep_results import OUTPUTS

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
    assert_one_line_error(code, *capsys.readouterr(), [f"--scheduler {address}", "no answer within 3 s"])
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
    finished = {META, JOURNAL, TABLE, *OUTPUTS}  # the table with its summary, figures and Parquet copy
    assert {p.name for p in out.iterdir()} == finished  # no lock left by a run

    journal = out / JOURNAL
    kept = journal.read_bytes()
    for make, word in ((lambda: os.mkfifo(journal), "FIFO"), (lambda: journal.symlink_to("/dev/zero"), "device")):
        journal.unlink()
        make()
        started = time.monotonic()
        code = main(["sweep", str(spec), "--out", str(out), "--workers", "1", "--quiet"])
        assert_one_line_error(code, *capsys.readouterr(), [str(journal), word])
        assert time.monotonic() - started < 30.0
        assert {p.name for p in out.iterdir()} == finished
    journal.unlink()
    journal.write_bytes(kept)

    other = write_spec(tmp_path, "[grid]\nmass = [2600.0]\n", "other.toml")
    code = main(["sweep", str(other), "--out", str(out), "--workers", "1"])
    assert_one_line_error(code, *capsys.readouterr(), ["holds another sweep"])
    assert not (out / LOCK).exists()
    assert journal.read_bytes() == kept  # the earlier sweep's results untouched


FLEXIBLE = (SCENARIOS / "thesis_sim1_flexible.toml").read_text().replace('"../', f'"{SCENARIOS.parent}/')


def flexible_with(tmp_path, line: str):
    """The flexible thesis scenario with one [flexible] key set to `line`."""
    key = line.split(" =")[0]
    lines = [ln for ln in FLEXIBLE.splitlines() if not ln.startswith(key + " ")]
    at = next(n for n, ln in enumerate(lines) if ln.startswith("[flexible]"))
    path = tmp_path / "flexible.toml"
    path.write_text("\n".join([*lines[: at + 1], line, *lines[at + 1:]]) + "\n")
    return path


@pytest.mark.parametrize("line, words", [
    ("linear_density = 1e-300", ["flexible.linear_density = 1e-300", "[1e-06, 100000]"]),  # hung `modes`
    ("linear_density = 1e-12", ["flexible.linear_density = 1e-12"]),  # an internal error after numpy's warnings
    ("linear_density = [53.67, 1e-12]", ["flexible.linear_density[1] = 1e-12"]),
    ("damping_ratio = 1e300", ["flexible.damping_ratio = 1e+300", "[0, 10]"]),
    ("flexural_rigidity = 1e300", ["flexible.flexural_rigidity = 1e+300"]),
    ("flexural_rigidity = 1e-300", ["flexible.flexural_rigidity = 1e-300"]),
    # within the bounds, but not the URDF's link: mode shapes of one beam, masses of another
    ("linear_density = 60.0", ["flexible.linear_density = 60.0", "300 kg over 5.59 m", "53.667"]),
    ("linear_density = [53.67, 40.0]", ["flexible.linear_density[1] = 40.0", "link 2"]),
])
def test_flexible_values_out_of_physics_are_refused(tmp_path, capsys, line, words):
    started = time.monotonic()
    code = main(["modes", str(flexible_with(tmp_path, line))])
    assert_one_line_error(code, *capsys.readouterr(), words)
    assert time.monotonic() - started < 60.0


def test_flexible_values_at_their_bounds_give_the_closed_form(tmp_path, capsys):
    """At the bounds the modes are still the beam's: omega = beta^2 sqrt(EI / rho), eq. (4.56)'s
    roots unchanged by EI (they depend on the tip ratios M, J alone)."""
    import json

    out = {}
    for EI in (1e-6, 1.14e7, 1e14):
        assert main(["modes", str(flexible_with(tmp_path, f"flexural_rigidity = {EI!r}")), "--json"]) == 0
        out[EI] = json.loads(capsys.readouterr().out)["links"]
    for EI, links in out.items():
        for link, reference in zip(links, out[1.14e7]):
            assert link["beta_l"] == pytest.approx(reference["beta_l"], rel=1e-12)
            beta = np.array(link["beta_l"]) / link["length"]
            np.testing.assert_allclose(link["omega"], beta**2 * np.sqrt(EI / 53.67), rtol=1e-12)


def test_the_frequency_equation_s_root_search_is_bounded():
    """Tip ratios beyond floating point (what rho = 1e-300 made) end the search with one line."""
    from vmscap.errors import UserError
    from vmscap.modes import roots

    started = time.monotonic()
    with pytest.raises(UserError, match="no 2 roots in floating point"):
        roots(1e303, 1e303, 2)
    assert time.monotonic() - started < 30.0
    assert roots(0.0, 0.0, 1)[0] == pytest.approx(1.8751040687, rel=1e-9)  # the clamped-free beam's


def test_a_whole_fit_and_a_whole_command_are_capped(tmp_path, capsys, monkeypatch):
    """The caps stop the work with one line saying what ran out and what to reduce (a 20 000 s
    record ran for ten minutes: no cap but each integration's). The caps lowered to 0 s here:
    the first check stops the work, exit 2, nothing written."""
    import vmscap.cli as cli
    import vmscap.identify as identification
    from vmscap import Scenario
    from vmscap.identify import identify, simulate_measurements
    from vmscap.procs import WallTimeExceeded

    sc = Scenario.load(SCENARIOS / "thesis_sim1_control.toml")
    meas = simulate_measurements(sc, guess_mass=2000.0, noise=0.0, seed=1)
    monkeypatch.setattr(identification, "FIT_WALL_S", 0.0)
    started = time.monotonic()
    with pytest.raises(WallTimeExceeded) as info:
        identify(sc, meas, 2000.0, "nonlinear")
    assert time.monotonic() - started < 60.0
    text = str(info.value)
    assert len(text.splitlines()) == 1 and "identify stopped after 0 s" in text and "shorter record" in text, text
    monkeypatch.setattr(identification, "FIT_WALL_S", 300.0)
    assert abs(identify(sc, meas, 2000.0, "nonlinear").mass - 3000.0) < 1.0  # under the cap: the fit is the fit's

    monkeypatch.setattr(cli, "COMMAND_WALL_S", 0.0)
    out = tmp_path / "out"
    code = main(["simulate", str(SCENARIOS / "thesis_sim1_control.toml"), "--duration", "200", "--out", str(out)])
    assert_one_line_error(code, *capsys.readouterr(), ["vmscap simulate stopped after 0 s", "shorter duration"])
    assert not out.exists()
