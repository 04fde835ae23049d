"""Stopping a run cleanly on Ctrl-C (SIGINT) or SIGTERM.

The `tscl run` process turns the first of those signals into `Interrupted`, raised in its main
thread, so the executor's `finally` ends the workers and the command prints how to resume; later
signals are ignored while it cleans up (a second Ctrl-C would otherwise print a traceback
halfway through). Worker processes are started with SIGINT ignored (`sigint_ignored`): a
terminal sends Ctrl-C to the whole foreground process group, and only the `tscl run` process
should act on it; it ends its workers with SIGTERM. An ignored signal stays ignored across the
exec of a spawned process (and Python keeps it ignored at startup), so the workers' own
children (evaluation shards) ignore it too, from their first instruction on.

A job killed this way loses at most its unfinished CMDP step: every store file is written
atomically, and a resumed job drops the rows written after its checkpoint (tscl/job/store.py).

Both handlers raise, and Python runs a handler between any two bytecodes of the main thread,
including in Python code that native code has called back into. An exception there cannot
unwind through the native frames: ctypes prints it and hands the native caller a garbage
result. numba does this as it loads a compiled function from its disk cache (llvmlite's object
cache callback), and a SIGTERM landing there crashed the worker with a segfault (seen in CI).
So a handler that finds itself inside numba or llvmlite asks again a moment later
(`_deferred_while_compiling`) and raises only once the process is back in ordinary Python.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Iterator
from types import FrameType

SIGNALS = (signal.SIGINT, signal.SIGTERM)

# Packages whose Python code native code calls back into (see the module's docstring).
_CALLED_FROM_NATIVE_CODE = ("numba", "llvmlite")
_ASK_AGAIN_AFTER_S = 0.05


def _inside(frame: FrameType | None, packages: tuple[str, ...]) -> bool:
    """Whether `frame` or any frame that called it runs code of one of `packages`."""
    while frame is not None:
        if frame.f_globals.get("__name__", "").partition(".")[0] in packages:
            return True
        frame = frame.f_back
    return False


def _deferred_while_compiling(signum: int, frame: FrameType | None) -> bool:
    """True when the signal arrived inside numba or llvmlite, after arranging for the same
    signal to come again shortly; the handler then returns without raising."""
    if not _inside(frame, _CALLED_FROM_NATIVE_CODE):
        return False
    again = threading.Timer(_ASK_AGAIN_AFTER_S, os.kill, (os.getpid(), signum))
    again.daemon = True  # an exit before it fires needs no second signal
    again.start()
    return True


class Interrupted(Exception):  # noqa: N818  (a stop request, not an error)
    """The run was asked to stop by `signum`."""

    def __init__(self, signum: int):
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        """The shell's convention: 128 + the signal's number (130 for SIGINT, 143 for SIGTERM)."""
        return 128 + self.signum


def _ignore_from_now_on() -> None:
    for signum in SIGNALS:
        signal.signal(signum, signal.SIG_IGN)


@contextlib.contextmanager
def stop_on_signals() -> Iterator[None]:
    """Within the block, SIGINT and SIGTERM raise `Interrupted` (once); afterwards the previous
    handlers are back unless a signal came, in which case both stay ignored until exit."""

    def handler(signum: int, frame: FrameType | None) -> None:
        if _deferred_while_compiling(signum, frame):
            return
        _ignore_from_now_on()
        raise Interrupted(signum)

    previous = {signum: signal.signal(signum, handler) for signum in SIGNALS}
    interrupted = False
    try:
        yield
    except Interrupted:
        interrupted = True
        raise
    finally:
        if not interrupted:
            for signum, old in previous.items():
                signal.signal(signum, old)


@contextlib.contextmanager
def sigint_ignored() -> Iterator[None]:
    """Processes started within the block ignore SIGINT (see the module's docstring). Keep the
    block to the starts themselves: a Ctrl-C that comes while it is open is lost."""
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def exit_on_sigterm() -> Iterator[None]:
    """Within the block SIGTERM ends this process as SystemExit (exit code 143) instead of at
    once; after it, at once again.

    For a job's worker process, which its `tscl run` ends with SIGTERM on an interrupt: the
    job's `finally` then closes its evaluation pool and the worker exits as after any job. No
    process of a run holds a named semaphore (tscl/executors/local.py, tscl/rl/eval_shards.py),
    so even a worker killed outright leaves nothing for multiprocessing's resource tracker to
    warn about. The job is left as SIGKILL leaves it: running, resumed from its last checkpoint
    by the next `tscl run`. Outside the block (a worker already exiting, running its atexit
    callbacks) a SystemExit would only interrupt those callbacks with a traceback, so there
    SIGTERM ends the process as before.
    """

    def handler(signum: int, frame: FrameType | None) -> None:
        if _deferred_while_compiling(signum, frame):
            return
        signal.signal(signal.SIGTERM, signal.SIG_IGN)  # one exit, however many signals
        raise SystemExit(128 + signum)

    previous = signal.signal(signal.SIGTERM, handler)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)
