"""Fuzzed inputs: mutated scenario files, sweep files, measurement and trajectory CSVs (planar and
3D), URDFs, file names and the Python API's arguments give a result (finite in every number) or
vmscap's own one-line error (exit 2 or 3) -- never a traceback, a hang or a crash. The example
counts are bounded for CI; HYPOTHESIS_PROFILE=nightly runs more."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import pytest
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


# --- the Python API ------------------------------------------------------------------------------

#: Values no argument should take, and some it may: every call gives a result or vmscap's error.
ODD = st.one_of(
    st.none(), st.booleans(), st.sampled_from([float("nan"), float("inf"), -float("inf"), 1e300, -1e300, 0.0, -1.0,
                                               1e-300, 10**5000, -(10**400)]),
    st.integers(-10, 10), st.text(max_size=4), st.just({}), st.just(object()),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=4),
    st.lists(st.lists(st.floats(-2, 2), max_size=3), max_size=3),
)
#: Numbers that keep an accepted call short (a duration of seconds, not of days).
SMALL = st.floats(-0.5, 1.0)


def _finite(value, limits: bool = False) -> None:
    """No NaN anywhere in what the API returned (arrays, numbers, tuples, dataclass fields), and no
    infinity either but in joint limits, where +-inf is the documented "the URDF states none"."""
    import dataclasses

    import numpy as np

    from vmscap.model.limits import JointLimits

    ok = (lambda x: ~np.isnan(x)) if limits else np.isfinite
    if isinstance(value, (float, np.floating)):
        assert ok(value), value
    elif isinstance(value, np.ndarray) and value.dtype.kind in "fc":
        assert np.all(ok(value)), value
    elif isinstance(value, (tuple, list)):
        for item in value:
            _finite(item, limits)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        for f in dataclasses.fields(value):
            if f.name not in ("source", "torques", "spec", "vms", "satellite", "system", "kinematics", "nominal",
                              "_variants", "model", "loop"):
                _finite(getattr(value, f.name), limits or isinstance(value, JointLimits))


def _api_call(call):
    """The call's result, every number in it finite; or vmscap's one-line error."""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            result = call()
        except VmscapError as exc:
            assert len(str(exc).splitlines()) == 1, str(exc)
            return None
    _finite(result)
    return result


@pytest.fixture(scope="module")
def api_scenario():
    from vmscap.scenario import Scenario

    return Scenario.load(SCENARIOS / "thesis_sim1.toml")


def _vector(n):
    return st.one_of(ODD, st.lists(SMALL, min_size=n, max_size=n), st.lists(SMALL, max_size=n + 2))


@FUZZ
@given(data=st.data())
def test_fuzzed_api_arguments(api_scenario, data):
    """Every public entry point of Scenario, BodyInertia and Trajectory with drawn arguments."""
    import numpy as np

    from vmscap.inertia import BodyInertia

    sc = api_scenario
    short = dict(output_step=0.05)
    calls = {
        "run": lambda: sc.run(times=data.draw(st.one_of(ODD, st.lists(SMALL, max_size=5))), control=data.draw(
            st.sampled_from([None, False, True, "x", 3])), budget=data.draw(st.one_of(st.none(), ODD))),
        "simulate": lambda: sc.simulate(duration=data.draw(st.one_of(ODD, st.floats(0.01, 0.3))), **short,
                                        capture=data.draw(st.one_of(st.none(), st.sampled_from(["weld", "hinge", "pinv"]),
                                                                    ODD)),
                                        restitution=data.draw(st.one_of(st.none(), ODD, st.floats(0, 1)))),
        "simulate desired": lambda: sc.simulate(duration=0.1, control=True, desired=data.draw(st.one_of(
            ODD, st.just(lambda t: (np.zeros(2), np.zeros(2), np.zeros(2))), st.just(lambda t: t),
            st.just(lambda t: (np.full(2, np.nan),) * 3)))),
        "impact": lambda: sc.impact(data.draw(st.one_of(st.none(), ODD)), data.draw(st.one_of(st.none(), ODD))),
        "with_satellite": lambda: sc.with_satellite(mass=data.draw(st.one_of(st.none(), ODD, st.floats(100, 1e4))),
                                                    velocity=data.draw(st.one_of(st.none(), _vector(3)))).impact(),
        "with_satellite inertia": lambda: sc.with_satellite(inertia=BodyInertia(
            data.draw(st.one_of(ODD, st.floats(1, 1e4))), data.draw(_vector(3)),
            data.draw(st.one_of(ODD, st.lists(_vector(3), min_size=3, max_size=3))))).impact(),
        "with_control": lambda: sc.with_control(kp=data.draw(st.one_of(st.none(), ODD)),
                                                damping_ratio=data.draw(st.one_of(st.none(), ODD)),
                                                guess_mass=data.draw(st.one_of(st.none(), ODD)),
                                                desired_position=data.draw(st.one_of(st.none(), _vector(2)))),
        "with_simulation": lambda: sc.with_simulation(**{data.draw(st.sampled_from(
            ["duration", "output_step", "rtol", "atol", "integrator", "capture", "restitution", "other"])): data.draw(ODD)}),
        "at_configuration": lambda: sc.at_configuration(data.draw(_vector(5))).impact(),
        "generalized_jacobian": lambda: sc.generalized_jacobian(data.draw(st.one_of(st.none(), _vector(5)))),
        "guessed": lambda: sc.guessed(data.draw(st.one_of(ODD, st.floats(1, 1e4)))),
        "captured": lambda: sc.captured(data.draw(st.one_of(st.none(), ODD))).coordinate_names,
        "controller": lambda: sc.controller(data.draw(st.one_of(ODD, st.just(sc.captured()))), data.draw(
            st.one_of(st.none(), ODD))),
        "scaled_to": lambda: sc.satellite.inertia.scaled_to(data.draw(ODD)),
        "load": lambda: type(sc).load(data.draw(st.one_of(ODD, st.just(SCENARIOS / "thesis_sim2.toml")))),
    }
    name = data.draw(st.sampled_from(sorted(calls)))
    _api_call(calls[name])


@FUZZ
@given(data=st.data())
def test_fuzzed_trajectory_api(api_scenario, data, tmp_path_factory):
    """A trajectory's writers and plots with drawn arguments: a file, or vmscap's error."""
    traj = _CACHE.get("api_traj")
    if traj is None:
        traj = _CACHE["api_traj"] = api_scenario.simulate(duration=0.2, output_step=0.1, control=False)
    folder = tmp_path_factory.mktemp("api")
    target = data.draw(st.one_of(ODD, st.just(folder / "t.csv"), st.just(folder)))
    if isinstance(target, str):  # a drawn name stays inside the test's folder, never "/x" or the checkout
        target = target.replace("/", "_").replace("\\", "_")
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        _api_call(lambda: traj.to_csv(target))
    finally:
        os.chdir(cwd)
    _api_call(lambda: traj.plot(None, **data.draw(st.dictionaries(st.sampled_from(["labels", "title", "other"]), ODD,
                                                                  max_size=1))))
