"""Sweeps: many capture cases of one scenario, each an impact, a controlled response and an
identification, written case by case and resumable after any crash.

A sweep file (TOML) names the scenario and what varies, as a grid or a random sample:

    scenario = "../scenarios/thesis_sim1_control.toml"
    [grid]                      # every combination; a value or a list per parameter
    mass = [2000.0, 3000.0, 4000.0]
    guess_mass = [1500.0, 2500.0]
    [identify]
    method = "nonlinear"
    noise = 0.005               # rad; each case's noise seed is its number unless `seed` varies

or `[random]` with `samples`, `seed` and per parameter [low, high] (uniform), a value (fixed) or,
for `capture`, a list to choose from. Parameters (`parameters`): the satellite's mass (its inertia
scaled with it), the controller's guessed mass, the satellite's pre-impact twist components
(`x_O_dot, y_O_dot, theta_O_dot` in the plane; `vx_O ... wz_O` in space, world axes), any joint of
the VMS (the configuration at capture, the satellite placed on the end-effector), the capture
model, the measurement noise and its seed. A 3D scenario sweeps the same way; its `[identify]
parameters` may be "mass" (the default: the mass and the twist) or "inertia" (all ten).

Cases are generated when they run, never all at once (`Sweep.case(i)`): a grid's i-th combination
by its digits, a random case from its own generator seeded with (seed, i), so that 10^7 cases start
at once in constant memory and a resumed sweep sees the very cases it began.

The output folder holds `sweep.json` (what the sweep is), `cases.jsonl` (one line per finished
case, written by the parent alone and flushed as each case ends), `.lock` (held by the sweep
running there: a second one is refused) and, when every case is done, `sweep.csv` with its summary,
figures and Parquet copy (`sweep_results`). Started again
on the same folder, a sweep reads the finished cases (`read_journal`: the first complete line of a
case that is this sweep's case counts, the same rule for the resume and for the table), and runs
only the rest: killed at any point, it loses no case and repeats none.

A case that fails -- a vmscap error, any other exception, or its worker process dying -- is a row
of the table with the error's type and message in `status`; the sweep goes on.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import math
import os
import stat
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from functools import partial
from pathlib import Path
from typing import Any

import numpy as np

from . import sweep_results
from .config import as_choice, as_float, check_simulation_value, read_toml, resolve_file
from .errors import ScenarioError, UserError, one_line
from .identify import METHODS, identify
from .identify.data import controller_with_guess, default_channels, measure
from .identify.nonlinear import run_budget
from .paths import user_roots, using_roots
from .safeio import atomic_path, atomic_write, make_folder, output_set, read_input, shown
from .scenario import Scenario
from .simulate import time_grid

#: What every sweep may vary; the scenario adds its velocity components and its joints (`parameters`).
COMMON = ("mass", "guess_mass", "capture", "noise", "seed")
TABLE, JOURNAL, META, LOCK = "sweep.csv", "cases.jsonl", "sweep.json", ".lock"
#: The case generator's version, part of the fingerprint: a folder begun by another generator is
#: another sweep.
GENERATOR = 2
#: A status or warning longer than this is cut (one line of the table stays readable).
TEXT_LIMIT = 300
#: Cases a worker runs together (their fits' simulations batched, `identify.together`): enough
#: for a batch to pay Python's overhead once for many, few enough that a killed worker loses
#: little and the journal keeps pace.
CHUNK = 16


def parameters(scenario) -> tuple[str, ...]:
    """What a sweep of this scenario may vary, in the table's order."""
    joints = tuple(n for n in scenario.vms.velocity_names if n in scenario.vms.joint_names)
    return (*COMMON[:2], *scenario.satellite_velocity_names, *joints, *COMMON[2:])


