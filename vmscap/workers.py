"""A pool of worker processes that runs one task at a time on each and reports every task.

Why not `concurrent.futures.ProcessPoolExecutor`: a worker that dies (a segfault in the C++
code, the kernel's OOM killer) breaks that pool and fails every task in flight, so the case that
crashed cannot be told from its neighbours; and stopping it on Ctrl-C waits for the running tasks.
Here each worker holds one task, so a death is that task's (it runs once more, in case the
death was not its doing, then is reported failed), and `close` kills the workers at once.

Workers are spawned (no fork of a process with OpenMP and zmq threads), ignore the terminal's
Ctrl-C and hang-up (their parent stops them), and die with their parent (`procs.die_with_parent`).
"""

from __future__ import annotations

import inspect
import multiprocessing
import os
import signal
from multiprocessing.connection import wait

from .procs import die_with_parent, ignore_stop_signals

#: A task whose worker died this many times is reported failed, not run again.
ATTEMPTS = 2


def _worker(conn, parent: int, initializer, initargs) -> None:
    die_with_parent(parent, signal.SIGKILL)
    ignore_stop_signals()
    devnull = os.open(os.devnull, os.O_WRONLY)
    os.dup2(devnull, 1)  # the parent's stdout may be JSON; nothing of a worker's belongs there
    if initializer is not None:
        initializer(*initargs)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        key, fn, args = task
        try:
            value = fn(*args)
            if inspect.isgenerator(value):  # parts of the task's result, sent as they come
                for part in value:
                    conn.send((key, (None, part)))
                value = None
            outcome = (True, value)
        except BaseException as exc:  # noqa: BLE001 - reported to the parent, which decides
            outcome = (False, exc if _picklable(exc) else RuntimeError(f"{type(exc).__name__}: {exc}"))
        conn.send((key, outcome))


def _picklable(exc) -> bool:
    import pickle

    try:
        pickle.loads(pickle.dumps(exc))
        return True
    except Exception:  # noqa: BLE001
        return False


class WorkerDied(RuntimeError):
    """The process running a task ended without an answer (a crash, a kill)."""


class Pool:
    """`with Pool(n, init, args) as pool: for key, ok, value in pool.run(tasks): ...`

    tasks: an iterable of (key, fn, args), consumed lazily (one per idle worker); fn and args
    picklable. Yields each task's key, whether it returned, and its result or exception, in the
    order they finish. A task whose fn returns a generator has each item yielded as it comes,
    as (key, None, item), before its (key, True, None)."""

    def __init__(self, workers: int, initializer=None, initargs=()):
        self.size = max(1, int(workers))
        self.initializer, self.initargs = initializer, tuple(initargs)
        self._ctx = multiprocessing.get_context("spawn")
        self._workers: dict = {}  # connection -> [process, task or None]

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def _start(self):
        parent_end, child_end = self._ctx.Pipe()
        proc = self._ctx.Process(target=_worker, args=(child_end, os.getpid(), self.initializer, self.initargs),
                                 daemon=True)
        proc.start()
        child_end.close()
        self._workers[parent_end] = [proc, None]
        return parent_end

    def run(self, tasks):
        tasks = iter(tasks)
        retry: list = []
        attempts: dict = {}

        def next_task():
            if retry:
                return retry.pop()
            return next(tasks, None)

        def give(conn):
            task = next_task()
            self._workers[conn][1] = task
            if task is None:
                self._retire(conn)
            else:
                conn.send(task)

        for _ in range(self.size):
            task = next_task()
            if task is None:
                break
            conn = self._start()
            self._workers[conn][1] = task
            conn.send(task)
        while self._workers:
            sentinels = {self._workers[c][0].sentinel: c for c in self._workers}
            for ready in wait([*self._workers, *sentinels]):
                conn = sentinels.get(ready, ready)
                if conn not in self._workers:
                    continue
                proc, task = self._workers[conn]
                try:
                    if ready is conn or conn.poll():
                        key, (ok, value) = conn.recv()
                        yield key, ok, value
                        if ok is not None:  # the task's end, not one of its parts
                            give(conn)
                        continue
                except (EOFError, OSError):
                    pass
                # the process ended without an answer: its task's death
                self._workers.pop(conn)
                conn.close()
                proc.join(timeout=5)
                if task is not None:
                    key = task[0]
                    attempts[key] = attempts.get(key, 0) + 1
                    if attempts[key] >= ATTEMPTS:
                        yield key, False, WorkerDied(_death(proc.exitcode))
                    else:
                        retry.append(task)
                pending = next_task()
                if pending is not None:  # a fresh worker in its place
                    conn = self._start()
                    self._workers[conn][1] = pending
                    conn.send(pending)

    def _retire(self, conn):
        proc, _ = self._workers.pop(conn)
        try:
            conn.send(None)
        except OSError:
            pass
        conn.close()
        proc.join(timeout=5)
        if proc.is_alive():
            proc.kill()
            proc.join()

    def close(self) -> None:
        """Kill every worker now (they hold no state worth waiting for) and reap them."""
        for conn, (proc, _) in list(self._workers.items()):
            if proc.is_alive():
                proc.kill()
        for conn, (proc, _) in list(self._workers.items()):
            proc.join(timeout=10)
            conn.close()
        self._workers.clear()


def _death(exitcode) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            name = signal.Signals(-exitcode).name
        except ValueError:
            name = f"signal {-exitcode}"
        return f"the worker process died of {name} while running this case"
    return f"the worker process exited (code {exitcode}) while running this case"
