"""Tables as Parquet (through pyarrow) beside their CSV, for tables that grow past what CSV reads
comfortably (a sweep of 1e5 cases, a long trajectory): typed columns, compressed, read back equal.

A column's type comes from its values: booleans stay booleans, integers int64, any other number
float64 (bit for bit: a float read back is the float written), everything else text; a list (a
sweep row's warnings) is written as the CSV writes it, its items joined by "; ". A missing value
(None) is a null.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .errors import UserError
from .safeio import atomic_path, check_input, shown

#: Past this many rows a trajectory is written as Parquet too (automatically, beside its CSV).
PARQUET_ROWS = 100_000


def _column(values: list):
    import pyarrow as pa

    present = [v for v in values if v is not None]
    if present and all(isinstance(v, (bool, np.bool_)) for v in present):
        return pa.array([None if v is None else bool(v) for v in values], pa.bool_())
    if present and all(isinstance(v, (int, np.integer)) and not isinstance(v, (bool, np.bool_)) for v in present):
        return pa.array([None if v is None else int(v) for v in values], pa.int64())
    if present and all(isinstance(v, (int, float, np.integer, np.floating)) and not isinstance(v, (bool, np.bool_))
                       for v in present):
        return pa.array([None if v is None else float(v) for v in values], pa.float64())
    text = [None if v is None else "; ".join(map(str, v)) if isinstance(v, list) else str(v) for v in values]
    return pa.array(text, pa.string())


def write_rows(path: str | Path, columns: Sequence[str], rows: Sequence[dict]) -> Path:
    """Rows of named values (missing: null) as one Parquet file, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.table({c: _column([row.get(c) for row in rows]) for c in columns})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return Path(path)


def write_array(path: str | Path, columns: Sequence[str], values: np.ndarray) -> Path:
    """A numeric table (N, k), float64 columns named `columns`, as Parquet, atomically."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    values = np.asarray(values, float)
    table = pa.table({c: pa.array(values[:, j]) for j, c in enumerate(columns)})
    with atomic_path(path) as tmp:
        pq.write_table(table, tmp)
    return Path(path)


def read(path: str | Path) -> dict[str, list]:
    """A Parquet file's columns, by name, as lists (nulls as None); an unreadable file is an
    error naming it."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    path = Path(path)
    check_input(path, "Parquet")
    try:
        table = pq.read_table(path)
    except (pa.ArrowException, OSError) as exc:
        raise UserError(f"{shown(path)}: not a readable Parquet file ({type(exc).__name__})") from None
    return {name: table.column(name).to_pylist() for name in table.column_names}


def read_array(path: str | Path) -> tuple[list[str], np.ndarray]:
    """A numeric Parquet table: its column names and its (N, k) float64 values."""
    columns = read(path)
    names = list(columns)
    try:
        values = np.array([columns[n] for n in names], dtype=float).T
    except (TypeError, ValueError):
        raise UserError(f"{shown(path)}: a column is not numeric") from None
    return names, values.reshape(len(values), len(names))
