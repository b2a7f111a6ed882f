"""Many fits at once: each case's fit runs its own code (`nonlinear.fit`) in a thread of its own,
and the simulations they ask for are gathered into batches, one integration for all of them.

A fit alternates a little numpy (its Levenberg-Marquardt step) with a simulation of its closed
loop and sensitivities (`variational`), and a batch of K cases costs far less than K runs of one:
Python's overhead per right-hand side is paid once per batch, not per case. So the fits run in
threads, one computing at a time (a fit gives its turn up only when it waits: the fits share the
scenario's models and Pinocchio's workspaces), each simulation request waits, and when every live
fit waits the last one to arrive runs the batch for all (`Gathering.ask`).
The fits' code is the one a single fit runs: each case's numbers are its own, up to the shared
step sequence of the batch (the motion at its tolerance).

Requests that cannot share a batch (another scenario's configuration, capture or controller, other
sample times or tolerances) go in batches of their own. A batch shares its step sizes, so one
case that needs tiny steps (a runaway closed loop) would slow all: a batch has a cap on its
evaluations, and past it each request runs alone; a case that needed more than the cap alone
runs alone from then on.
"""

from __future__ import annotations

import contextvars
import threading
from typing import Callable, Sequence

import numpy as np

from ..batch import Cases
from ..errors import SimulationError

#: A batch that evaluates its right-hand side more than this many times is split (a 10 s capture
#: takes a few hundred; only a closed loop running away takes thousands).
BATCH_EVALUATIONS = 4000

_current: contextvars.ContextVar["Gathering | None"] = contextvars.ContextVar("vmscap_gathering", default=None)
#: The index of the task a thread runs: a batch's rows in the tasks' order, not the threads' arrival
#: (a row's last bits may depend on its place in the batch's arrays: a sweep run twice writes the
#: same table to the bit)
_task: contextvars.ContextVar[int] = contextvars.ContextVar("vmscap_task", default=0)


def current() -> "Gathering | None":
    """The gathering this thread's simulations go to (None: run them here and now)."""
    return _current.get()


class _Request:
    def __init__(self, key, cases: Cases, times, inertial, scale, sensitivities: bool, tolerances: dict,
                 budget: int | None):
        self.key, self.cases, self.times, self.budget = key, cases, times, budget
        self.inertial, self.scale, self.sensitivities, self.tolerances = inertial, scale, sensitivities, tolerances
        self.thread = threading.get_ident()
        self.order = _task.get()  # the task's place: batches list their rows in it, whoever asked first
        self.result = None
        self.error: BaseException | None = None
        self.done = False


