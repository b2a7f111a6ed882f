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
for `capture`, a list to choose from. Parameters: see PARAMETERS.

The output folder holds `sweep.json` (what the sweep is), `cases.jsonl` (one line per finished
case, appended and flushed as each one ends) and, when every case is done, `sweep.csv`. Started
again on the same folder, a sweep reads the finished cases, drops a line a kill cut short, and
runs only the rest: killed at any point, it loses no case and repeats none.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import CAPTURE_MODELS, as_choice, as_float, read_toml, resolve_file
from .errors import ScenarioError, UserError, VmscapError
from .safeio import atomic_write

#: What a sweep may vary: the satellite (mass, pre-impact velocity), the controller's guessed
#: mass, the arm's configuration at capture, the capture model, the measurement noise and its seed.
PARAMETERS = ("mass", "guess_mass", "x_O_dot", "y_O_dot", "theta_O_dot", "theta0", "q1", "q2", "capture",
              "noise", "seed")
VELOCITY = ("x_O_dot", "y_O_dot", "theta_O_dot")
CONFIGURATION = ("theta0", "q1", "q2")
#: Columns of the table after the case's parameters.
METRICS = ("status", "energy_loss", "impulse", "peak_deviation", "final_error", "mass_estimate", "mass_std",
           "mass_error", "x_O_dot_estimate", "y_O_dot_estimate", "theta_O_dot_estimate", "wall_s")
TABLE, JOURNAL, META = "sweep.csv", "cases.jsonl", "sweep.json"


