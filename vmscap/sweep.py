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
for `capture`, a list to choose from. Parameters: see `parameters`: the satellite's mass (its
inertia scaled with it), the controller's guessed mass, the satellite's pre-impact twist components
(`x_O_dot, y_O_dot, theta_O_dot` in the plane; `vx_O ... wz_O` in space), any joint of the VMS (the
configuration at capture, the satellite placed on the end-effector), the capture model, the
measurement noise and its seed. A 3D scenario sweeps the same way.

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
import os
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .config import as_choice, as_float, check_simulation_value, read_toml, resolve_file
from .errors import ScenarioError, UserError, VmscapError
from .identify import METHODS, identify
from .identify.data import controller_with_guess, default_channels, measure
from .safeio import atomic_write
from .scenario import Scenario

#: What every sweep may vary; the scenario adds its velocity components and its joints (`parameters`).
COMMON = ("mass", "guess_mass", "capture", "noise", "seed")
TABLE, JOURNAL, META = "sweep.csv", "cases.jsonl", "sweep.json"


def parameters(scenario) -> tuple[str, ...]:
    """What a sweep of this scenario may vary."""
    joints = tuple(n for n in scenario.vms.velocity_names if n in scenario.vms.joint_names)
    return (*COMMON[:2], *scenario.satellite_velocity_names, *joints, *COMMON[2:])


def metrics(scenario) -> tuple[str, ...]:
    """Columns of the table after the case's parameters: each estimate with its standard deviation."""
    velocity = [f"{c}_{k}" for c in scenario.satellite_velocity_names for k in ("estimate", "std")]
    return ("status", "energy_loss", "impulse", "peak_deviation", "final_error", "mass_estimate", "mass_std",
            "mass_error", *velocity, "wall_s")


@dataclass(frozen=True)
class Sweep:
    path: Path
    scenario: Path
    cases: tuple[dict, ...]  # parameters of each case, in order
    method: str = "nonlinear"
    noise: float = 0.0
    parameters: tuple[str, ...] = ()  # what the scenario lets vary, in the table's order
    metrics: tuple[str, ...] = ()
    fit: str = "mass"  # what the nonlinear fit seeks: "mass" or (3D) "inertia"

    @property
    def columns(self) -> tuple[str, ...]:
        varied = [p for p in self.parameters if any(p in c for c in self.cases)]
        return ("case", *varied, *self.metrics)

    def fingerprint(self) -> str:
        """What decides the results: the cases, the settings and the scenario file's text."""
        text = json.dumps({"cases": self.cases, "method": self.method, "noise": self.noise, "fit": self.fit,
                           "scenario": self.scenario.read_text()}, sort_keys=True)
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
    if not isinstance(identify, dict) or set(identify) - {"method", "noise", "parameters"}:
        raise ScenarioError(path, "identify", "expected a table with method, noise and parameters", identify)
    base = Scenario.load(scenario)
    if base.spec.control is None:
        raise ScenarioError(path, "scenario", f"{scenario.name} has no [control] table: a sweep identifies the "
                            "satellite after a controlled capture", data["scenario"])
    method = as_choice(path, "identify.method", identify.get("method", "nonlinear"),
                       METHODS if base.kinematics.planar else ("nonlinear",))
    noise = as_float(path, "identify.noise", identify.get("noise", 0.0), nonnegative=True)
    fit = as_choice(path, "identify.parameters", identify.get("parameters", "mass"),
                    ("mass",) if base.kinematics.planar else ("mass", "inertia"))
    names = parameters(base)
    planar = base.kinematics.planar
    cases = (_grid(path, data["grid"], names, planar) if "grid" in data
             else _random(path, data["random"], names, planar))
    for case in cases[:1]:  # a bad combination fails here, before any worker starts
        case_scenario(base, case)
    return Sweep(path, scenario, tuple(cases), method, noise, names, metrics(base), fit)


def _table(path, name: str, table) -> dict:
    if not isinstance(table, dict):
        raise ScenarioError(path, name, "expected a table", table)
    return table