def metrics(scenario) -> tuple[str, ...]:
    """Columns of the table after the case's parameters: every estimate with its standard
    deviation, and for each velocity component whether the data determine it at all."""
    velocity = [f"{c}_{k}" for c in scenario.satellite_velocity_names for k in ("estimate", "std", "observable")]
    return ("status", "energy_loss", "impulse", "peak_deviation", "final_error", "mass_estimate", "mass_std",
            "mass_error", *velocity, "warnings", "wall_s")


class Cases(Sequence):
    """The cases of a sweep, each made when asked for."""

    def __init__(self, sweep: "Sweep"):
        self._sweep = sweep

    def __len__(self) -> int:
        return self._sweep.count

    def __getitem__(self, i):
        if isinstance(i, slice):
            return [self._sweep.case(k) for k in range(*i.indices(len(self)))]
        if i < 0:
            i += len(self)
        if not 0 <= i < len(self):
            raise IndexError(i)
        return self._sweep.case(i)

    def __eq__(self, other):
        return isinstance(other, Cases) and self._sweep.definition == other._sweep.definition


@dataclass(frozen=True)
class Sweep:
    path: Path
    scenario: Path
    kind: str  # "grid" or "random"
    # per varied parameter, in the file's order: (name, values) for a grid; (name, "uniform",
    # (low, high)), (name, "choice", values) or (name, "fixed", value) for a random sample
    definition: tuple
    count: int
    seed: int = 0
    method: str = "nonlinear"
    noise: float = 0.0
    parameters: tuple[str, ...] = ()  # what the scenario lets vary, in the table's order
    metrics: tuple[str, ...] = ()
    fit: str = "mass"  # what the nonlinear fit seeks: "mass" or (3D) "inertia"

    @property
    def varied(self) -> tuple[str, ...]:
        return tuple(d[0] for d in self.definition)

    @property
    def cases(self) -> Cases:
        return Cases(self)

    def case(self, i: int) -> dict:
        """The parameters of case i (0 <= i < count)."""
        if self.kind == "grid":
            out = {}
            for name, values in reversed(self.definition):  # the last parameter varies fastest
                i, k = divmod(i, len(values))
                out[name] = values[k]
            return {name: out[name] for name in self.varied}
        rng = np.random.default_rng([self.seed, i])
        out = {}
        for name, how, what in self.definition:
            if how == "uniform":
                out[name] = float(rng.uniform(*what))
            elif how == "choice":
                out[name] = what[int(rng.integers(0, len(what)))]
            else:
                out[name] = what
        return out

    @property
    def columns(self) -> tuple[str, ...]:
        return ("case", *(p for p in self.parameters if p in self.varied), *self.metrics)

    def fingerprint(self) -> str:
        """What decides the results: the cases' definition, the settings, the scenario file's text."""
        text = json.dumps({"generator": GENERATOR, "kind": self.kind, "definition": self.definition,
                           "count": self.count, "seed": self.seed, "method": self.method, "noise": self.noise,
                           "fit": self.fit,
                           "scenario": read_input(self.scenario, "scenario")}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _check_value(path, key: str, name: str, value, planar: bool = True):
    if name == "capture":
        return check_simulation_value(path, "capture", value, key, planar)
    if name == "seed":
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ScenarioError(path, key, "expected an integer >= 0", value)
        return value
    if name in ("mass", "guess_mass"):
        return as_float(path, key, value, positive=True)
    if name == "noise":
        return as_float(path, key, value, nonnegative=True)
    return as_float(path, key, value)


def load_sweep(path: str | Path) -> Sweep:
    """Parse and check a sweep file; every error names the file, the key and the value."""
    path = Path(path)
    data = read_toml(path, "sweep")
    unknown = set(data) - {"scenario", "grid", "random", "identify"}
    if unknown:
        key = sorted(unknown)[0]
        raise ScenarioError(path, key, "unknown key; expected scenario, [grid] or [random], [identify]", data[key])
    if "scenario" not in data:
        raise ScenarioError(path, "scenario", "missing: the scenario file the sweep varies")
    scenario = resolve_file(path, "scenario", data["scenario"])
    if ("grid" in data) == ("random" in data):
        raise ScenarioError(path, None, "expected exactly one of [grid] and [random]")
    identify_ = data.get("identify", {})
    if not isinstance(identify_, dict) or set(identify_) - {"method", "noise", "parameters"}:
        raise ScenarioError(path, "identify", "expected a table with method, noise and parameters", identify_)
    base = Scenario.load(scenario)
    if base.spec.control is None:
        raise ScenarioError(path, "scenario", f"{scenario.name} has no [control] table: a sweep identifies the "
                            "satellite after a controlled capture", data["scenario"])
    planar = base.kinematics.planar
    method = as_choice(path, "identify.method", identify_.get("method", "nonlinear"),
                       METHODS if planar else ("nonlinear",))
    noise = as_float(path, "identify.noise", identify_.get("noise", 0.0), nonnegative=True)
    fit = as_choice(path, "identify.parameters", identify_.get("parameters", "mass"),
                    ("mass",) if planar else ("mass", "inertia"))
    names = parameters(base)
    if "grid" in data:
        definition, count, seed = _grid(path, data["grid"], names, planar), None, 0
        count = math.prod(len(values) for _, values in definition)
        kind = "grid"
    else:
        definition, count, seed = _random(path, data["random"], names, planar)
        kind = "random"
    sweep = Sweep(path, scenario, kind, definition, count, seed, method, noise, names, metrics(base), fit)
    case_scenario(base, sweep.case(0))  # a bad combination fails here, before any worker starts
    return sweep


def _table(path, name: str, table) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(path, name, "expected a table", table)
    return table


def _grid(path, table, names, planar) -> tuple:
    table = _table(path, "grid", table)
    out = []
    for name, value in table.items():
        if name not in names:
            raise ScenarioError(path, f"grid.{name}", "unknown parameter; expected one of " + ", ".join(names))
        items = value if isinstance(value, list) else [value]
        if not items:
            raise ScenarioError(path, f"grid.{name}", "expected a value or a non-empty list", value)
        out.append((name, tuple(_check_value(path, f"grid.{name}", name, v, planar) for v in items)))
    if not out:
        raise ScenarioError(path, "grid", "varies nothing: give at least one parameter")
    return tuple(out)


def _random(path, table, names, planar) -> tuple[tuple, int, int]:
    table = dict(_table(path, "random", table))
    samples = table.pop("samples", None)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ScenarioError(path, "random.samples", "expected an integer >= 1", samples)
    seed = table.pop("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(path, "random.seed", "expected an integer >= 0", seed)
    if not table:
        raise ScenarioError(path, "random", "varies nothing: give at least one parameter")
    out = []
    for name, value in table.items():
        key = f"random.{name}"
        if name not in names:
            raise ScenarioError(path, key, "unknown parameter; expected one of " + ", ".join(names))
        if name == "capture":
            choices = [_check_value(path, key, name, v, planar) for v in (value if isinstance(value, list) else [value])]
            if not choices:
                raise ScenarioError(path, key, "expected a capture model or a non-empty list", value)
            out.append((name, "choice", tuple(choices)))
        elif name == "seed":
            raise ScenarioError(path, key, "the noise seed of a random sweep is each case's number", value)
        elif isinstance(value, list):
            if len(value) != 2:
                raise ScenarioError(path, key, "expected [low, high] or one value", value)
            low, high = (_check_value(path, key, name, v, planar) for v in value)
            if not low < high:
                raise ScenarioError(path, key, "expected low < high", value)
            out.append((name, "uniform", (low, high)))
        else:
            out.append((name, "fixed", _check_value(path, key, name, value, planar)))
    return tuple(out), samples, seed


# --- one case -----------------------------------------------------------------------------------

_SCENARIOS: dict = {}


def _scenario(path: str):
    if path not in _SCENARIOS:
        _SCENARIOS[path] = Scenario.load(path)
    return _SCENARIOS[path]


def single_threaded() -> None:
    """A worker's initializer: its Pinocchio batches use one thread (the sweep's parallelism is
    its workers)."""
    os.environ["VMSCAP_THREADS"] = "1"


def case_scenario(base, case: dict):
    """The scenario of one case: the base with the case's configuration, capture and satellite."""
    sc = base
    vms = base.vms
    joints = [k for k in case if k in vms.joint_names]
    if joints:
        q = base.p0.copy()
        for k in joints:
            q[vms.joint_index(k)[0]] = case[k]
        sc = sc.at_configuration(q)
    if "capture" in case:
        sc = sc.with_simulation(capture=case["capture"])
    velocity = None
    components = base.satellite_velocity_names
    if any(k in case for k in components):
        velocity = [case.get(k, float(x)) for k, x in zip(components, sc.satellite_twist)]
    return sc.with_satellite(mass=case.get("mass"), velocity=velocity)


def failure(exc: BaseException) -> str:
    """A failed case's status: the error's type and its message, on one line."""
    text = one_line(f"{type(exc).__name__}: {exc}")
    return text if len(text) <= TEXT_LIMIT else text[:TEXT_LIMIT - 3] + "..."


def run_case(scenario_path: str, index: int, case: dict, method: str, noise: float, fit: str = "mass",
             roots=()) -> dict:
    """Impact, 10 s of controlled response, identification of one case: a row of the table.

    Any exception is the case's result (its `status`), not the sweep's end; the warnings it
    raised ride along in `warnings` (the parent summarises them, nothing is printed here).
    `roots`: the folders the user allowed (`--allow-path`), for a worker that did not inherit them."""
    return next(run_cases_together(scenario_path, [(index, case)], method, noise, fit, roots))


def run_chunk(scenario_path: str, items, method: str, noise: float, fit: str = "mass", roots=()) -> list[dict]:
    """`run_cases_together`'s rows as one list (a Dask task returns once)."""
    return list(run_cases_together(scenario_path, items, method, noise, fit, roots))


def run_cases_together(scenario_path: str, items, method: str, noise: float, fit: str = "mass", roots=()):
    """`run_case` of each (index, case), their identifications run together: each fit in a thread
    of its own, their simulations gathered into batches (`identify.together`); yields each row as
    its case ends. A row's `wall_s` is its own simulation's time plus the identifications' wall
    time until it ended, shared among the cases identified together."""
    from .identify.together import together

    with using_roots(roots):
        base = _scenario(scenario_path)
        cases = []
        for index, case in items:  # the measured motion of each case, case by case
            start = time.perf_counter()
            row, values = {"case": index, **case}, dict.fromkeys(metrics(base))
            with _warnings_of({0}) as heard:
                try:
                    fitting = _measure_case(base, case, index, noise, values)
                except Exception as exc:  # noqa: BLE001 - a case that fails is a result too: the table says why
                    values["status"], fitting = failure(exc), None
            cases.append((row, values, fitting, heard[0], time.perf_counter() - start))
        for row, values, fitting, caught, wall in cases:
            if fitting is None:
                yield _row(row, values, caught, wall)
        tasks = [(i, fitting) for i, (_, _, fitting, _, _) in enumerate(cases) if fitting is not None]
        start = time.perf_counter()
        with _warnings_of(range(len(tasks))) as heard:
            for k, ok, value in together([_heard_as(k, partial(_identify_case, *fitting, method, fit))
                                          for k, (_, fitting) in enumerate(tasks)]):
                row, values, _, caught, wall = cases[tasks[k][0]]
                if ok:
                    values.update(value)
                else:
                    values["status"] = failure(value)
                yield _row(row, values, caught + heard[k], wall + (time.perf_counter() - start) / len(tasks))


def _row(row: dict, values: dict, caught, wall: float) -> dict:
    values["warnings"] = list(dict.fromkeys(_warning_text(w) for w in caught))[:10] or None
    values["wall_s"] = wall
    return {**row, **values}


_thread_slot: dict[int, int] = {}  # thread -> the warnings list it records into (`_warnings_of`)


def _heard_as(slot: int, task):
    """The task, its thread's warnings recorded in `slot` of the enclosing `_warnings_of`."""
    import threading

    def run():
        _thread_slot[threading.get_ident()] = slot
        try:
            return task()
        finally:
            _thread_slot.pop(threading.get_ident(), None)

    return run


@contextlib.contextmanager
def _warnings_of(slots):
    """Record warnings per slot, by the thread that raised them (`warnings.catch_warnings`
    alone is one list for every thread); this thread's go to slot 0."""
    import threading

    heard: dict[int, list] = {k: [] for k in slots}
    with warnings.catch_warnings():
        warnings.simplefilter("always")

        def record(message, category, filename, lineno, file=None, line=None):
            slot = _thread_slot.get(threading.get_ident(), 0)
            heard.setdefault(slot, []).append(warnings.WarningMessage(message, category, filename, lineno, file, line))

        warnings.showwarning = record
        yield heard


def _warning_text(w) -> str:
    text = one_line(f"{w.category.__name__}: {w.message}")
    return text if len(text) <= TEXT_LIMIT else text[:TEXT_LIMIT - 3] + "..."


def _measure_case(base, case, index, noise, values) -> tuple[Scenario, Scenario, Any, float]:
    """The case's impact, response and measurements (in `values`); what its identification takes."""
    sc = case_scenario(base, case)
    guess = case.get("guess_mass") or (sc.spec.control and sc.spec.control.guess_mass) or sc.satellite.mass
    control = controller_with_guess(sc, guess, key="guess_mass")
    sim = sc.spec.simulation
    samples = len(time_grid(sim.duration, sim.output_step))
    # a closed loop that runs away (a hinged satellite whirling up under a guess above the truth)
    # is told within the fit's budget, not the general one: a sweep meets such cases by the dozen
    hit, dynamics, loop, t, Q, V = sc.run(control=control, budget=run_budget(samples, sc.spec.flexible is None))
    values.update(energy_loss=hit.energy_loss, impulse=float(np.linalg.norm(hit.impulse)))
    r = [dynamics.joint_index(a)[0] for a in loop.actuated]
    error = Q[:, r] - loop.law.desired(0.0)[0]
    values.update(peak_deviation=float(np.max(np.abs(error))), final_error=float(np.linalg.norm(error[-1])))
    meas = measure(sc, dynamics, t, Q, V, default_channels(sc, control), case.get("noise", noise),
                   case.get("seed", index))
    return base, sc, meas, guess


def _identify_case(base, sc, meas, guess, method, fit) -> dict:
    est = identify(sc, meas, guess, method, parameters=fit)
    values = dict(status="ok", mass_estimate=float(est.mass),
                  mass_std=None if est.mass_std is None else float(est.mass_std),
                  mass_error=float((est.mass - sc.satellite.mass) / sc.satellite.mass))
    for name, value, std in zip(base.satellite_velocity_names, est.velocity.values, est.velocity.std):
        values[f"{name}_estimate"] = None if value is None else float(value)
        values[f"{name}_std"] = None if std is None else float(std)
        values[f"{name}_observable"] = bool(est.velocity.observable.get(name, value is not None))
    return values


# --- the folder: lock, journal, table ------------------------------------------------------------


@contextlib.contextmanager
def locked(out: Path):
    """Hold the sweep folder `out` exclusively (flock on `out/.lock`, which holds our pid): a second
    sweep on it is refused, naming the holder. Yields the folders this call created."""
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {shown(out)}: exists and is not a folder")
    created = make_folder(out)
    try:
        # O_NOFOLLOW: a link planted in the folder does not make us truncate the file it points at
        fd = os.open(out / LOCK, os.O_RDWR | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW | os.O_NONBLOCK, 0o644)
    except OSError as exc:
        raise UserError(f"--out {shown(out)}: cannot write its {LOCK} ({exc.strerror})") from None
    if not stat.S_ISREG(os.fstat(fd).st_mode):
        os.close(fd)
        raise UserError(f"--out {shown(out)}: its {LOCK} is not a regular file")
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            holder = os.pread(fd, 32, 0).decode("ascii", "replace").strip() or "unknown"
            raise UserError(f"--out {shown(out)}: another sweep (pid {holder}) is running in this folder; "
                            "wait for it or use another --out") from None
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"{os.getpid()}\n".encode(), 0)
        yield created
    finally:
        os.close(fd)


def read_journal(sweep: Sweep, out: Path) -> tuple[dict[int, dict], bool]:
    """The finished cases in `out/cases.jsonl` (case -> row) and whether the file holds anything
    else. The one rule, for the resume and the table alike: a case's first complete line counts if
    it is a row of this sweep's case (its parameters are that case's); every other line -- a
    second row of a case, a line a kill cut short, a row of a case this sweep does not have -- is
    dropped, and its case, if it has none yet, runs again."""
    path = out / JOURNAL
    done: dict[int, dict] = {}
    if not path.exists():
        return done, False
    dirty = False
    with open(path, "rb") as fh:
        for raw in fh:
            try:
                row = json.loads(raw) if raw.endswith(b"\n") else None
            except (json.JSONDecodeError, UnicodeDecodeError):
                row = None
            i = row.get("case") if isinstance(row, dict) else None
            if (isinstance(row, dict) and isinstance(i, int) and not isinstance(i, bool) and 0 <= i < sweep.count
                    and i not in done and all(row.get(k) == v for k, v in sweep.case(i).items())):
                done[i] = row
            else:
                dirty = True
    return done, dirty


def _rewrite_journal(out: Path, done: dict[int, dict]) -> None:
    with atomic_path(out / JOURNAL) as tmp, open(tmp, "w") as fh:
        for i in sorted(done):
            fh.write(json.dumps(done[i]) + "\n")


def prepare(sweep: Sweep, out: Path, force: bool) -> tuple[dict[int, dict], bool]:
    """The finished cases in `out` (case -> row), after checking that `out` holds this sweep (the
    caller holds its lock), and whether this call began the folder's sweep (wrote sweep.json)."""
    meta_path = out / META
    meta = {"sweep": str(sweep.path), "scenario": str(sweep.scenario), "cases": sweep.count,
            "fingerprint": sweep.fingerprint()}
    began = force or not meta_path.exists()
    if not began:
        try:
            old = json.loads(read_input(meta_path, "sweep"))
        except (UserError, json.JSONDecodeError):
            raise UserError(f"{shown(meta_path)}: unreadable; remove {shown(out)} or pass --force") from None
        if not isinstance(old, dict) or old.get("fingerprint") != meta["fingerprint"]:
            other = old.get("sweep") if isinstance(old, dict) else None
            raise UserError(f"{shown(out)}: holds another sweep ({one_line(other)}, or the files changed since); "
                            "use another --out, or --force to start again")
    else:
        for name in (JOURNAL, TABLE):
            (out / name).unlink(missing_ok=True)
        atomic_write(meta_path, json.dumps(meta, indent=1) + "\n")
    done, dirty = read_journal(sweep, out)
    if dirty:
        _rewrite_journal(out, done)
    return done, began


def write_table(sweep: Sweep, out: Path, rows: dict[int, dict]) -> Path:
    columns = sweep.columns
    with atomic_path(out / TABLE) as tmp, open(tmp, "w") as fh:
        fh.write(",".join(columns) + "\n")
        for i in sorted(rows):
            fh.write(",".join(_cell(rows[i].get(c)) for c in columns) + "\n")
    return out / TABLE


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, list):
        value = "; ".join(map(str, value))
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    text = one_line(value)
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"') else text


