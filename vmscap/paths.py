"""Where vmscap's own files are, and where the files a URDF names may live.

A scenario names its URDFs (anywhere the user keeps them); a URDF names meshes in turn, and those
end up read and embedded in a replay's HTML. A URDF is data: it must not make vmscap read a file
elsewhere (`/etc/passwd`, `../../`), so the meshes it names resolve only inside the URDF's own
folder tree, vmscap's models folder, the installed robot-description packages, or a root the user
names.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent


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
    except (OSError, ValueError):
        pass
    return tuple(dict.fromkeys(roots))


def allowed_roots(urdf: Path | None, extra=()) -> tuple[Path, ...]:
    """Where the meshes of a URDF may be: its folder tree, vmscap's models, the robot-data
    packages, and the user's own roots."""
    roots = [models_dir().resolve(), *robot_data_roots(), *(Path(r).resolve() for r in extra)]
    if urdf is not None:
        roots.insert(0, Path(urdf).resolve().parent)
    return tuple(roots)


def inside(target: Path, roots) -> bool:
    target = Path(target).resolve()
    return any(target == root or root in target.parents for root in roots)
