"""Many capture cases of one scenario at once: one integration of N post-capture closed loops.

A fit's sensitivities and a sweep ask for the same capture again and again with another
satellite velocity, inertia or guessed mass. Alone, each case pays Python's overhead on every
right-hand side; together, each right-hand side is one call of Pinocchio's parallel ABA per
distinct satellite (`Multibody.forward_dynamics_many`), and all cases share the step sequence of
`rk.dop853` (chosen for the least accurate of them).

Cases differ in the satellite's pre-impact twist, its inertia (or just its mass, the tensor
scaled with it) and the controller's satellite; they share the scenario's geometry, capture model
(``weld`` or ``hinge``: single Pinocchio trees, plane or space), gains and desired motion. The
thesis's ``pinv`` model is not a tree: run it case by case (`Scenario.run`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .errors import SimulationError, UserError
from .inertia import BodyInertia
from .rk import StepFailure, dop853
from .simulate import evaluation_budget, time_grid


@dataclass(frozen=True, eq=False)
class Cases:
    """N variants of a scenario: satellite twist (N, k, world axes), satellite inertia and the
    controller's satellite inertia as dynamic parameters (N, 10)."""

    velocity: np.ndarray
    inertia: np.ndarray
    guess: np.ndarray

    @classmethod
    def of(cls, scenario, velocity=None, mass=None, guess_mass=None, inertia=None, n: int | None = None) -> "Cases":
        """Broadcast per-case values against the scenario's (None = the scenario's own): twists,
        masses (the satellite's shape scaled) or dynamic parameters, guessed masses."""
        shape = scenario.satellite.inertia
        guess = scenario.spec.control.guess_mass if scenario.spec.control else None
        sizes = [len(np.atleast_2d(velocity))] if velocity is not None else []
        sizes += [len(np.atleast_1d(x)) for x in (mass, guess_mass) if x is not None]
        sizes += [len(np.atleast_2d(inertia))] if inertia is not None else []
        n = n or max(sizes, default=1)

        def params(masses, shape=shape) -> np.ndarray:
            masses = np.broadcast_to(np.asarray(masses, float), (n,))
            return np.array([shape.scaled_to(m).dynamic_parameters() for m in masses])

        twist = scenario.satellite_twist if velocity is None else np.asarray(velocity, float)
        if inertia is not None:
            theta = np.broadcast_to(np.asarray(inertia, float), (n, 10)).copy()
        else:
            theta = params(scenario.satellite.mass if mass is None else mass)
        if guess_mass is None:
            guess_mass = scenario.satellite.mass if guess is None else guess
        guess_shape = scenario.nominal or shape  # the controller's satellite: the scenario file's shape
        return cls(np.broadcast_to(twist, (n, twist.shape[-1])).copy(), theta, params(guess_mass, guess_shape))

    @property
    def mass(self) -> np.ndarray:
        return self.inertia[:, 0]

    @property
    def guess_mass(self) -> np.ndarray:
        return self.guess[:, 0]

    def __len__(self) -> int:
        return len(self.inertia)


def _groups(rows: np.ndarray) -> list[tuple[tuple, slice | np.ndarray]]:
    """(value, row indices) for each distinct row; a slice when every row has it (no copies)."""
    unique, inverse = np.unique(rows, axis=0, return_inverse=True)
    inverse = inverse.ravel()
    if len(unique) == 1:
        return [(tuple(unique[0]), slice(None))]
    return [(tuple(u), np.flatnonzero(inverse == k)) for k, u in enumerate(unique)]


class BatchLoop:
    """The closed-loop right-hand side of N cases: computed torque (4.30) on each case's
    controller model (its satellite guess), ABA on each case's plant (its true satellite)."""

    def __init__(self, scenario, cases: Cases, capture: str, control):
        if capture == "pinv":
            raise UserError("batched simulation needs a single-tree capture model (weld or hinge); "
                            "run pinv case by case")
        if control and control.model not in (None, capture):
            raise UserError(f"batched simulation needs the controller's capture model ({control.model}) "
                            f"to be the plant's ({capture})")
        self.scenario, self.cases, self.capture = scenario, cases, capture
        self.plant_groups = _groups(cases.inertia)
        self._plant = {key: self._model(key) for key, _ in self.plant_groups}
        reference = next(iter(self._plant.values()))
        self.law = None
        if control:
            self.law = scenario.controller(reference, control).law
            self.control_groups = _groups(cases.guess)
            self._control = {key: self._model(key) for key, _ in self.control_groups}
            self._key = tuple(int(i) for i in self.law.actuated)
        self.nq, self.nv = reference.nq, reference.nv
        self.layout = reference.tree.layout
        self.calls, self.budget = 0, evaluation_budget(10.0)

    def _model(self, key):
        sc = self.scenario.trial_satellite(inertia=BodyInertia.from_dynamic_parameters(key))
        return sc.captured(self.capture)

    @property
    def coordinate_names(self) -> tuple[str, ...]:
        return next(iter(self._plant.values())).coordinate_names

    def initial_states(self, restitution: float) -> np.ndarray:
        """(q, v) just after each case's impact, (N, nq + nv)."""
        rows = []
        for twist, theta in zip(self.cases.velocity, self.cases.inertia):
            sc = self.scenario.trial_satellite(inertia=BodyInertia.from_dynamic_parameters(theta), velocity=twist)
            q, v = self._plant[tuple(theta)].initial_state(sc.impact(self.capture, restitution))
            rows.append(np.concatenate([q, v]))
        return np.array(rows)

    def torques(self, t: float, Q, V) -> np.ndarray:
        """Generalized forces (N, nv) of the controllers on the plants' coordinates."""
        U = np.zeros_like(V)
        if self.law is None:
            return U
        cmd = self.law.command(t, Q, V)
        r = self.law.actuated
        for key, rows in self.control_groups:
            block = (rows, r) if isinstance(rows, slice) else np.ix_(rows, r)
            U[block] = self._control[key].tree.actuated_inverse_dynamics_many(Q[rows], V[rows], self._key, cmd[rows])
        return U

    def __call__(self, t: float, X: np.ndarray) -> np.ndarray:
        self.calls += 1
        if self.calls > self.budget:
            raise _NonFinite(t)  # runs away: far more right-hand sides than a smooth capture needs
        nq = self.nq
        Q, V = X[:, :nq], X[:, nq:]
        U = self.torques(t, Q, V)
        dX = np.empty_like(X)
        dX[:, :nq] = self.layout.configuration_rate(Q, V)
        for key, rows in self.plant_groups:
            dX[rows, nq:] = self._plant[key].tree.forward_dynamics_many(Q[rows], V[rows], U[rows])
        return dX


class BatchRun(NamedTuple):
    """Q (T, N, nq), V (T, N, nv) in the post-capture model's coordinates at the times t."""

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    loop: BatchLoop


def run_cases(scenario, cases: Cases, times=None, capture: str | None = None, control=None,
              restitution: float | None = None, **settings) -> BatchRun:
    """Impact and post-capture integration of every case together. control: as in `Scenario.run`."""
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
    nq = loop.nq
    return BatchRun(times, loop.layout.normalize(X[:, :, :nq]), X[:, :, nq:], loop)


class _NonFinite(Exception):
    def __init__(self, t):
        self.t = t


def _finite(t, X):
    if not np.all(np.isfinite(X)):
        raise _NonFinite(t)