def _failed_row(sweep: Sweep, i: int, exc: BaseException) -> dict:
    return {"case": i, **sweep.case(i), **dict.fromkeys(sweep.metrics), "status": failure(exc)}


# --- running ------------------------------------------------------------------------------------


def run(sweep: Sweep, out: Path, workers: int = 1, scheduler: str | None = None, force: bool = False,
        progress=None) -> dict:
    """Run every case not yet in `out`; returns a summary (with `warnings`: message -> the cases
    that raised it, this run's). progress(n) hears n more cases done.

    Nothing is created before the sweep can run (the scheduler reached, the folder locked and
    holding this sweep); a sweep that stops before its first case leaves nothing it made."""
    client = connect(scheduler) if scheduler else None
    try:
        with locked(out) as created:
            began = False
            try:
                done, began = prepare(sweep, out, force)
                summary = _run(sweep, out, done, workers, client, progress, user_roots())
            except BaseException:
                if began and _no_case(out):
                    _undo(out, created)
                raise
    finally:
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()
    return summary


def _no_case(out: Path) -> bool:
    try:
        return (out / JOURNAL).stat().st_size == 0
    except FileNotFoundError:
        return True


def _undo(out: Path, created) -> None:
    """Remove what a sweep that ran no case made: its sweep.json and empty journal, and the folder
    if this run created it (the lock file goes with the folder only: another sweep may have it open)."""
    for name in (META, JOURNAL):
        (out / name).unlink(missing_ok=True)
    if created:
        (out / LOCK).unlink(missing_ok=True)
        for folder in created:
            with contextlib.suppress(OSError):
                folder.rmdir()


