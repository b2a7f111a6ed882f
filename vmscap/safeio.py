"""Files in and out: inputs read only when they are regular files of bounded size; outputs written
whole or not at all.

Inputs. A scenario, URDF, mesh or CSV named by the user (or by a scenario) is read by
`read_input`: a FIFO (which would block), a device (`/dev/zero` would be read for ever), a
directory, a socket, a symlink loop or an over-long name is a one-line `UserError`, and so is a
file larger than its kind's cap, checked before a byte is read and again while reading (a file
may grow, `/proc` files report size 0).

Outputs. `atomic_path` writes one file under a hidden temporary name beside it and renames it
when complete. `output_set` stages the several files of one command (a simulation's CSV and
figures, the thesis's tables) in hidden folders and moves them into place at the end, after a
manifest that lets the next run finish a commit that a kill interrupted: the set appears whole or
not at all. Every temporary is locked (`flock`) while its writer lives, so a later run removes
exactly the temporaries of runs that died.
"""

from __future__ import annotations

import contextlib
import errno
import fcntl
import json
import os
import secrets
import shutil
import stat
import tempfile
import time
from contextlib import contextmanager
from pathlib import Path
from typing import Literal, NoReturn, overload

from .errors import UserError
from .procs import signals_deferred

#: Size caps (bytes) of the files vmscap reads, by kind: far above any real one (the shipped
#: URDFs are a few kB, example-robot-data's meshes a few MB, a 10 s trajectory at 1 ms ~6 MB),
#: far below what would exhaust the memory of the parsers that follow (a CSV cell becomes a float
#: object, a URDF a tree of elements). A sweep's journal: ~1 kB a case, a million cases.
LIMITS = {"scenario": 1 << 20, "sweep": 1 << 20, "URDF": 16 << 20, "mesh": 64 << 20, "texture": 64 << 20,
          "CSV": 64 << 20, "journal": 1 << 30}
_KINDS = {stat.S_IFDIR: "a directory", stat.S_IFIFO: "a FIFO (named pipe)", stat.S_IFCHR: "a character device",
          stat.S_IFBLK: "a block device", stat.S_IFSOCK: "a socket"}
_OS_REASONS = {errno.ENOENT: "no such file", errno.ELOOP: "a symbolic link loop (too many levels of links)",
               errno.ENAMETOOLONG: "the file name is too long", errno.EACCES: "cannot be read (permission denied)",
               errno.ENOTDIR: "no such file (a part of the path is not a folder)"}
#: Longest path shown whole in a message; a longer one is cut in the middle (a 5000-character
#: name stays readable and the line stays a line).
SHOWN = 160


def shown(path) -> str:
    text = str(path)
    return text if len(text) <= SHOWN else f"{text[:80]}...{text[-60:]} ({len(text)} characters)"


def _refuse(path, message: str) -> NoReturn:
    raise UserError(f"{shown(path)}: {message}") from None


def check_input(path, what: str, limit: int | None = None) -> os.stat_result:
    """The stat of `path` if it is a regular file (after symlinks) within the cap of its kind;
    otherwise a one-line UserError naming it."""
    limit = LIMITS.get(what, LIMITS["CSV"]) if limit is None else limit
    try:
        st = os.stat(path)
    except OSError as exc:
        _refuse(path, _OS_REASONS.get(exc.errno or 0, f"cannot be read ({exc.strerror})"))
    if not stat.S_ISREG(st.st_mode):
        kind = _KINDS.get(stat.S_IFMT(st.st_mode), "not a regular file")
        _refuse(path, f"is {kind}, expected a {what} file")
    if st.st_size > limit:
        _refuse(path, f"is {st.st_size} bytes; a {what} file may hold at most {limit}")
    return st


@overload
def read_input(path, what: str, limit: int | None = None, binary: Literal[False] = False) -> str: ...


@overload
def read_input(path, what: str, limit: int | None = None, *, binary: Literal[True]) -> bytes: ...


