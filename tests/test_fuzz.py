"""Fuzzed inputs: mutated scenario files, sweep files, measurement and trajectory CSVs (planar and
3D), URDFs and file names give a result or vmscap's own one-line error (exit 2 or 3) -- never a
traceback, a hang or a crash. The example counts are bounded for CI; HYPOTHESIS_PROFILE=nightly
runs more."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from conftest import ROOT, SCENARIOS
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from vmscap.cli import main
from vmscap.errors import VmscapError

NIGHTLY = os.environ.get("HYPOTHESIS_PROFILE") == "nightly"
FUZZ = settings(max_examples=2000 if NIGHTLY else 60, deadline=None,
                suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture])

SCENARIO = (SCENARIOS / "thesis_sim1_control.toml").read_text().replace(
    '"../', f'"{ROOT / "models"}/')
URDF = (ROOT / "models" / "vms_planar.urdf").read_text()
CSV = "t,q1,q2\n" + "".join(f"{0.01 * k:.2f},{0.001 * k:.4f},{-0.002 * k:.4f}\n" for k in range(40))

SNIPPETS = ["", "nan", "inf", "-1", "0", "1e309", '"x"', "[1, 2]", "[]", "{}", "true", "[[", "=", "#", "\\",
            "\x00", "é", "9" * 400, "[vms]", "[control]", "mass", "urdf", ",", "\n", "..", "/etc/passwd"]


def mutate(text: str, data) -> str:
    """Replace, delete, duplicate or insert bits of the text."""
    for _ in range(data.draw(st.integers(1, 4))):
        if not text:
            break
        i = data.draw(st.integers(0, len(text) - 1))
        j = min(len(text), i + data.draw(st.integers(0, 12)))
        op = data.draw(st.sampled_from(["replace", "delete", "duplicate", "insert"]))
        piece = data.draw(st.one_of(st.sampled_from(SNIPPETS), st.text(max_size=6)))
        if op == "replace":
            text = text[:i] + piece + text[j:]
        elif op == "delete":
            text = text[:i] + text[j:]
        elif op == "duplicate":
            text = text[:j] + text[i:j] + text[j:]
        else:
            text = text[:i] + piece + text[i:]
    return text


def run_cli(argv, capsys) -> int:
    code = main(argv)
    out, err = capsys.readouterr()
    assert "Traceback" not in err
    assert code in (0, 2, 3), (code, err)
    if code:
        assert len(err.strip().splitlines()) == 1, err
    return code


@contextlib.contextmanager
def mutated_file(data, text: str, name: str):
    """A temporary folder holding `name` with a mutation of `text`; yields (folder, file)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / name
        path.write_text(mutate(text, data), errors="surrogateescape")
        yield Path(folder), path


def parse_or_one_line_error(parse):
    try:
        parse()
    except VmscapError as exc:
        assert len(str(exc).splitlines()) == 1


@FUZZ
@given(data=st.data())
def test_fuzzed_scenarios(data, capsys):
    with mutated_file(data, SCENARIO, "s.toml") as (_, path):
        run_cli(["impact", str(path), "--json"], capsys)


@FUZZ
@given(data=st.data())
def test_fuzzed_measurement_csv(data):
    from vmscap.identify.data import read_csv

    with mutated_file(data, CSV, "d.csv") as (_, path):
        parse_or_one_line_error(lambda: read_csv(path))


@FUZZ
@given(data=st.data())
def test_fuzzed_urdf(data, capsys):
    with mutated_file(data, URDF, "arm.urdf") as (folder, urdf):
        path = folder / "s.toml"
        path.write_text(SCENARIO.replace(str(ROOT / "models" / "vms_planar.urdf"), str(urdf)))
        run_cli(["impact", str(path)], capsys)


@FUZZ
@given(data=st.data())
def test_fuzzed_trajectory_csv(data, tmp_path_factory):
    from vmscap.scenario import Scenario
    from vmscap.trajectory import read_csv

    scenario = Scenario.load()
    with mutated_file(data, _trajectory_text(tmp_path_factory), "t.csv") as (_, path):
        parse_or_one_line_error(lambda: read_csv(path, scenario))


_CACHE = {}


def _trajectory_text(factory) -> str:
    if "t" not in _CACHE:
        from vmscap.scenario import Scenario

        path = factory.mktemp("traj") / "t.csv"
        Scenario.load().simulate(duration=0.5, output_step=0.05).to_csv(path)
        _CACHE["t"] = path.read_text()
    return _CACHE["t"]


SWEEP = (f'scenario = "{SCENARIOS / "thesis_sim1_control.toml"}"\n'
         "[random]\nsamples = 20\nseed = 3\nmass = [1000.0, 5000.0]\nguess_mass = [1500.0, 4500.0]\n"
         'capture = ["weld", "hinge"]\nq2 = 1.2\n[identify]\nmethod = "nonlinear"\nnoise = 0.005\n')
GRID = (f'scenario = "{SCENARIOS / "thesis_sim1_control.toml"}"\n'
        "[grid]\nmass = [2000.0, 3000.0]\nx_O_dot = [0.8, 1.2]\nseed = [0, 1]\ntheta0 = 1.5\n")


@FUZZ
@given(data=st.data(), text=st.sampled_from([SWEEP, GRID]))
def test_fuzzed_sweep_specs(data, text):
    """A sweep file: parsed, its first and last cases made and applied to the scenario, or one line."""
    from vmscap.sweep import _scenario, case_scenario, load_sweep

    with mutated_file(data, text, "sweep.toml") as (_, path):
        def parse():
            sweep = load_sweep(path)
            assert len(sweep.cases) == sweep.count >= 1
            for i in {0, sweep.count - 1}:
                case = sweep.case(i)
                assert set(case) == set(sweep.varied) and sweep.case(i) == case  # the same case twice
                case_scenario(_scenario(str(sweep.scenario)), case)
            sweep.columns
            sweep.fingerprint()

        parse_or_one_line_error(parse)


@FUZZ
@given(data=st.data())
def test_fuzzed_3d_replay_csv(data, tmp_path_factory):
    from vmscap.trajectory import read_csv

    sc, text = _trajectory_3d(tmp_path_factory)
    with mutated_file(data, text, "t3.csv") as (_, path):
        parse_or_one_line_error(lambda: read_csv(path, sc))


@FUZZ
@given(name=st.text(min_size=1, max_size=300))
def test_fuzzed_file_names(name, capsys):
    """Any file name (control characters, separators, 300 characters): one line, exit 2."""
    import vmscap

    folder = Path(vmscap.__file__).resolve().parent.parent / "nowhere-at-all"
    run_cli(["impact", str(folder / name.replace("\x00", ""))], capsys)
    run_cli(["replay", str(folder / name.replace("\x00", "")), "--out", "x.html"], capsys)


def _trajectory_3d(factory):
    if "t3" not in _CACHE:
        import io

        from vmscap.cli import main as cli

        out = factory.mktemp("traj3")
        with contextlib.redirect_stdout(io.StringIO()):
            assert cli(["simulate", str(SCENARIOS / "thesis_sim1_3d.toml"), "--duration", "0.3", "--out", str(out)]) == 0
        from vmscap.scenario import Scenario

        _CACHE["t3"] = (Scenario.load(SCENARIOS / "thesis_sim1_3d.toml"), (out / "trajectory.csv").read_text())
    return _CACHE["t3"]
