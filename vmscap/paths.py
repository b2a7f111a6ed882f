"""Where files named by a scenario may live.

A scenario is data, and so is a URDF: neither may make vmscap read a file elsewhere (a URDF that
points at /etc/passwd or ../../ would otherwise end up parsed, or embedded in a replay's HTML).
Files resolve only inside the scenario's own folder (and a URDF's own folder, for its meshes),
vmscap's models folder, the installed robot-description packages, and the folders the user names:
`--allow-path DIR` on the command line, or `VMSCAP_ALLOW_PATH` (folders separated by ":") in the
environment, which the API and a sweep's workers read too.

There is deliberately no scenario key for this: a scenario that could widen its own confinement
would make the confinement nothing against a scenario from someone else.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from functools import lru_cache
from pathlib import Path

ENVIRONMENT = "VMSCAP_ALLOW_PATH"
_USER: list[tuple[Path, ...]] = []  # the roots of the `allowing` blocks in force, innermost last


@lru_cache(maxsize=1)
def robot_data_roots() -> tuple[Path, ...]:
    """The installed example-robot-data model folders, if the package is there."""
    try:
        from example_robot_data import robots_loader
    except ImportError:  # pragma: no cover - it is a dependency
        return ()
    roots = []
    for name in ("EXAMPLE_ROBOT_DATA_MODEL_DIR", "EXAMPLE_ROBOT_DATA_SOURCE_DIR"):
        folder = getattr(robots_loader, name, None)
        if folder and Path(folder).is_dir():
            roots.append(Path(folder).resolve())
    try:
        roots.append(Path(robots_loader.getModelPath("")).resolve())
    except (OSError, ValueError, IOError):
        pass
    return tuple(dict.fromkeys(roots))


def user_roots() -> tuple[Path, ...]:
    """The folders the user allowed: `--allow-path` (via `allowing`) and VMSCAP_ALLOW_PATH."""
    env = tuple(Path(p).resolve() for p in os.environ.get(ENVIRONMENT, "").split(":") if p)
    return tuple(dict.fromkeys([*(r for block in _USER for r in block), *env]))


def check_roots(folders, option: str = "--allow-path") -> tuple[Path, ...]:
    """The folders a user names, each an existing folder (a one-line error otherwise)."""
    from .errors import UserError
    from .safeio import shown

    out = []
    for folder in folders or ():
        path = Path(folder)
        try:
            ok = path.is_dir()
        except OSError:
            ok = False
        if not ok:
            raise UserError(f"{option} {shown(folder)}: not a folder")
        out.append(path.resolve())
    return tuple(out)


@contextmanager
def allowing(folders):
    """Within the block, files may also lie in `folders` (checked by `check_roots` first)."""
    _USER.append(check_roots(folders))
    try:
        yield
    finally:
        _USER.pop()


def allowed_roots(scenario: Path | None) -> tuple[Path, ...]:
    from .models import models_dir

    roots = [models_dir().resolve(), *robot_data_roots(), *user_roots()]
    if scenario is not None:
        roots.insert(0, Path(scenario).resolve().parent)
    return tuple(dict.fromkeys(roots))


def inside(target: Path, roots) -> bool:
    target = Path(target).resolve()
    return any(target == root or root in target.parents for root in roots)


def add_option(parser) -> None:
    """`--allow-path DIR` on a command's parser."""
    parser.add_argument("--allow-path", action="append", default=[], metavar="DIR",
                        help="a folder the scenario's URDFs and meshes may also lie in (repeatable)")