def read_input(path, what: str, limit: int | None = None, binary: bool = False) -> str | bytes:
    """The content of a file the user named: text (UTF-8) or bytes, read only if `check_input`
    accepts it, and never more than its cap."""
    limit = LIMITS.get(what, LIMITS["CSV"]) if limit is None else limit
    check_input(path, what, limit)
    try:
        # O_NONBLOCK: a FIFO swapped in after the check opens without waiting for a writer, and the
        # fstat below refuses it; O_NOCTTY: a terminal device never becomes our controlling one.
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | os.O_NOCTTY | os.O_CLOEXEC)
    except OSError as exc:
        _refuse(path, _OS_REASONS.get(exc.errno or 0, f"cannot be read ({exc.strerror})"))
    with os.fdopen(fd, "rb") as fh:
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            _refuse(path, f"is not a regular file, expected a {what} file")
        os.set_blocking(fd, True)
        data = fh.read(limit + 1)
    if len(data) > limit:
        _refuse(path, f"holds more than {limit} bytes, the most a {what} file may hold")
    if binary:
        return data
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        _refuse(path, f"is not UTF-8 text (byte {exc.start})")


# --- single files ----------------------------------------------------------------------------

_TAG = ".vmscap-"


def _lock(fd: int, wait: bool = True) -> bool:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | (0 if wait else fcntl.LOCK_NB))
        return True
    except BlockingIOError:
        return False


def _owned(st: os.stat_result) -> bool:
    return st.st_uid == os.getuid()


def _stale(path: Path) -> bool:
    """True if `path` is a temporary of ours whose writer is gone: a regular file or folder we own,
    not a symlink, whose lock nobody holds."""
    try:
        st = os.lstat(path)
    except OSError:
        return False
    if not _owned(st) or stat.S_ISLNK(st.st_mode):
        return False
    # a stage folder is locked itself (an earlier version's by a `.lock` inside it): a folder
    # whose lock nobody holds is a dead run's, however it died, and goes at once
    target = path / ".lock" if stat.S_ISDIR(st.st_mode) and os.path.lexists(path / ".lock") else path
    try:
        fd = os.open(target, os.O_RDONLY | os.O_NOFOLLOW | os.O_CLOEXEC | os.O_NONBLOCK)
    except OSError:
        return False
    try:
        if stat.S_ISDIR(os.fstat(fd).st_mode):
            return _lock(fd, wait=False)
        return stat.S_ISREG(os.fstat(fd).st_mode) and _lock(fd, wait=False)
    finally:
        os.close(fd)  # the probe's lock goes with it


def remove_stale_files(folder: Path, name: str) -> list[Path]:
    """Remove the temporaries of `folder/name` left by writers that died (kill -9 mid-write):
    this version's (locked while written) and the unlocked mkstemp names of earlier versions."""
    removed: list[Path] = []
    patterns = (f".{name}{_TAG}*.part*", f".{name}.????????.part*")
    try:
        candidates = {p for pattern in patterns for p in Path(folder).glob(pattern)}
    except OSError:
        return removed
    for path in sorted(candidates):
        if _stale(path) and path.is_file():
            path.unlink(missing_ok=True)
            removed.append(path)
    return removed


def make_folder(folder: Path) -> list[Path]:
    """Create `folder` and its missing parents; returns those created (to remove on failure)."""
    created, probe = [], Path(folder)
    while not probe.exists():
        created.append(probe)
        probe = probe.parent
    if not probe.is_dir():
        raise UserError(f"{shown(folder)}: {shown(probe)} is not a folder")
    for path in reversed(created):
        try:
            path.mkdir()
        except FileExistsError:
            pass
        except OSError as exc:
            _remove_empty(created)
            raise UserError(f"{shown(folder)}: cannot create the folder ({exc.strerror})") from None
    return created


