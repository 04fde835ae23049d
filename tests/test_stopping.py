"""How a run's processes stop, piece by piece (tests/test_interrupt.py stops real runs).

A stop signal that lands inside numba or llvmlite is taken once the process is back in
ordinary Python, not raised there (tscl/foundation/interrupt.py): raised in llvmlite's object-cache
callback it crashed a worker with a segfault. Each such case runs in a process of its own,
since the handlers act on the whole process. Workers that do not exit on SIGTERM share one
grace period before SIGKILL (tscl/executors/local.py)."""

from __future__ import annotations

import multiprocessing as mp
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

from tscl.executors.local import end_workers

ROOT = Path(__file__).resolve().parent.parent


def _python(code: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip


# Python code with an llvmlite module's name, as native code calls back into it; the signal
# comes from inside it, and the busy wait gives the handler bytecodes to run between.
_CALLBACK = """
import os, signal, time
fake_llvmlite = {"__name__": "llvmlite.binding.executionengine", "os": os, "signal": signal,
                 "time": time}
exec('''
def callback(signum):
    os.kill(os.getpid(), signum)
    deadline = time.monotonic() + 0.3
    while time.monotonic() < deadline:
        pass
    print("the callback returned", flush=True)
''', fake_llvmlite)
callback = fake_llvmlite["callback"]
"""


def test_sigterm_inside_a_native_callback_exits_143_once_back_in_python():
    done = _python(
        _CALLBACK
        + """
from tscl.foundation.interrupt import exit_on_sigterm
with exit_on_sigterm():
    try:
        callback(signal.SIGTERM)
        time.sleep(5)  # ordinary Python: the signal comes again here
        print("never woken", flush=True)
    finally:
        print("the job's finally ran", flush=True)
"""
    )
    assert done.returncode == 143, done.stderr
    assert done.stdout.splitlines() == ["the callback returned", "the job's finally ran"]
    assert "Traceback" not in done.stderr, done.stderr


def test_ctrl_c_inside_a_native_callback_interrupts_once_back_in_python():
    done = _python(
        _CALLBACK
        + """
from tscl.foundation.interrupt import Interrupted, stop_on_signals
try:
    with stop_on_signals():
        callback(signal.SIGINT)
        time.sleep(5)
        print("never woken", flush=True)
except Interrupted as stop:
    print("interrupted by", stop, flush=True)
"""
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == ["the callback returned", "interrupted by SIGINT"]


def test_sigterm_while_numba_compiles_waits_for_the_compilation():
    # a real compilation: numba calls this overload's Python code from deep in its compiler
    done = _python(
        """
import os, signal, time
import numba
from numba.extending import overload
from tscl.foundation.interrupt import exit_on_sigterm

def noted():
    pass

@overload(noted)
def _noted_while_typing():
    os.kill(os.getpid(), signal.SIGTERM)
    deadline = time.monotonic() + 0.3
    while time.monotonic() < deadline:
        pass
    return lambda: None

@numba.njit
def uses_noted():
    noted()
    return 1

with exit_on_sigterm():
    print("compiled and ran:", uses_noted(), flush=True)
    time.sleep(5)
    print("never woken", flush=True)
"""
    )
    assert done.returncode == 143, done.stderr
    assert done.stdout.splitlines() == ["compiled and ran: 1"]
    assert "Traceback" not in done.stderr, done.stderr


def _ignore_sigterm_and_sleep(ready) -> None:
    signal.signal(signal.SIGTERM, signal.SIG_IGN)  # as a worker does while numba compiles
    ready.send(True)
    time.sleep(60)


def test_workers_that_outlast_sigterm_share_one_grace_before_sigkill():
    context = mp.get_context("fork")  # a sleeping child needs nothing spawn would give it
    workers, readies = [], []
    for _ in range(3):
        ready, child_end = context.Pipe(duplex=False)
        workers.append(context.Process(target=_ignore_sigterm_and_sleep, args=(child_end,)))
        readies.append(ready)
        workers[-1].start()
    for ready in readies:
        assert ready.poll(10) and ready.recv()
    started = time.monotonic()
    end_workers(workers, finished=False, grace=2.0)
    took = time.monotonic() - started
    assert [w.exitcode for w in workers] == [-signal.SIGKILL] * 3
    # one grace for all is 2 s plus the signals' delivery, one each would be 6 s: the bound
    # halfway leaves 2 s for a busy machine's scheduling of three SIGKILLs and joins (with a
    # grace of 0.5 s and a bound of 1.2 s, 1.24 s was measured at load 8 to 25)
    assert 2.0 <= took < 4.0, f"{took:.2f} s (one grace each would be 6 s)"
