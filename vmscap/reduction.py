"""A constant linear map of coordinates, q = T r: the assumed modes' chain angles from the modal
coordinates (`vmscap.flexible`), applied by `vmscap.reduced`. Plain data: numpy only."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True, eq=False)
class Reduction:
    """q = T r: T (nv_full, nv_reduced) and the reduced coordinates' names, in order."""

    T: np.ndarray
    names: tuple[str, ...]

    @classmethod
    def from_entries(cls, full_names, names, entries: dict) -> "Reduction":
        """T from {(full coordinate, reduced coordinate): coefficient}; a full coordinate that is also
        a reduced one and has no entry passes through (coefficient 1)."""
        full, names = list(full_names), tuple(names)
        T = np.zeros((len(full), len(names)))
        for (row, col), value in entries.items():
            T[full.index(row), names.index(col)] = value
        for i, name in enumerate(full):
            if name in names and not any(r == name for r, _ in entries):
                T[i, names.index(name)] = 1.0
        if np.any(~T.any(axis=1)):
            missing = [full[i] for i in np.flatnonzero(~T.any(axis=1))]
            raise ValueError(f"coordinates {missing} follow no reduced coordinate")
        return cls(T, names)

    def extended(self, full_names) -> "Reduction":
        """The same map on a larger model whose extra coordinates (appended after these: a satellite,
        a hinge) pass through unchanged."""
        extra = list(full_names)[self.T.shape[0]:]
        T = np.zeros((self.T.shape[0] + len(extra), self.T.shape[1] + len(extra)))
        T[: self.T.shape[0], : self.T.shape[1]] = self.T
        T[self.T.shape[0]:, self.T.shape[1]:] = np.eye(len(extra))
        return Reduction(T, self.names + tuple(extra))
