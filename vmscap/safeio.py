"""Inputs read safely, outputs written whole or not at all.

Inputs (scenario, URDF, CSV) are regular files of bounded size, checked before a byte is read: a
FIFO, a device such as /dev/zero, a directory or a symlink loop is a one-line user error, not a
hang or a 7 GB read. Outputs go to a temporary name and are renamed into place when complete.
"""

from __future__ import annotations

import os
import tempfile
from contextlib import contextmanager
from pathlib import Path

from .errors import UserError

#: The largest input file vmscap reads (bytes): far above any scenario, URDF or measurement file.
MAX_INPUT_BYTES = 64 * 1024 * 1024


def read_input(path: str | Path, what: str, limit: int = MAX_INPUT_BYTES) -> str:
    """The text of an input file, after checking that it is a regular file of at most `limit`
    bytes; every failure is a one-line `UserError` naming the file."""
    import stat

    path = Path(path)
    try:
        info = os.stat(path)
    except FileNotFoundError:
        raise UserError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:  # a loop of symlinks, a name too long, a NUL byte
        raise UserError(f"{path}: cannot be opened ({getattr(exc, 'strerror', None) or exc})") from None
    if stat.S_ISDIR(info.st_mode):
        raise UserError(f"{path}: is a directory, expected {what}")
    if not stat.S_ISREG(info.st_mode):
        raise UserError(f"{path}: not a regular file (a device, a pipe or a socket), expected {what}")
    if info.st_size > limit:
        raise UserError(f"{path}: {info.st_size} bytes, more than the {limit}-byte limit for {what}")
    try:
        with open(path, "rb") as fh:
            data = fh.read(limit + 1)
    except PermissionError:
        raise UserError(f"{path}: cannot be read (permission denied)") from None
    except OSError as exc:
        raise UserError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    if len(data) > limit:
        raise UserError(f"{path}: more than the {limit}-byte limit for {what}")
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError:
        raise UserError(f"{path}: is not UTF-8 text, expected {what}") from None


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path next to `path`; rename it to `path` when the block completes.

    An error or an interrupt inside the block leaves the old file (if any) as it was and no
    partial file behind.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part" + path.suffix)
    os.close(fd)
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a result file gets the usual mode
        os.replace(tmp, path)
    finally:
        Path(tmp).unlink(missing_ok=True)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write text or bytes to `path` atomically."""
    with atomic_path(path) as tmp:
        (tmp.write_bytes if isinstance(data, bytes) else tmp.write_text)(data)
    return Path(path)


@contextmanager
def output_set(folder: str | Path):
    """A command's output files appear together or not at all: the block writes them into a
    temporary folder beside `folder` (yielded), and only when it completes are they moved into
    `folder` -- the whole temporary folder renamed if `folder` did not exist, else file by file.
    An error or Ctrl-C inside the block leaves `folder` as it was; temporaries that a killed run
    left behind are removed by the next run."""
    import shutil

    folder = Path(folder)
    parent = folder.resolve().parent
    parent.mkdir(parents=True, exist_ok=True)
    prefix = f".{folder.name}.vmscap-"
    for stale in parent.glob(prefix + "*"):
        pid = stale.name[len(prefix):].split("-", 1)[0]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)
    stage = Path(tempfile.mkdtemp(dir=parent, prefix=f"{prefix}{os.getpid()}-"))
    try:
        yield stage
        if not folder.exists():
            os.chmod(stage, 0o777 & ~_umask())
            os.replace(stage, folder)
        else:
            for item in stage.iterdir():
                os.chmod(item, 0o666 & ~_umask())
                os.replace(item, folder / item.name)
    finally:
        shutil.rmtree(stage, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True
