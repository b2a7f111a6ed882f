"""Value checks shared by both scenario schemas, sweep files and command-line overrides.

Each raises a `ScenarioError` naming the file, the key (or option) and the value, with what was
expected: `file: key = value: expected ...`, one line.
"""

from __future__ import annotations

import math
import numbers
import os
import sys
from pathlib import Path

import numpy as np

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover - exercised on Python 3.10 only
    import tomli as tomllib

from ..errors import ScenarioError
from ..safeio import read_input

#: The largest speed (m/s) or spin (rad/s) a scenario may give a body: far above a capture's (a few
#: m/s, the thesis's 1 m/s), far below what leaves floating point in the energies.
MAX_SPEED = 1e4


def fail(path, key, value, expected):
    raise ScenarioError(path, key, expected, value)


def _is_number(value) -> bool:
    """A real number, numpy's scalars included (the API's callers pass them); a bool is not one."""
    return isinstance(value, numbers.Real) and not isinstance(value, (bool, np.bool_))


def as_float(path, key, value, *, positive=False, nonnegative=False, low=None, high=None) -> float:
    if not _is_number(value):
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
    if isinstance(value, np.ndarray) and value.ndim == 1:  # the API's callers pass arrays
        value = value.tolist()
    if not isinstance(value, (list, tuple)):
        fail(path, key, value, "expected a list of numbers")
    out = tuple(as_float(path, f"{key}[{i}]", x) for i, x in enumerate(value))
    if length is not None and len(out) != length:
        fail(path, key, list(value), f"expected {length} numbers{what}, got {len(out)}")
    return out


def velocity(path, key, value, length: int | None = None, what: str = "") -> tuple[float, ...]:
    """A vector of speeds and spins, each within MAX_SPEED."""
    out = as_vector(path, key, value, length, what)
    for i, x in enumerate(out):
        if abs(x) > MAX_SPEED:
            fail(path, f"{key}[{i}]", x, f"expected |value| <= {MAX_SPEED:g} (m/s, rad/s)")
    return out


def check_inertia(path, key, value, I: np.ndarray) -> None:
    """A finite 3x3 inertia about the centre of mass: symmetric, positive definite, and a rigid
    body's (each principal moment at most the sum of the other two); `value` is what the message
    shows. Without it the mass matrix is indefinite and the energies NaN."""
    if not np.allclose(I, I.T, rtol=1e-12, atol=1e-12 * np.abs(I).max()):
        fail(path, key, value, "not symmetric")
    eig = np.linalg.eigvalsh(I)
    if eig[0] <= 0:
        fail(path, key, value, f"not positive definite (eigenvalues {', '.join(f'{e:.4g}' for e in eig)})")
    if eig[2] > eig[0] + eig[1] + 1e-9 * eig[2]:
        fail(path, key, value, "violates the triangle inequality of a rigid body's principal moments")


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
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, numbers.Integral) or value < minimum:
        fail(path, key, value, f"expected an integer >= {minimum}")
    if maximum is not None and value > maximum:
        fail(path, key, value, f"expected an integer <= {maximum}")
    return int(value)


def as_array(path, key, value, shape: tuple[int, ...], what: str = "") -> np.ndarray:
    """A finite float array of exactly `shape` (a list, a tuple or an array): the API's vectors and
    matrices, checked before numpy broadcasts them or Pinocchio sees a wrong size."""
    expected = "x".join(map(str, shape))
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__") and not isinstance(value, np.ndarray):
        fail(path, key, value, f"expected {expected} numbers{what}")
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError, OverflowError):  # ragged, strings, an integer beyond float
        fail(path, key, value, f"expected {expected} finite numbers{what}")
    if array.shape != shape:
        got = "x".join(map(str, array.shape)) or "a scalar"
        fail(path, key, value, f"expected {expected} numbers{what}, got {got}")
    if not np.all(np.isfinite(array)):
        fail(path, key, value, f"expected {expected} finite numbers{what}")
    return array


def as_times(path, key, value, high: float, samples: int) -> np.ndarray:
    """Sample times from the impact (s): finite, >= 0, strictly increasing, at most `high`, at most
    `samples` of them. Out of order, a state would be labelled with another time's."""
    if isinstance(value, (str, bytes, dict)) or not hasattr(value, "__len__"):
        fail(path, key, value, "expected a list of times (s)")
    if len(value) > samples:
        fail(path, key, f"<{len(value)} times>", f"expected at most {samples} times")
    times = as_array(path, key, value, (len(value),), " (s)")
    if len(times) == 0:
        fail(path, key, value, "expected at least one time")
    if times[0] < 0 or times[-1] > high:
        fail(path, key, value, f"expected times in [0, {high:g}] s from the impact")
    if np.any(np.diff(times) <= 0):
        i = int(np.argmax(np.diff(times) <= 0))
        fail(path, key, value, f"expected strictly increasing times; t[{i + 1}] = {times[i + 1]:g} follows "
             f"t[{i}] = {times[i]:g}")
    return times


def unit_quaternion(path, key, value, quaternion) -> None:
    """(qx, qy, qz, qw) of unit norm (to 1e-9: a pose, not a direction); `value` is what the
    message shows."""
    norm = float(np.linalg.norm(quaternion))
    if abs(norm - 1.0) > 1e-9:
        fail(path, key, value, f"the quaternion (qx, qy, qz, qw) has norm {norm:.9g}; expected a unit quaternion")


def as_file_name(path, key, value) -> Path:
    """A file name the API is given (str or os.PathLike, not empty)."""
    if not isinstance(value, (str, os.PathLike)) or not str(value):
        fail(path, key, value, "expected a file name (str or Path)")
    if "\x00" in str(value):  # no system call takes it
        fail(path, key, value, "a file name holds no NUL character")
    return Path(value)


def as_options(path, key, options: dict, allowed) -> dict:
    """Keyword options of a function that passes them on: unknown ones refused by name."""
    unknown = sorted(set(options) - set(allowed))
    if unknown:
        fail(path, f"{key}({unknown[0]}=...)", options[unknown[0]],
             "unknown option; expected one of " + ", ".join(sorted(allowed)))
    return options


def as_callable(path, key, value, what: str):
    if not callable(value):
        fail(path, key, value, f"expected a function {what}")
    return value


def scalar_or_vector(path, key, value, **checks) -> float | tuple[float, ...]:
    if isinstance(value, np.ndarray) and value.ndim == 1:
        value = value.tolist()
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
    except ValueError:  # an integer beyond Python's digit limit (4300): the parser's int() refuses it
        limit = getattr(sys, "get_int_max_str_digits", lambda: 4300)()
        raise ScenarioError(path, None, f"invalid TOML: an integer of more than {limit} digits, "
                            "which no physical value needs") from None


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
