"""Error types of vmscap and the exit codes the command line maps them to.

A user error (a bad scenario, URDF, option or data file) is reported in one line naming the
file, the key and the value; it exits with 2. "Not identifiable" (the data carry no information
about the quantity asked for) exits with 3. Anything else is an internal error: exit 1.
"""

from __future__ import annotations

from pathlib import Path


class VmscapError(Exception):
    """Base class of the errors vmscap raises on purpose."""

    exit_code = 1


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


def one_line(text: str) -> str:
    """The text with every control character escaped (a newline becomes \\n): a key, a path or a
    value a message shows cannot start a second, forged line."""
    return "".join(ch if ch.isprintable() or ch == " " else ch.encode("unicode_escape").decode("ascii")
                   for ch in text)


class SimulationError(UserError):
    """The motion the scenario asks for cannot be integrated (it runs away): said with time and state."""


class NotIdentifiable(VmscapError):
    """The data carry no information about the requested quantity."""

    exit_code = 3


class NearSingularWarning(UserWarning):
    """A configuration close to a singularity: results hold, but small errors move them a lot."""