class Gathering:
    """Simulation requests of many threads, run in batches when every live thread waits."""

    def __init__(self, threads: int):
        self._live = threads
        self._pending: list[_Request] = []
        self._lock = threading.Condition()
        self._models: dict = {}  # key -> the ClosedLoopSensitivities its batches run on
        self._alone: set = set()  # threads whose case outruns a batch: their requests run alone
        # one fit computes at a time, and gives its turn up only while it waits for a batch: the
        # fits share the scenario's models (Pinocchio's workspaces among them), which must not see
        # two fits' calls interleaved as the GIL's switches would interleave them
        self._turn = threading.Lock()
        self.batches = 0

    def take_turn(self) -> None:
        self._turn.acquire()

    def end_turn(self) -> None:
        self._turn.release()

    def ask(self, key, make_model: Callable, cases: Cases, times, inertial, scale, sensitivities: bool,
            tolerances: dict, budget: int | None = None):
        """`model.run(cases, times, ...)` of the `ClosedLoopSensitivities` that make_model() builds
        (one per key), in a batch with the other threads' requests of the same key; raises what the
        run of these cases alone (within `budget` right-hand sides) would raise."""
        request = _Request(key, cases, np.asarray(times, float), inertial, np.asarray(scale, float), sensitivities,
                           tolerances, budget)
        with self._lock:
            if key not in self._models:
                self._models[key] = make_model()
            self._pending.append(request)
            if len(self._pending) >= self._live:
                self._flush()
            waiting = not request.done
            if waiting:  # another fit may compute until it too waits
                self._turn.release()
            while not request.done:
                self._lock.wait()
        if waiting:  # the turn back, the condition's lock released first (the other order deadlocks)
            self._turn.acquire()
        if request.error is not None:
            raise request.error
        return request.result

    def leave(self) -> None:
        """A thread's fit has ended: the others no longer wait for it."""
        with self._lock:
            self._live -= 1
            if self._pending and len(self._pending) >= self._live:
                self._flush()

    def _flush(self) -> None:
        """Run every pending request (the lock held: every other live thread waits anyway); every
        request leaves done, with its result or its error, whatever happens."""
        pending, self._pending = sorted(self._pending, key=lambda r: r.order), []
        groups: dict = {}
        for request in pending:
            alone = request.thread in self._alone
            key = (request.key, request.sensitivities, request.inertial is None, request.budget,
                   request.thread if alone else None)
            groups.setdefault(key, []).append(request)
        try:
            for requests in groups.values():
                try:
                    self._run(self._models[requests[0].key], requests)
                except BaseException as exc:  # noqa: BLE001 - handed to the fits that asked
                    for r in requests:
                        if not r.done:
                            r.error, r.done = exc, True
        finally:
            for r in pending:
                if not r.done:
                    r.error, r.done = RuntimeError("a batched simulation was interrupted"), True
            self._lock.notify_all()

    def _run(self, model, requests: Sequence[_Request]) -> None:
        self.batches += 1
        first = requests[0]
        if len(requests) > 1:
            sizes = [len(r.cases) for r in requests]
            cases = Cases(*(np.concatenate([getattr(r.cases, f) for r in requests])
                            for f in ("velocity", "inertia", "guess")))
            inertial = None if first.inertial is None else np.concatenate([r.inertial for r in requests])
            scale = np.concatenate([np.broadcast_to(r.scale, (n, len(r.scale))) for r, n in zip(requests, sizes)])
            try:
                run = model.run(cases, first.times, inertial=inertial, sensitivities=first.sensitivities, scale=scale,
                                budget=_capped(first.budget), **first.tolerances)
            except (SimulationError, np.linalg.LinAlgError):
                pass  # someone's case fails or outruns the batch: each alone says whose
            else:
                start = 0
                for r, n in zip(requests, sizes):
                    rows = slice(start, start + n)
                    r.result = run._replace(q=run.q[:, rows], v=run.v[:, rows],
                                            dq=None if run.dq is None else run.dq[:, rows])
                    r.done, start = True, start + n
                return
        for r in requests:
            r.result, r.error = self._alone_run(model, r)
            r.done = True

    def _alone_run(self, model, r: _Request):
        def run(budget):
            return model.run(r.cases, r.times, inertial=r.inertial, sensitivities=r.sensitivities, scale=r.scale,
                             budget=budget, **r.tolerances)

        if r.thread not in self._alone:
            try:
                return run(_capped(r.budget)), None
            except (SimulationError, np.linalg.LinAlgError):
                self._alone.add(r.thread)
        try:
            return run(r.budget), None
        except (SimulationError, np.linalg.LinAlgError) as exc:
            return None, exc


def _capped(budget: int | None) -> int:
    """A batch's budget: the cap, or the fit's own budget if that is smaller."""
    return BATCH_EVALUATIONS if budget is None else min(budget, BATCH_EVALUATIONS)


def together(tasks: Sequence[Callable[[], object]]):
    """Run the callables (each a case: its fit and whatever else) in threads whose simulations
    share batches; yields (index, True, its value) or (index, False, the exception it raised) as
    each task ends."""
    import queue

    gathering = Gathering(len(tasks))
    finished: queue.SimpleQueue = queue.SimpleQueue()

    def work(i: int, task) -> None:
        _current.set(gathering)
        _task.set(i)
        gathering.take_turn()
        try:
            outcome = (i, True, task())
        except BaseException as exc:  # noqa: BLE001 - the task's failure is its result
            outcome = (i, False, exc)
        finally:
            gathering.end_turn()
            gathering.leave()
        finished.put(outcome)

    for i, task in enumerate(tasks):
        threading.Thread(target=work, args=(i, task), daemon=True).start()
    for _ in tasks:
        yield finished.get()