def _run(sweep, out, done, workers, client, progress, roots) -> dict:
    ran = 0
    total = sweep.count
    todo = total - len(done)
    if progress and done:
        progress(len(done))
    heard: dict[str, list[int]] = {}
    start = time.perf_counter()
    fd = os.open(out / JOURNAL, os.O_WRONLY | os.O_APPEND | os.O_CREAT | os.O_CLOEXEC | os.O_NOFOLLOW, 0o644)
    with open(fd, "a") as journal:
        for row in _execute(sweep, done, workers, client, roots):
            journal.write(json.dumps(row) + "\n")  # one write of one line: a kill cuts at most this one
            journal.flush()
            done[row["case"]] = row
            ran += 1
            for text in row.get("warnings") or ():
                heard.setdefault(text, []).append(row["case"])
            if progress:
                progress(1)
    with output_set() as files:  # the table, its summary, figures and Parquet copy appear together
        stage = files.folder(out)
        write_table(sweep, stage, done)
        outcome = sweep_results.write(sweep, stage, done)
    return {"cases": total, "ran": ran, "resumed": total - todo, "failed": outcome["failed"],
            "failures": outcome["failures"], "poor_fits": outcome["poor_fits"],
            "wall_s": time.perf_counter() - start, "table": str(out / TABLE),
            "files": [str(out / name) for name in (TABLE, *sweep_results.OUTPUTS)], "warnings": heard}