def _grid(path, table, names, planar) -> list[dict]:
    table = _table(path, "grid", table)
    values = {}
    for name, value in table.items():
        if name not in names:
            raise ScenarioError(path, f"grid.{name}", "unknown parameter; expected one of " + ", ".join(names))
        items = value if isinstance(value, list) else [value]
        if not items:
            raise ScenarioError(path, f"grid.{name}", "expected a value or a non-empty list", value)
        values[name] = [_check_value(path, f"grid.{name}", name, v, planar) for v in items]
    if not values:
        raise ScenarioError(path, "grid", "varies nothing: give at least one parameter")
    names = list(values)
    return [dict(zip(names, combo)) for combo in itertools.product(*(values[n] for n in names))]


def _random(path, table, names, planar) -> list[dict]:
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
        if name not in names:
            raise ScenarioError(path, key, "unknown parameter; expected one of " + ", ".join(names))
        if name == "capture":
            choices = [_check_value(path, key, name, v, planar) for v in (value if isinstance(value, list) else [value])]
            draws[name] = [choices[i] for i in rng.integers(0, len(choices), samples)]
        elif name == "seed":
            raise ScenarioError(path, key, "the noise seed of a random sweep is each case's number", value)
        elif isinstance(value, list):
            if len(value) != 2:
                raise ScenarioError(path, key, "expected [low, high] or one value", value)
            low, high = (_check_value(path, key, name, v, planar) for v in value)
            if not low < high:
                raise ScenarioError(path, key, "expected low < high", value)
            draws[name] = rng.uniform(low, high, samples).tolist()
        else:
            draws[name] = [_check_value(path, key, name, value, planar)] * samples
    return [{n: draws[n][i] for n in draws} for i in range(samples)]


# --- one case -----------------------------------------------------------------------------------

_SCENARIOS: dict = {}


def _scenario(path: str):
    if path not in _SCENARIOS:
        _SCENARIOS[path] = Scenario.load(path)
    return _SCENARIOS[path]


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


def run_case(scenario_path: str, index: int, case: dict, method: str, noise: float, fit: str = "mass") -> dict:
    """Impact, 10 s of controlled response, identification of one case: a row of the table."""
    start = time.perf_counter()
    row = {"case": index, **case}
    base = _scenario(scenario_path)
    metrics_ = dict.fromkeys(metrics(base))
    try:
        sc = case_scenario(base, case)
        guess = case.get("guess_mass") or (sc.spec.control and sc.spec.control.guess_mass) or sc.satellite.mass
        control = controller_with_guess(sc, guess)
        hit, dynamics, loop, t, Q, V = sc.run(control=control)
        metrics_.update(energy_loss=hit.energy_loss, impulse=float(np.linalg.norm(hit.impulse)))
        r = [dynamics.joint_index(a)[0] for a in loop.actuated]
        error = Q[:, r] - loop.law.desired(0.0)[0]
        metrics_.update(peak_deviation=float(np.max(np.abs(error))), final_error=float(np.linalg.norm(error[-1])))
        meas = measure(sc, dynamics, t, Q, V, default_channels(sc, control), case.get("noise", noise),
                       case.get("seed", index))
        est = identify(sc, meas, guess, method, parameters=fit)
        metrics_.update(status="ok", mass_estimate=est.mass, mass_std=est.mass_std,
                        mass_error=(est.mass - sc.satellite.mass) / sc.satellite.mass)
        for name, value, std in zip(base.satellite_velocity_names, est.velocity.values, est.velocity.std):
            metrics_[f"{name}_estimate"], metrics_[f"{name}_std"] = value, std
    except VmscapError as exc:  # a case that fails is a result too: the table says why
        metrics_["status"] = f"{type(exc).__name__}: {exc}"
    metrics_["wall_s"] = time.perf_counter() - start
    return {**row, **metrics_}


def run_chunk(scenario_path: str, chunk: list[tuple[int, dict]], method: str, noise: float, fit: str) -> list[dict]:
    os.environ["VMSCAP_THREADS"] = "1"  # the sweep's parallelism is its workers
    return [run_case(scenario_path, i, case, method, noise, fit) for i, case in chunk]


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
    args = (str(sweep.scenario), sweep.method, sweep.noise, sweep.fit)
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