def _remove_empty(folders) -> None:
    for path in folders:  # deepest first
        try:
            path.rmdir()
        except OSError:
            pass


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path next to `path`; rename it to `path` when the block completes.

    An error or an interrupt inside the block leaves the old file (if any) as it was, no partial
    file and no folder this call created; a kill leaves a locked-while-alive temporary that the
    next write of the same file removes.
    """
    path = Path(path)
    created = make_folder(path.parent)
    remove_stale_files(path.parent, path.name)
    try:
        with signals_deferred():  # never a temporary unlocked while its writer lives
            fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}{_TAG}", suffix=".part" + path.suffix)
            _lock(fd)
    except OSError as exc:
        _remove_empty(created)
        raise UserError(f"{shown(path)}: cannot write ({exc.strerror})") from None
    done = False
    try:
        yield Path(tmp)
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; a result file gets the usual mode
        os.replace(tmp, path)
        done = True
    except OSError as exc:
        if exc.filename not in (None, tmp, str(tmp)):  # a failed write has no file name
            raise
        raise UserError(f"{shown(path)}: cannot write ({exc.strerror})") from None
    finally:
        Path(tmp).unlink(missing_ok=True)
        os.close(fd)
        if not done:
            _remove_empty(created)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def atomic_write(path: str | Path, data: str | bytes) -> Path:
    """Write text or bytes to `path` atomically."""
    with atomic_path(path) as tmp:
        (tmp.write_bytes if isinstance(data, bytes) else tmp.write_text)(data)
    return Path(path)


# --- sets of files ---------------------------------------------------------------------------

_STAGE = ".vmscap-stage-"
#: A stage being made: created, locked, then renamed to its `_STAGE` name (signals held), so that
#: a stage never exists unlocked while its run lives. One left behind was cut by SIGKILL in those
#: microseconds; a minute spares a live one.
_NEW = ".vmscap-new-"
_MANIFEST = ".commit"


@contextmanager
def _folders_locked(targets):
    """Hold the folders of `targets` (flock on each folder itself, in one order: no deadlock) while
    a set moves into them: two commits into one folder come one after the other, each whole."""
    folders = sorted({Path(t).parent for t in targets})
    fds = []
    try:
        for folder in folders:
            folder.mkdir(parents=True, exist_ok=True)
            fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
            fds.append(fd)
            _lock(fd)
        yield
    finally:
        for fd in fds:
            os.close(fd)


def _anchor(folder: Path) -> Path:
    """The nearest existing ancestor of `folder` (itself if it exists): where its stage lives, on
    the same file system as every file it will hold, so that the final moves are renames."""
    probe = Path(os.path.abspath(folder))
    try:
        while not probe.exists():
            probe = probe.parent
    except OSError as exc:  # a name too long, a loop of links
        raise UserError(f"{shown(folder)}: cannot write there ({exc.strerror})") from None
    if not probe.is_dir():
        raise UserError(f"{shown(folder)}: {shown(probe)} is not a folder")
    return probe


def check_writable(target: str | Path, option: str = "", folder: bool = False) -> None:
    """Fail now, before the work, if `target` (a file or folder to be) cannot be written: its
    nearest existing folder is probed with a real (removed) temporary folder, since access(2)
    says yes to root on /proc and to anyone on some network mounts."""
    head = f"{option} {shown(target)}" if option else shown(target)
    anchor = _anchor(Path(target) if folder else Path(target).parent)
    try:
        with signals_deferred():  # a signal between the two would leave the probe behind
            os.rmdir(tempfile.mkdtemp(dir=anchor, prefix=f"{_TAG}probe-"))
    except OSError as exc:
        raise UserError(f"{head}: cannot write in {shown(anchor)} ({exc.strerror})") from None


class OutputSet:
    """Files that appear together or not at all (see `output_set`)."""

    def __init__(self):
        self.token = secrets.token_hex(6)
        self._stages: dict[Path, tuple[Path, int]] = {}  # anchor -> (stage folder, lock fd)
        self._files: list[tuple[Path, Path, Path]] = []  # (anchor, staged, target)
        self._folders: list[tuple[Path, Path, Path]] = []  # (anchor, staged folder, target folder)

    def path(self, target: str | Path) -> Path:
        """Where to write the file that will become `target`."""
        target = Path(os.path.abspath(target))
        anchor = _anchor(target.parent)
        stage = self._stage(anchor, target)
        staged = stage / target.relative_to(anchor)
        staged.parent.mkdir(parents=True, exist_ok=True)
        self._files.append((anchor, staged, target))
        return staged

    def folder(self, target: str | Path) -> Path:
        """Where to write files that will appear in the folder `target` (every regular file written
        there, hidden ones aside, becomes one of the set)."""
        target = Path(os.path.abspath(target))
        anchor = _anchor(target)
        staged = self._stage(anchor, target) / target.relative_to(anchor)
        staged.mkdir(parents=True, exist_ok=True)
        self._folders.append((anchor, staged, target))
        return staged

    def _stage(self, anchor: Path, target: Path) -> Path:
        if anchor not in self._stages:
            # the parent too: a run killed after creating this folder staged in the parent
            for folder in dict.fromkeys((anchor, anchor.parent)):
                remove_stale_stages(folder)
            stage = anchor / f"{_STAGE}{self.token}"
            with signals_deferred():  # never a stage without its lock, whatever signal comes
                fresh = None
                try:
                    fresh = tempfile.mkdtemp(dir=anchor, prefix=_NEW)
                    fd = os.open(fresh, os.O_RDONLY | os.O_DIRECTORY | os.O_CLOEXEC)
                    _lock(fd)
                    os.rename(fresh, stage)
                except OSError as exc:
                    if fresh is not None:
                        shutil.rmtree(fresh, ignore_errors=True)
                    raise UserError(f"{shown(target)}: cannot write in {shown(anchor)} ({exc.strerror})") from None
            self._stages[anchor] = (stage, fd)
        return self._stages[anchor][0]

    def commit(self) -> None:
        """Move every staged file into place: first the manifest (the commit point), then the
        renames; a kill after the manifest is finished by the next run (`remove_stale_stages`)."""
        for anchor, staged, target in self._folders:
            for path in sorted(staged.rglob("*")):
                rel = path.relative_to(staged)
                if path.is_file() and not path.is_symlink() and not any(p.startswith(".") for p in rel.parts):
                    self._files.append((anchor, path, target / rel))
        self._folders.clear()
        if not self._files:
            return
        home = next(iter(self._stages.values()))[0]
        entries = [[str(anchor), str(staged.relative_to(self._stages[anchor][0]))] for anchor, staged, _ in self._files]
        missing = [t for _, s, t in self._files if not s.is_file()]
        if missing:
            raise RuntimeError(f"output set: {missing[0]} was never written")
        targets = [t for _, _, t in self._files]
        # the targets' folders held, and no signal between the manifest and the last rename: the
        # set arrives whole, after or before another's, never mixed with it
        with signals_deferred(), _folders_locked(targets):
            taken = next((t for t in targets if os.path.isdir(t) and not os.path.islink(t)), None)
            if taken is not None:  # refused before anything moves: no file of the set arrives
                raise UserError(f"{shown(taken)}: is a folder; cannot write the file there")
            atomic_write(home / _MANIFEST, json.dumps({"token": self.token, "files": entries}))
            _roll_forward(home, locked=True)
            self.close()

    def close(self) -> None:
        """Remove the stages (what is still in them was not committed) and release their locks:
        the folder while still locked, so that no one sees it unlocked and half removed."""
        with signals_deferred():
            for stage, fd in self._stages.values():
                shutil.rmtree(stage, ignore_errors=True)
                os.close(fd)
            self._stages.clear()

    def shown(self, message: str) -> str:
        """`message` with every staged path replaced by its target: a message names the user's
        file, never the hidden stage."""
        for _, staged, target in sorted(self._files, key=lambda f: -len(str(f[1]))):
            message = message.replace(str(staged), str(target))
        for anchor, (stage, _) in self._stages.items():
            message = message.replace(str(stage), str(anchor))
        return message


def _roll_forward(home: Path, locked: bool = False) -> None:
    """Move the files a manifest lists into place. Only folders named like this stage, owned by
    this user, and only paths inside their own anchor: a manifest planted by someone else moves
    nothing of theirs over anything of ours. A dead run's set (`locked` False: its targets' folders
    are taken here) is finished late only if no file of it was written since its manifest: the
    whole set or none of it, never a mix of two runs'."""
    try:
        manifest = json.loads((home / _MANIFEST).read_text())
        token = manifest["token"]
        entries = [(Path(a), Path(r)) for a, r in manifest["files"]]
        since = os.stat(home / _MANIFEST).st_mtime
    except (OSError, ValueError, KeyError, TypeError):
        return
    if not locked:
        entries = [(a, r) for a, r in entries if not r.is_absolute() and ".." not in r.parts]
        with _folders_locked([a / r for a, r in entries]):
            newer = False
            for anchor, rel in entries:
                with contextlib.suppress(OSError):
                    newer = newer or os.stat(anchor / rel).st_mtime > since
            if not newer:
                _roll_forward(home, locked=True)
        return
    for anchor, rel in entries:
        stage = anchor / f"{_STAGE}{token}"
        if rel.is_absolute() or ".." in rel.parts:
            continue
        try:
            st = os.lstat(stage)
        except OSError:
            continue
        if not stat.S_ISDIR(st.st_mode) or not _owned(st):
            continue
        staged, target = stage / rel, anchor / rel
        if not staged.is_file() or staged.is_symlink():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        os.replace(staged, target)