def _todo(sweep: Sweep, done):
    return ((i, sweep.case(i)) for i in range(sweep.count) if i not in done)


def _execute(sweep: Sweep, done, workers: int, client, roots):
    """Rows of finished cases as they come: from this process, a worker pool or a Dask cluster."""
    args = (str(sweep.scenario), sweep.method, sweep.noise, sweep.fit)
    roots = tuple(map(str, roots))
    todo = _todo(sweep, done)
    if client is not None:
        yield from _dask(client, sweep, todo, args, roots, done)
    elif workers <= 1:
        for chunk in _chunks(todo, _chunk_size(sweep, done, 1)):
            yield from run_cases_together(args[0], chunk, *args[1:], roots)
    else:
        from .workers import Pool

        chunks: dict = {}
        seen: set = set()  # a chunk run again after its worker died repeats the cases it had finished

        def tasks():
            for k, chunk in enumerate(_chunks(todo, _chunk_size(sweep, done, workers))):
                chunks[k] = chunk
                yield k, run_cases_together, (args[0], chunk, *args[1:], roots)

        with Pool(workers, initializer=single_threaded) as pool:
            for k, ok, value in pool.run(tasks()):
                if ok is None:  # one case of the chunk, as it ends
                    if value["case"] not in seen:
                        seen.add(value["case"])
                        yield value
                    continue
                chunk = chunks.pop(k)
                if not ok:
                    yield from (_failed_row(sweep, i, value) for i, _ in chunk if i not in seen)
                seen.difference_update(i for i, _ in chunk)


