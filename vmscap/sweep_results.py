"""What a finished sweep shows besides its table: the failures counted by cause, how far the
estimates are from the truth, two figures, and the table as Parquet.

Written with `sweep.csv`, in the same output set (they appear together): `summary.json`,
`sweep_errors.png` (the mass estimate's relative error against the guessed mass and against the
true mass, per capture model), `sweep_failures.png` (the cases by outcome) and `sweep.parquet`
(the table, typed: read back it equals the CSV's values).
"""

from __future__ import annotations

import json
from collections import Counter
from pathlib import Path

import numpy as np

SUMMARY, ERRORS, FAILURES, PARQUET = "summary.json", "sweep_errors.png", "sweep_failures.png", "sweep.parquet"
OUTPUTS = (SUMMARY, ERRORS, FAILURES, PARQUET)
#: The warning that says a fit stayed above the data's noise: its row is `ok`, its numbers doubtful.
POOR_FIT = "PoorFitWarning"


def cause(status: str | None) -> str | None:
    """A row's cause of failure: the error's type (`NotIdentifiable`, `SimulationError`, ...);
    None for a case that ran."""
    if status == "ok":
        return None
    text = status or "no status"
    return text.split(":", 1)[0].strip() or text


def poor_fit(row: dict) -> bool:
    return any(str(w).startswith(POOR_FIT) for w in row.get("warnings") or ())


def summarize(rows: dict[int, dict]) -> dict:
    """Counts by outcome (failures by cause, most frequent first; `ok` rows with a poor fit apart)
    and the mass estimate's relative error over the cases that ran."""
    causes = Counter(c for c in (cause(r.get("status")) for r in rows.values()) if c is not None)
    ran = [r for r in rows.values() if r.get("status") == "ok"]
    errors = np.array([abs(r["mass_error"]) for r in ran if r.get("mass_error") is not None], float)
    summary: dict = {"cases": len(rows), "ok": len(ran), "failed": sum(causes.values()),
                     "failures": dict(causes.most_common()), "poor_fits": sum(poor_fit(r) for r in ran)}
    if errors.size:
        summary["mass_error"] = {"median_abs": float(np.median(errors)), "max_abs": float(errors.max()),
                                 "within_1_percent": int((errors <= 0.01).sum())}
    return summary


def write(sweep, folder: Path, rows: dict[int, dict]) -> dict:
    """Write the summary, the figures and the Parquet table into `folder`; returns the summary."""
    from . import figures, tables

    summary = summarize(rows)
    (folder / SUMMARY).write_text(json.dumps(summary, indent=1) + "\n")
    ordered = [rows[i] for i in sorted(rows)]
    figures.plot_sweep_errors(ordered, folder / ERRORS)
    figures.plot_sweep_outcomes(summary, folder / FAILURES)
    tables.write_rows(folder / PARQUET, sweep.columns, ordered)
    return summary
