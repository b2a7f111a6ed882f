"""Where vmscap's own files are, and where the files a URDF names may live.

A scenario names its URDFs: they are the user's files, anywhere the user keeps them. A URDF names
meshes in turn, and those end up read and embedded in a replay's HTML; a URDF is data, and must
not make vmscap read a file elsewhere (`/etc/passwd`, `../../`). So the meshes a URDF names
resolve (by Pinocchio's own rules, `urdfcheck`) only inside the URDF's own folder tree, vmscap's
models folder, the installed robot-description packages, and the folders the user names:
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

PACKAGE_DIR = Path(__file__).resolve().parent
ENVIRONMENT = "VMSCAP_ALLOW_PATH"
_USER: list[tuple[Path, ...]] = []  # the roots of the `allowing` blocks in force, innermost last


def models_dir() -> Path:
    """The folder holding the shipped URDFs and scenarios.

    A wheel carries them inside the package (`vmscap/models`); a source checkout has them at the
    repository's top level (`models/`), next to the package.
    """
    for candidate in (PACKAGE_DIR / "models", PACKAGE_DIR.parent / "models"):
        if (candidate / "vms_planar.urdf").is_file():
            return candidate
    raise FileNotFoundError("vmscap's models folder is missing from this installation")


def shipped_scenario(name: str = "thesis_sim1.toml") -> Path:
    """A scenario shipped with vmscap (default: the thesis's Simulation 1, which the CLI runs
    when no scenario is given)."""
    return models_dir() / "scenarios" / name


def default_scenario() -> Path:
    """The shipped scenario the commands run without one: the thesis's Simulation 1."""
    return shipped_scenario()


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


@contextmanager
def using_roots(folders):
    """Within the block, files may also lie in `folders`, already checked by the process that
    passes them on (a sweep's parent to its workers)."""
    _USER.append(tuple(Path(f) for f in folders))
    try:
        yield
    finally:
        _USER.pop()


def allowed_roots(folder: Path | None = None) -> tuple[Path, ...]:
    """Where a URDF's meshes may lie: vmscap's models, the robot-data packages, the user's
    roots, and `folder` (the URDF's own, which `urdfcheck` adds itself)."""
    roots = [models_dir().resolve(), *robot_data_roots(), *user_roots()]
    if folder is not None:
        roots.insert(0, Path(folder).resolve())
    return tuple(dict.fromkeys(roots))


def inside(target: Path, roots) -> bool:
    target = Path(target).resolve()
    return any(target == root or root in target.parents for root in roots)


def add_option(parser) -> None:
    """`--allow-path DIR` on a command's parser."""
    parser.add_argument("--allow-path", action="append", default=[], metavar="DIR",
                        help="a folder the meshes a URDF names may also lie in (repeatable)")