def _chunk_size(sweep: Sweep, done, workers: int) -> int:
    """Cases per chunk: up to CHUNK, and at least two chunks per worker (none idles on a short sweep)."""
    return max(1, min(CHUNK, math.ceil((sweep.count - len(done)) / (2 * workers))))


def _chunks(items, size: int):
    """Lists of up to `size` consecutive items, drawn as they are needed."""
    chunk = []
    for item in items:
        chunk.append(item)
        if len(chunk) == size:
            yield chunk
            chunk = []
    if chunk:
        yield chunk


def connect(address: str):
    """A Dask client of the cluster at `address`; anything that goes wrong reaching it (refused,
    timed out, not a Dask scheduler, a malformed address) is a one-line user error. The address is
    probed first (`_probe`): a `Client` that fails half-built lingers until exit, when its cleanup
    waits 10 s and prints a traceback."""
    try:
        from distributed import Client
    except ImportError:
        raise UserError("--scheduler needs Dask's distributed package: pip install 'vmscap[dask]'") from None
    if not address.isprintable() or len(address) > 500:
        raise UserError(f"--scheduler {one_line(address)[:80]}: not an address such as tcp://host:8786")
    import asyncio

    try:
        asyncio.run(_probe(address))
        return Client(address, timeout="5s", set_as_default=False)
    except Exception as exc:  # noqa: BLE001 - e.g. a MemoryError reading a non-Dask server's bytes as a length
        raise UserError(f"--scheduler {address}: cannot connect ({failure(exc)[:200]})") from None


