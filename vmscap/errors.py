"""Error types of vmscap and the exit codes the command line maps them to.

A user error (a bad scenario, URDF, option or data file) is reported in one line naming the
file, the key and the value; it exits with 2. "Not identifiable" (the data carry no information
about the quantity asked for) exits with 3. Anything else is an internal error: exit 1.
"""

from __future__ import annotations

import unicodedata
from pathlib import Path

#: Format characters that reorder what a terminal shows (a "Trojan source" line could otherwise
#: make a message read as something else); the other format characters are harmless.
_BIDI = set("\u061c\u200e\u200f\u202a\u202b\u202c\u202d\u202e\u2066\u2067\u2068\u2069")


def one_line(text) -> str:
    """`text` with every character that could end, rewrite or reorder a terminal line escaped.

    Messages quote keys, paths and values that come from files and file names: one holding a
    newline would print a second line that reads like vmscap's own (`vmscap: error: ...`), an escape
    sequence could rewrite the line. Control characters (C0, DEL, C1), line and paragraph separators
    (Python's `splitlines` breaks on them too) and bidirectional overrides become `\\n`, `\\x1b`,
    `\\u2028`...; a backslash stays itself, so an ordinary Windows path reads as written.
    """
    text = str(text)
    if text.isprintable():  # the common case: nothing to escape
        return text
    out = []
    for ch in text:
        if ch in "\n\r\t":
            out.append({"\n": "\\n", "\r": "\\r", "\t": "\\t"}[ch])
        elif unicodedata.category(ch) in ("Cc", "Zl", "Zp") or ch in _BIDI:
            code = ord(ch)
            out.append(f"\\x{code:02x}" if code < 0x100 else f"\\u{code:04x}")
        else:
            out.append(ch)
    return "".join(out)


class VmscapError(Exception):
    """Base class of the errors vmscap raises on purpose; its text is always one line."""

    exit_code = 1

    def __str__(self) -> str:
        return one_line(super().__str__())


class UserError(VmscapError):
    """Bad input from the user: the message says what, where and what was expected."""

    exit_code = 2


class ScenarioError(UserError):
    """A scenario file, or a value in it, is invalid: `file: key = value: what is expected`."""

    _MISSING = object()

    def __init__(self, path: str | Path | None, key: str | None, message: str, value=_MISSING):
        self.path = None if path is None else str(path)
        self.key = key
        where = self.path or ""
        if key is not None:
            where = f"{where}: {key}" if where else key
            if value is not ScenarioError._MISSING:
                where += f" = {_short(value)}"
        super().__init__(f"{where}: {message}" if where else message)


def _short(value, limit: int = 60) -> str:
    """The value as the user wrote it, cut so that the message stays on one line."""
    text = one_line(repr(value))
    return text if len(text) <= limit else text[: limit - 3] + "..."


class SimulationError(UserError):
    """The motion the scenario asks for cannot be integrated (it runs away): said with time and state."""


class NotIdentifiable(VmscapError):
    """The data carry no information about the requested quantity."""

    exit_code = 3


class PoorFitWarning(UserWarning):
    """A fit whose residual stays well above the data's noise from every start: a worse minimum, or a
    model that did not make the data. Its numbers are the fit's; its standard deviations do not hold."""


class NearSingularWarning(UserWarning):
    """A configuration close to a singularity: results hold, but small errors move them a lot."""


class LimitWarning(UserWarning):
    """A run whose joint rates or torques exceeded the URDF's velocity or effort limits (`[control]
    limits = "warn"`): the motion is the unbounded law's, which the real arm could not follow."""
