"""Where a trajectory file came from: the sidecar JSON written beside it.

A trajectory CSV (or Parquet) file holds numbers only; `vmscap simulate --out` writes beside
`trajectory.csv` a `trajectory.json` in the same output set (both appear, or neither): the scenario
file that made it, the capture model, the restitution, the controller, vmscap's version and the
table's columns. `vmscap replay trajectory.csv` reads it to find the scenario when none is named.
The columns themselves stay as `Trajectory.columns` writes them: the sidecar only describes them.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

from .errors import UserError
from .safeio import atomic_write, read_input, shown

#: What a sidecar says it is, so that another program's JSON of the same name is not taken for one.
FORMAT = "vmscap-trajectory"
#: A sidecar is small; a larger file of that name is something else.
LIMIT = 1 << 20


def sidecar_path(table: str | Path) -> Path:
    """The sidecar of a trajectory table: the same name with `.json` (trajectory.csv -> trajectory.json)."""
    return Path(table).with_suffix(".json")


def describe(traj, columns: list[str], control: dict | None = None) -> dict:
    """The sidecar's content for a trajectory written with these columns."""
    from . import __version__

    scenario = None if traj.scenario is None else str(Path(traj.scenario).resolve())
    hit = traj.impact
    return {"format": FORMAT, "vmscap_version": __version__, "scenario": scenario, "capture": traj.capture,
            "restitution": None if hit is None else hit.restitution, "kinematics": traj.kinematics.name,
            "control": control, "samples": len(traj.t), "t_final": float(traj.t[-1]), "columns": list(columns)}


def write_sidecar(path: str | Path, traj, columns: list[str], control: dict | None = None,
                  table: str | Path | None = None) -> Path:
    """Write the sidecar to `path`. `table`: where the table will finally be (the scenario is
    also recorded relative to it, so that a folder moved with its scenario still finds it)."""
    data = describe(traj, columns, control)
    if data["scenario"] is not None and table is not None:
        data["scenario_relative"] = os.path.relpath(data["scenario"], Path(os.path.abspath(table)).parent)
    return atomic_write(path, json.dumps(data, indent=1) + "\n")


def read_sidecar(table: str | Path) -> dict | None:
    """The sidecar beside a trajectory table, or None when there is none; a file of that name that
    is not a vmscap sidecar is an error naming it."""
    try:
        path = sidecar_path(table)
    except ValueError:  # a name with no stem ("/", "."): no table, and the reader will say so
        return None
    if not path.is_file():
        return None
    try:
        data = json.loads(read_input(path, "JSON", LIMIT))
    except json.JSONDecodeError as exc:
        raise UserError(f"{shown(path)}: line {exc.lineno}: not JSON ({exc.msg})") from None
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise UserError(f"{shown(path)}: not a vmscap trajectory sidecar (no \"format\": \"{FORMAT}\")")
    return data


def scenario_of(table: str | Path) -> Path | None:
    """The scenario file a trajectory table's sidecar names (None without a sidecar): its recorded
    path if that file is there, else the same path relative to the table's folder."""
    data = read_sidecar(table)
    if data is None:
        return None
    recorded, relative = data.get("scenario"), data.get("scenario_relative")
    where = shown(sidecar_path(table))
    if not isinstance(recorded, str):
        raise UserError(f"{where}: names no scenario file (the trajectory was not made from one): "
                        f"pass the scenario: vmscap replay {shown(table)} SCENARIO.toml")
    candidates = [Path(recorded)] + ([Path(table).parent / relative] if isinstance(relative, str) else [])
    for candidate in candidates:
        if candidate.is_file():
            return candidate
    raise UserError(f"{where}: scenario = {recorded}: not there any more: pass the scenario that wrote "
                    f"{shown(table)}: vmscap replay {shown(table)} SCENARIO.toml")