#: How long the probe of a scheduler may take, seconds.
PROBE_S = 5.0


async def _probe(address: str) -> None:
    """Ask the server at `address` who it is, over Dask's own protocol: a Dask scheduler says so."""
    import asyncio

    from distributed.comm import connect as comm_connect

    comm = await comm_connect(address, timeout=PROBE_S)
    try:
        await comm.write({"op": "identity", "reply": True})
        reply = await asyncio.wait_for(comm.read(), PROBE_S)
    finally:
        await comm.close()
    if not isinstance(reply, dict) or reply.get("type") != "Scheduler":
        raise ValueError(f"not a Dask scheduler (it answers {str(reply)[:60]!r})")


def _dask(client, sweep: Sweep, todo, args, roots, done):
    """Chunks of cases (`run_chunk`) on a Dask cluster, a bounded window of them in flight; a
    chunk's rows come when it ends."""
    from distributed import as_completed

    nthreads = max(1, sum(client.nthreads().values()))
    futures = as_completed(loop=client.loop)
    keys: dict = {}
    chunks = _chunks(todo, _chunk_size(sweep, done, nthreads))

    def submit():
        chunk = next(chunks, None)
        if chunk is None:
            return
        future = client.submit(run_chunk, args[0], chunk, *args[1:], roots, pure=False)
        keys[future] = chunk
        futures.add(future)

    for _ in range(2 * nthreads):  # a bounded window in flight, not the whole sweep
        submit()
    try:
        for future in futures:
            chunk = keys.pop(future)
            try:
                rows = future.result()
            except Exception as exc:  # noqa: BLE001 - e.g. KilledWorker: the cases' rows say so
                rows = [_failed_row(sweep, i, exc) for i, _ in chunk]
            yield from rows
            submit()
    finally:
        for future in keys:
            future.cancel()
