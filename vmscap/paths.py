"""Where files named by a scenario may live.

A scenario is data, and so is a URDF: neither may make vmscap read a file elsewhere (a URDF that
points at /etc/passwd or ../../ would otherwise end up parsed, or embedded in a replay's HTML).
Files resolve only inside the scenario's own folder, vmscap's models folder and the installed
robot-description packages.
"""

from __future__ import annotations

from functools import lru_cache
from pathlib import Path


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


def allowed_roots(scenario: Path | None) -> tuple[Path, ...]:
    from .models import models_dir

    roots = [models_dir().resolve(), *robot_data_roots()]
    if scenario is not None:
        roots.insert(0, Path(scenario).resolve().parent)
    return tuple(roots)


def inside(target: Path, roots) -> bool:
    target = Path(target).resolve()
    return any(target == root or root in target.parents for root in roots)
