"""What every result value shares: read-only arrays, and plain JSON-ready dictionaries."""

from __future__ import annotations

import dataclasses
import math

import numpy as np


def frozen_arrays(result) -> None:
    """Make every array field (and the arrays inside tuple fields) of a frozen dataclass a
    read-only copy, so that a result cannot be changed behind its back."""
    for f in dataclasses.fields(result):
        value = getattr(result, f.name)
        if isinstance(value, np.ndarray):
            object.__setattr__(result, f.name, readonly(value))
        elif isinstance(value, tuple) and any(isinstance(x, np.ndarray) for x in value):
            object.__setattr__(result, f.name, type(value)(*(readonly(x) if isinstance(x, np.ndarray) else x
                                                             for x in value)))


def readonly(array) -> np.ndarray:
    out = np.array(array, copy=True)
    out.setflags(write=False)
    return out


def plain(x):
    """numpy values, tuples and dicts as JSON-ready Python values; non-finite floats are an
    error of the caller (`finite`), not silently `NaN` in a file other programs read."""
    if isinstance(x, dict):
        return {k: plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return x.tolist()
    if isinstance(x, np.generic):
        return x.item()
    return x


def non_finite(x, where: str = "") -> str | None:
    """The path of the first non-finite number in a plain value, or None."""
    if isinstance(x, dict):
        for k, v in x.items():
            found = non_finite(v, f"{where}.{k}" if where else str(k))
            if found:
                return found
    elif isinstance(x, list):
        for i, v in enumerate(x):
            found = non_finite(v, f"{where}[{i}]")
            if found:
                return found
    elif isinstance(x, float) and not math.isfinite(x):
        return where or "value"
    return None
