"""Child processes that never outlive vmscap, and the signals that stop vmscap cleanly.

vmscap starts children (the replay's web server, a sweep's workers). Each asks the kernel to kill
it when its parent dies (`die_with_parent`, Linux's PR_SET_PDEATHSIG), so that a `kill -9` of vmscap,
which runs no cleanup at all, still takes them along; on other systems the parent's own cleanup is
all there is. In vmscap itself SIGTERM and SIGHUP (the terminal closing) stop a command the way
Ctrl-C does (`stop_signals`): the `finally` blocks run, the children are stopped, no output is
half written.

Wall time. A command and a fit each run under a cap (`wall_time`): the loops that can run long
(an integration's right-hand sides, a fit's residuals) ask `check_wall_time()`, which stops the
work with a one-line error saying what ran out and what to reduce.
"""

from __future__ import annotations

import ctypes
import functools
import os
import signal
import sys
import threading
import time
from contextlib import contextmanager
from contextvars import ContextVar
from typing import Callable

from .errors import UserError

_PR_SET_PDEATHSIG = 1


class Interrupted(KeyboardInterrupt):
    """Ctrl-C, SIGTERM or SIGHUP: the command stops; the exit code is 128 + the signal's number."""

    def __init__(self, signum: int = signal.SIGINT):
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def die_with_parent(parent_pid: int | None, sig: int = signal.SIGKILL) -> bool:
    """In a child: be sent `sig` when the parent dies (Linux); exit at once if it already has
    (between the fork and this call). Returns whether the kernel took the request."""
    ok = False
    if sys.platform.startswith("linux"):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            ok = libc.prctl(_PR_SET_PDEATHSIG, int(sig), 0, 0, 0) == 0
        except (OSError, AttributeError):  # pragma: no cover - a libc without prctl
            ok = False
    if parent_pid is not None and os.getppid() != parent_pid:
        os._exit(1)  # orphaned already: nobody will read what we do
    return ok


@contextmanager
def stop_signals():
    """Within the block (main thread only), SIGINT, SIGTERM and SIGHUP raise `Interrupted`.

    SIGINT and SIGTERM are taken even if they were ignored (a background job of a script starts
    with SIGINT ignored, and should still stop on it); SIGHUP is left alone if ignored, so that
    `nohup vmscap ...` still survives the terminal.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    stopping = []

    def handler(signum, frame):
        # once: a signal repeated while the first one's stop runs would cut its cleanup short
        # (SIGTERM every half millisecond left stage folders behind)
        if not stopping:
            stopping.append(signum)
            raise Interrupted(signum)

    saved = {}
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        if sig == signal.SIGHUP and signal.getsignal(sig) == signal.SIG_IGN:
            continue
        saved[sig] = signal.signal(sig, handler)
    try:
        yield
    finally:
        for sig, old in saved.items():
            signal.signal(sig, old)


@contextmanager
def signals_deferred():
    """SIGINT, SIGTERM and SIGHUP held back within the block, delivered as it ends: for the few
    system calls that must not be cut apart (a stage folder and its lock, a commit's renames, a
    cleanup), however often the signal comes. SIGKILL cannot be held; nothing else is."""
    held = {signal.SIGINT, signal.SIGTERM, signal.SIGHUP}
    old = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def ignore_stop_signals() -> None:
    """In a child that its parent stops: the terminal's Ctrl-C and hang-up reach the whole
    foreground process group, and a child dying of them first would look like a crash; the parent
    decides."""
    for sig in (signal.SIGINT, signal.SIGHUP):
        signal.signal(sig, signal.SIG_IGN)


class WallTimeExceeded(UserError):
    """A command or a fit took longer than its cap: the message says which and what to reduce."""


#: The caps in force, innermost last: (deadline on time.monotonic(), seconds, what, what to reduce)
_CAPS: ContextVar[tuple] = ContextVar("vmscap_wall_time", default=())


@contextmanager
def wall_time(seconds: float, what: str, reduce: str):
    """Within the block, `check_wall_time()` raises WallTimeExceeded once `seconds` have passed:
    "{what} stopped after {seconds} s of wall time: {reduce}". Caps nest; the earliest counts."""
    token = _CAPS.set((*_CAPS.get(), (time.monotonic() + seconds, seconds, what, reduce)))
    try:
        yield
    finally:
        _CAPS.reset(token)


def capped(seconds: Callable[[], float], what: str, reduce: str):
    """A function run under `wall_time(seconds(), what, reduce)`: the cap read at each call (a
    module constant, which a test may lower)."""
    def decorate(function):
        @functools.wraps(function)
        def wrapper(*args, **kwargs):
            with wall_time(seconds(), what, reduce):
                return function(*args, **kwargs)
        return wrapper
    return decorate


def check_wall_time() -> None:
    caps = _CAPS.get()
    if not caps:
        return
    now = time.monotonic()
    for deadline, seconds, what, reduce in caps:
        if now > deadline:
            raise WallTimeExceeded(f"{what} stopped after {seconds:g} s of wall time (its cap): {reduce}")
