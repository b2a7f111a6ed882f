"""Many capture cases of one scenario at once: one integration of N post-capture closed loops.

A fit's sensitivities and a sweep ask for the same capture again and again with another
satellite velocity, mass or guessed mass. Alone, each case pays Python's overhead on every
right-hand side; together, each right-hand side is one call of Pinocchio's parallel ABA per
distinct mass (`Multibody.forward_dynamics_many`), and all cases share the step sequence of
`rk.dop853` (chosen for the least accurate of them).

Cases differ in the satellite's pre-impact velocity, its mass and the controller's guessed mass;
they share the scenario's geometry, capture model (``weld`` or ``hinge``: single Pinocchio trees),
gains and desired motion. The thesis's ``pinv`` model is not a tree: run it case by case
(`Scenario.run`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import SimulationError, UserError
from .rk import StepFailure, dop853
from .simulate import evaluation_budget, time_grid


@dataclass(frozen=True)
class Cases:
    """N variants of a scenario: satellite velocity (N, 3), satellite mass (N,), guessed mass (N,)."""

    velocity: np.ndarray
    mass: np.ndarray
    guess_mass: np.ndarray

    @classmethod
    def of(cls, scenario, velocity=None, mass=None, guess_mass=None, n: int | None = None) -> "Cases":
        """Broadcast per-case values against the scenario's (None = the scenario's own)."""
        guess = scenario.spec.control.guess_mass if scenario.spec.control else None
        fields = {"velocity": (velocity, scenario.psidot0, (3,)), "mass": (mass, scenario.satellite.mass, ()),
                  "guess_mass": (guess_mass, scenario.satellite.mass if guess is None else guess, ())}
        sizes = [len(np.atleast_2d(v) if k == "velocity" else np.atleast_1d(v))
                 for k, (v, _, _) in fields.items() if v is not None]
        n = n or max(sizes, default=1)
        out = {}
        for key, (value, default, shape) in fields.items():
            value = np.asarray(default if value is None else value, float)
            out[key] = np.broadcast_to(value, (n, *shape)).copy()
        return cls(**out)

    def __len__(self) -> int:
        return len(self.mass)


def _groups(values: np.ndarray) -> list[tuple[float, slice | np.ndarray]]:
    """(value, rows) for each distinct value; a slice when every row has it (no copies)."""
    unique = np.unique(values)
    if len(unique) == 1:
        return [(float(unique[0]), slice(None))]
    return [(float(u), np.flatnonzero(values == u)) for u in unique]


class BatchLoop:
    """The closed-loop right-hand side of N cases: computed torque (4.30) on each case's
    controller model (its guessed mass), ABA on each case's plant (its true mass)."""

    def __init__(self, scenario, cases: Cases, capture: str, control):
        if capture == "pinv":
            raise UserError("batched simulation needs a single-tree capture model (weld or hinge); "
                            "run pinv case by case")
        if control and control.model not in (None, capture):
            raise UserError(f"batched simulation needs the controller's capture model ({control.model}) "
                            f"to be the plant's ({capture})")
        self.scenario, self.cases, self.capture = scenario, cases, capture
        self._plant = {m: scenario.with_satellite(mass=m).captured(capture) for m, _ in _groups(cases.mass)}
        self.plant_groups = _groups(cases.mass)
        self.law = None
        if control:
            reference = next(iter(self._plant.values()))
            self.law = scenario.controller(reference, control).law
            self._model = {m: scenario.with_satellite(mass=m).captured(capture) for m, _ in _groups(cases.guess_mass)}
            self.control_groups = _groups(cases.guess_mass)
            self._key = tuple(int(i) for i in self.law.actuated)
        self.n = next(iter(self._plant.values())).nv
        self.calls, self.budget = 0, evaluation_budget(10.0)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return next(iter(self._plant.values())).coordinate_names

    def initial_states(self, restitution: float) -> np.ndarray:
        """(q, v) just after each case's impact, (N, 2n)."""
        rows = []
        for vel, mass in zip(self.cases.velocity, self.cases.mass):
            sc = self.scenario.with_satellite(mass=float(mass), velocity=vel)
            q, v = self._plant[float(mass)].initial_state(sc.impact(self.capture, restitution))
            rows.append(np.concatenate([q, v]))
        return np.array(rows)

    def torques(self, t: float, Q, V) -> np.ndarray:
        """Generalized forces (N, n) of the controllers on the plants' coordinates."""
        U = np.zeros_like(Q)
        if self.law is None:
            return U
        cmd = self.law.command(t, Q, V)
        r = self.law.actuated
        for mass, rows in self.control_groups:
            block = (rows, r) if isinstance(rows, slice) else np.ix_(rows, r)
            U[block] = self._model[mass].tree.actuated_inverse_dynamics_many(Q[rows], V[rows], self._key, cmd[rows])
        return U

    def __call__(self, t: float, X: np.ndarray) -> np.ndarray:
        self.calls += 1
        if self.calls > self.budget:
            raise _NonFinite(t)  # runs away: far more right-hand sides than a smooth capture needs
        n = self.n
        Q, V = X[:, :n], X[:, n:]
        U = self.torques(t, Q, V)
        dX = np.empty_like(X)
        dX[:, :n] = V
        for mass, rows in self.plant_groups:
            dX[rows, n:] = self._plant[mass].tree.forward_dynamics_many(Q[rows], V[rows], U[rows])
        return dX


def run_cases(scenario, cases: Cases, times=None, capture: str | None = None, control=None,
              restitution: float | None = None, **settings):
    """Impact and post-capture integration of every case together: (t, Q, V, loop), with
    Q, V (T, N, n) in the post-capture model's coordinates. control: as in `Scenario.run`."""
    sim = scenario.spec.with_simulation(capture=capture, restitution=restitution, **settings).simulation
    if control is None:
        control = scenario.spec.control
    loop = BatchLoop(scenario, cases, sim.capture, control or None)
    times = time_grid(sim.duration, sim.output_step) if times is None else np.asarray(times, float)
    x0 = loop.initial_states(sim.restitution)
    loop.budget = evaluation_budget(times[-1] - times[0])
    try:
        X = dop853(loop, x0, times, sim.rtol, sim.atol, _finite)
    except (StepFailure, _NonFinite) as stop:
        raise SimulationError(f"batched integration failed at t = {stop.t:.6g} s: a case's motion runs away "
                              "(run the cases one by one to find it)") from None
    n = loop.n
    return times, X[:, :, :n], X[:, :, n:], loop


class _NonFinite(Exception):
    def __init__(self, t):
        self.t = t


def _finite(t, X):
    if not np.all(np.isfinite(X)):
        raise _NonFinite(t)