def remove_stale_stages(anchor: Path) -> None:
    """Stages in `anchor` whose run died: finished if they hold a manifest (the kill came during
    the final moves), removed otherwise."""
    try:
        stages = sorted(Path(anchor).glob(f"{_STAGE}*"))
        fresh = sorted(Path(anchor).glob(f"{_NEW}*"))
    except OSError:
        return
    for stage in stages:
        if _stale(stage):
            if (stage / _MANIFEST).is_file():
                _roll_forward(stage)
            shutil.rmtree(stage, ignore_errors=True)
    for folder in fresh:
        with contextlib.suppress(OSError):
            st = os.lstat(folder)
            if stat.S_ISDIR(st.st_mode) and _owned(st) and time.time() - st.st_mtime > 60 and _stale(folder):
                shutil.rmtree(folder, ignore_errors=True)


@contextmanager
def output_set():
    """A set of output files written together: `with output_set() as out: write(out.path(target))`
    for each file; they appear at their targets when the block completes, none if it fails or is
    interrupted. An OSError while writing a staged file is reported against its target."""
    files = OutputSet()
    try:
        yield files
        files.commit()
    except UserError as exc:  # e.g. a staged file's atomic_write: said of its target
        text = files.shown(str(exc))
        if text == str(exc):
            raise
        raise UserError(text) from None
    except OSError as exc:
        target = next((t for _, s, t in files._files if str(exc.filename or "").startswith(str(s))), None)
        if target is None and exc.filename is None and files._files:
            # a write that failed (ENOSPC, EIO) has no file name: the set's folder is what failed
            folders = {t.parent for _, _, t in files._files}
            target = folders.pop() if len(folders) == 1 else files._files[0][2]
        if target is None:
            raise
        raise UserError(f"{shown(target)}: cannot write ({exc.strerror or type(exc).__name__})") from None
    finally:
        files.close()


def read_csv_rows(path: Path, expected: str) -> tuple[list[str], list[list[str]]]:
    """A CSV the user named, read as `read_input` reads it: its header's names (stripped) and its
    non-blank rows; an empty file is one line saying what was `expected` instead."""
    import csv

    from .errors import UserError

    # a spreadsheet's "CSV UTF-8" starts with a byte-order mark: else the first column is "\ufefft"
    text = read_input(path, "CSV").removeprefix("\ufeff")
    rows = [r for r in csv.reader(text.splitlines()) if r and any(c.strip() for c in r)]
    if not rows:
        raise UserError(f"{path}: empty file; expected {expected}")
    return [h.strip() for h in rows[0]], rows[1:]