@dataclass(frozen=True)
class Sweep:
    path: Path
    scenario: Path
    cases: tuple[dict, ...]  # parameters of each case, in order
    method: str = "nonlinear"
    noise: float = 0.0

    @property
    def columns(self) -> tuple[str, ...]:
        varied = [p for p in PARAMETERS if any(p in c for c in self.cases)]
        return ("case", *varied, *METRICS)

    def fingerprint(self) -> str:
        """What decides the results: the cases, the settings and the scenario file's text."""
        text = json.dumps({"cases": self.cases, "method": self.method, "noise": self.noise,
                           "scenario": self.scenario.read_text()}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()


def _check_value(path, key: str, name: str, value):
    if name == "capture":
        return as_choice(path, key, value, CAPTURE_MODELS)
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
    data = read_toml(path)
    unknown = set(data) - {"scenario", "grid", "random", "identify"}
    if unknown:
        key = sorted(unknown)[0]
        raise ScenarioError(path, key, "unknown key; expected scenario, [grid] or [random], [identify]", data[key])
    if "scenario" not in data:
        raise ScenarioError(path, "scenario", "missing: the scenario file the sweep varies")
    scenario = resolve_file(path, "scenario", data["scenario"])
    if ("grid" in data) == ("random" in data):
        raise ScenarioError(path, None, "expected exactly one of [grid] and [random]")
    identify = data.get("identify", {})
    if not isinstance(identify, dict) or set(identify) - {"method", "noise"}:
        raise ScenarioError(path, "identify", "expected a table with method and noise", identify)
    from .identify import METHODS

    method = as_choice(path, "identify.method", identify.get("method", "nonlinear"), METHODS)
    noise = as_float(path, "identify.noise", identify.get("noise", 0.0), nonnegative=True)
    cases = _grid(path, data["grid"]) if "grid" in data else _random(path, data["random"])
    return Sweep(path, scenario, tuple(cases), method, noise)


def _table(path, name: str, table) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(path, name, "expected a table", table)
    return table


def _grid(path, table) -> list[dict]:
    table = _table(path, "grid", table)
    values = {}
    for name, value in table.items():
        if name not in PARAMETERS:
            raise ScenarioError(path, f"grid.{name}", "unknown parameter; expected one of " + ", ".join(PARAMETERS))
        items = value if isinstance(value, list) else [value]
        if not items:
            raise ScenarioError(path, f"grid.{name}", "expected a value or a non-empty list", value)
        values[name] = [_check_value(path, f"grid.{name}", name, v) for v in items]
    if not values:
        raise ScenarioError(path, "grid", "varies nothing: give at least one parameter")
    names = list(values)
    return [dict(zip(names, combo)) for combo in itertools.product(*(values[n] for n in names))]


def _random(path, table) -> list[dict]:
    table = dict(_table(path, "random", table))
    samples = table.pop("samples", None)
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ScenarioError(path, "random.samples", "expected an integer >= 1", samples)
    seed = table.pop("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ScenarioError(path, "random.seed", "expected an integer >= 0", seed)
    if not table:
        raise ScenarioError(path, "random", "varies nothing: give at least one parameter")
    rng = np.random.default_rng(seed)
    draws = {}
    for name, value in table.items():
        key = f"random.{name}"
        if name not in PARAMETERS:
            raise ScenarioError(path, key, "unknown parameter; expected one of " + ", ".join(PARAMETERS))
        if name == "capture":
            choices = [_check_value(path, key, name, v) for v in (value if isinstance(value, list) else [value])]
            draws[name] = [choices[i] for i in rng.integers(0, len(choices), samples)]
        elif name == "seed":
            raise ScenarioError(path, key, "the noise seed of a random sweep is each case's number", value)
        elif isinstance(value, list):
            if len(value) != 2:
                raise ScenarioError(path, key, "expected [low, high] or one value", value)
            low, high = (_check_value(path, key, name, v) for v in value)
            if not low < high:
                raise ScenarioError(path, key, "expected low < high", value)
            draws[name] = rng.uniform(low, high, samples).tolist()
        else:
            draws[name] = [_check_value(path, key, name, value)] * samples
    return [{n: draws[n][i] for n in draws} for i in range(samples)]


# --- one case -----------------------------------------------------------------------------------

_SCENARIOS: dict = {}


def _scenario(path: str):
    from . import engine
    from .scenario import Scenario

    engine.THREADS = 1  # the sweep's parallelism is its workers
    if path not in _SCENARIOS:
        _SCENARIOS[path] = Scenario.load(path)
    return _SCENARIOS[path]


def case_scenario(base, case: dict):
    """The scenario of one case: the base with the case's configuration, capture and satellite."""
    sc = base
    if any(k in case for k in CONFIGURATION):
        p = base.p0.copy()
        names = base.vms.coordinate_names
        for k in CONFIGURATION:
            if k in case:
                p[names.index(k)] = case[k]
        sc = sc.at_configuration(p)
    if "capture" in case:
        sc = sc.with_simulation(capture=case["capture"])
    velocity = None
    if any(k in case for k in VELOCITY):
        velocity = [case.get(k, float(sc.psidot0[i])) for i, k in enumerate(VELOCITY)]
    return sc.with_satellite(mass=case.get("mass"), velocity=velocity)


def run_case(scenario_path: str, index: int, case: dict, method: str, noise: float) -> dict:
    """Impact, 10 s of controlled response, identification of one case: a row of the table."""
    from .identify import identify
    from .identify.data import controller_with_guess, default_channels, measure

    start = time.perf_counter()
    row = {"case": index, **case}
    metrics = dict.fromkeys(METRICS)
    try:
        sc = case_scenario(_scenario(scenario_path), case)
        guess = case.get("guess_mass") or (sc.spec.control and sc.spec.control.guess_mass) or sc.satellite.mass
        control = controller_with_guess(sc, guess)
        hit, dynamics, loop, t, Q, V = sc.run(control=control)
        metrics.update(energy_loss=hit.energy_loss, impulse=float(np.linalg.norm(hit.impulse)))
        r = [dynamics.coordinate_names.index(a) for a in control.actuated]
        error = Q[:, r] - loop.law.desired(0.0)[0]
        metrics.update(peak_deviation=float(np.max(np.abs(error))), final_error=float(np.linalg.norm(error[-1])))
        meas = measure(sc, dynamics, t, Q, V, default_channels(sc, control), case.get("noise", noise),
                       case.get("seed", index))
        est = identify(sc, meas, guess, method)
        metrics.update(status="ok", mass_estimate=est.mass, mass_std=est.mass_std,
                       mass_error=(est.mass - sc.satellite.mass) / sc.satellite.mass)
        for name, value in zip(VELOCITY, est.velocity.values):
            metrics[f"{name}_estimate"] = value
    except VmscapError as exc:  # a case that fails is a result too: the table says why
        metrics["status"] = f"{type(exc).__name__}: {exc}"
    metrics["wall_s"] = time.perf_counter() - start
    return {**row, **metrics}


def run_chunk(scenario_path: str, chunk: list[tuple[int, dict]], method: str, noise: float) -> list[dict]:
    return [run_case(scenario_path, i, case, method, noise) for i, case in chunk]


# --- the journal --------------------------------------------------------------------------------


def prepare(sweep: Sweep, out: Path, force: bool) -> dict[int, dict]:
    """The finished cases in `out` (case -> row), after checking that `out` holds this sweep.
    A journal line cut short by a kill is dropped (its case runs again)."""
    out.mkdir(parents=True, exist_ok=True)
    meta_path, journal = out / META, out / JOURNAL
    meta = {"sweep": str(sweep.path), "scenario": str(sweep.scenario), "cases": len(sweep.cases),
            "fingerprint": sweep.fingerprint()}
    if meta_path.exists() and not force:
        try:
            old = json.loads(meta_path.read_text())
        except (OSError, json.JSONDecodeError):
            raise UserError(f"{meta_path}: unreadable; remove {out} or pass --force") from None
        if old.get("fingerprint") != meta["fingerprint"]:
            raise UserError(f"{out}: holds another sweep ({old.get('sweep')}, or the files changed since); "
                            "use another --out, or --force to start again")
    elif force or not meta_path.exists():
        for name in (JOURNAL, TABLE):
            (out / name).unlink(missing_ok=True)
        atomic_write(meta_path, json.dumps(meta, indent=1) + "\n")
    done: dict[int, dict] = {}
    if journal.exists():
        text = journal.read_text()
        kept = []
        for line in text.splitlines(keepends=True):
            try:
                row = json.loads(line) if line.endswith("\n") else None
            except json.JSONDecodeError:
                row = None
            if isinstance(row, dict) and isinstance(row.get("case"), int) and 0 <= row["case"] < len(sweep.cases):
                if row["case"] not in done:
                    kept.append(line)
                done[row["case"]] = row
        if "".join(kept) != text:
            atomic_write(journal, "".join(kept))
    return done


def write_table(sweep: Sweep, out: Path, rows: dict[int, dict]) -> Path:
    columns = sweep.columns
    lines = [",".join(columns)]
    for i in sorted(rows):
        lines.append(",".join(_cell(rows[i].get(c)) for c in columns))
    return atomic_write(out / TABLE, "\n".join(lines) + "\n")


def _cell(value) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    text = str(value)
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n') else text


def run(sweep: Sweep, out: Path, workers: int = 1, scheduler: str | None = None, force: bool = False,
        progress=None) -> dict:
    """Run every case not yet in `out`; returns a summary. progress(n) hears n more cases done."""
    done = prepare(sweep, out, force)
    todo = [(i, c) for i, c in enumerate(sweep.cases) if i not in done]
    if progress and done:
        progress(len(done))
    start = time.perf_counter()
    with open(out / JOURNAL, "a") as journal:
        for rows in _execute(sweep, todo, workers, scheduler):
            for row in rows:
                journal.write(json.dumps(row) + "\n")
                done[row["case"]] = row
            journal.flush()
            if progress:
                progress(len(rows))
    table = write_table(sweep, out, done)
    failed = sum(1 for r in done.values() if r.get("status") != "ok")
    return {"cases": len(sweep.cases), "ran": len(todo), "resumed": len(sweep.cases) - len(todo), "failed": failed,
            "wall_s": time.perf_counter() - start, "table": str(table)}


def _chunks(todo, workers: int) -> list[list]:
    size = max(1, min(50, len(todo) // (8 * max(workers, 1)) or 1))
    return [todo[i: i + size] for i in range(0, len(todo), size)]


def _execute(sweep: Sweep, todo, workers: int, scheduler: str | None):
    """Rows of finished cases as they come, from this process, a process pool or a Dask cluster."""
    args = (str(sweep.scenario), sweep.method, sweep.noise)
    if not todo:
        return
    if scheduler:
        yield from _dask(scheduler, _chunks(todo, 16), args)
    elif workers <= 1:
        for i, case in todo:
            yield [run_case(args[0], i, case, *args[1:])]
    else:
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor, as_completed

        context = multiprocessing.get_context("spawn")  # no fork of a process with OpenMP threads
        with ProcessPoolExecutor(workers, mp_context=context) as pool:
            futures = [pool.submit(run_chunk, args[0], chunk, *args[1:]) for chunk in _chunks(todo, workers)]
            for future in as_completed(futures):
                yield future.result()


def _dask(address: str, chunks, args):
    try:
        from distributed import Client, as_completed
    except ImportError:
        raise UserError("--scheduler needs Dask's distributed package: pip install 'vmscap[dask]'") from None
    try:
        client = Client(address, timeout="5s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise UserError(f"--scheduler {address}: cannot connect ({exc})") from None
    with client:
        futures = [client.submit(run_chunk, args[0], chunk, *args[1:], pure=False) for chunk in chunks]
        for future in as_completed(futures):
            yield future.result()
