"""Value checks shared by both scenario schemas, sweep files and command-line overrides.

Each raises a `ScenarioError` naming the file, the key (or option) and the value, with what was
expected: `file: key = value: expected ...`, one line.
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from ..errors import ScenarioError
from ..safeio import read_input


def fail(path, key, value, expected):
    raise ScenarioError(path, key, expected, value)


def as_float(path, key, value, *, positive=False, nonnegative=False, low=None, high=None) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        fail(path, key, value, "expected a number")
    try:
        value = float(value)
    except OverflowError:  # an integer of hundreds of digits
        fail(path, key, value, "expected a finite number")
    if not math.isfinite(value):
        fail(path, key, value, "expected a finite number")
    if positive and value <= 0:
        fail(path, key, value, "expected a number > 0")
    if nonnegative and value < 0:
        fail(path, key, value, "expected a number >= 0")
    if low is not None and high is not None and not low <= value <= high:
        fail(path, key, value, f"expected a number in [{low:g}, {high:g}]")
    elif low is not None and high is None and value < low:
        fail(path, key, value, f"expected a number >= {low:g}")
    elif high is not None and low is None and value > high:
        fail(path, key, value, f"expected a number <= {high:g}")
    return value


def as_vector(path, key, value, length: int | None = None, what: str = "") -> tuple[float, ...]:
    if not isinstance(value, (list, tuple)):
        fail(path, key, value, "expected a list of numbers")
    out = tuple(as_float(path, f"{key}[{i}]", x) for i, x in enumerate(value))
    if length is not None and len(out) != length:
        fail(path, key, list(value), f"expected {length} numbers{what}, got {len(out)}")
    return out


def as_str(path, key, value) -> str:
    if not isinstance(value, str) or not value:
        fail(path, key, value, "expected a non-empty string")
    return value


def as_names(path, key, value) -> tuple[str, ...]:
    if (not isinstance(value, (list, tuple)) or not value
            or not all(isinstance(a, str) and a for a in value)):
        fail(path, key, value, "expected a non-empty list of names")
    if len(set(value)) != len(value):
        fail(path, key, list(value), "names one twice")
    return tuple(value)


def as_choice(path, key, value, choices, why: str = "") -> str:
    if value not in choices:
        fail(path, key, value, "expected one of " + ", ".join(repr(c) for c in choices) + why)
    return value


def as_count(path, key, value, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        fail(path, key, value, f"expected an integer >= {minimum}")
    if maximum is not None and value > maximum:
        fail(path, key, value, f"expected an integer <= {maximum}")
    return value


def scalar_or_vector(path, key, value, **checks) -> float | tuple[float, ...]:
    if isinstance(value, (list, tuple)):
        if not value:
            fail(path, key, value, "expected a number or a non-empty list of numbers")
        return tuple(as_float(path, f"{key}[{i}]", x, **checks) for i, x in enumerate(value))
    return as_float(path, key, value, **checks)


def read_toml(path: Path, what: str = "scenario") -> dict:
    """Parse a TOML file; an unreadable or malformed file is a user error naming the file (and so
    is a FIFO, a device or an over-sized file: `safeio.read_input`)."""
    text = read_input(path, what)
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(path, None, f"invalid TOML: {exc}") from None


def resolve_file(path: Path, key: str, value) -> Path:
    """A file the user names in a scenario: absolute, or relative to the scenario's folder. The
    user's own files are theirs to name anywhere; what a URDF names in turn (its meshes) is
    confined (`vmscap.paths`)."""
    text = as_str(path, key, value)
    target = Path(text).expanduser()
    if not target.is_absolute():
        target = path.parent / target
    try:
        target = target.resolve()
        ok = target.is_file()
    except (OSError, RuntimeError) as exc:  # a symlink loop, a name too long
        fail(path, key, value, f"cannot be resolved ({getattr(exc, 'strerror', None) or exc})")
    if not ok:
        fail(path, key, value, f"no such file ({target})")
    return target


def check_tables(path, data: dict, sections: dict, own=(), why: dict | None = None) -> None:
    """Every top-level name a known section holding a table, every key a known one (but in the
    sections of `own`, whose parsers check their keys with their own messages). `why` explains
    a section that exists in the other schema."""
    for name, value in data.items():
        if name not in sections:
            if why and name in why:
                raise ScenarioError(path, name, why[name])
            raise ScenarioError(path, name, "unknown section; expected one of " + ", ".join(sections))
        if not isinstance(value, dict):
            fail(path, name, value, "expected a table")
        if name in own:
            continue
        for key in value:
            if key not in sections[name]:
                raise ScenarioError(path, f"{name}.{key}",
                                    "unknown key; expected one of " + ", ".join(sorted(sections[name])))


def require(path, data: dict, keys) -> None:
    for section, key in keys:
        if key not in data.get(section, {}):
            raise ScenarioError(path, f"{section}.{key}", "missing")
