"""Ctrl-C and SIGTERM stop a real `tscl run` within seconds, workers included, with one line that
says how to resume, the shell's exit code and no traceback; the store stays consistent and the
next run finishes every job (tscl/foundation/interrupt.py)."""

from __future__ import annotations

import os
import pty
import re
import signal
import sys
import threading
import time
from pathlib import Path

import pytest
from helpers import (
    kill_session,
    patience,
    session_processes,
    tscl,
    tscl_background,
    wait_for,
    write_grid,
)

from tscl.job.store import JobStore, connect, job_dirs

REPO = Path(__file__).resolve().parents[1]
# The demo's grid at one seed: 23 of its 69 smoke-scale jobs of the repository's own
# experiments file (the five curricula and the 18 tasks alone), enough for a Ctrl-C among many
# jobs and a resume that finishes them, at a third of the demo's time.
DEMO = (
    "--scale",
    "smoke",
    "--only",
    "experiment=gridworld-best",
    "--only",
    "experiment=gridworld-none",
    "--only",
    "seed=1",
)


def _some_step_recorded(results: Path) -> bool:
    for folder in job_dirs(results):
        row = (
            JobStore(results, folder.name).job_row() if (folder / "job.parquet").exists() else None
        )
        if row and row["steps_done"] >= 1:
            return True
    return False


class _Terminal:
    """Reads a pty's output all along (a child writing to a full pty would block) until closed."""

    def __init__(self, fd: int):
        self.fd, self.output = fd, b""
        self.reader = threading.Thread(target=self._read, daemon=True)
        self.reader.start()

    def _read(self) -> None:
        while True:
            try:
                chunk = os.read(self.fd, 65536)
            except OSError:  # the child closed the terminal
                return
            if not chunk:
                return
            self.output += chunk

    def close(self) -> bytes:
        self.reader.join(timeout=10)
        os.close(self.fd)
        return self.output


def _no_duplicate_rows(results: Path) -> None:
    connection = connect(results)
    for table, key in (("steps", "job_id, step"), ("evals", "job_id, step, task"),
                       ("train", "job_id, step"), ("final", "job_id, eval_seed, task")):  # fmt: skip
        twice = connection.execute(
            f"SELECT count(*) FROM (SELECT {key} FROM {table} GROUP BY ALL HAVING count(*) > 1)"
        ).fetchone()[0]
        assert twice == 0, f"{table}: {twice} keys appear twice"


@pytest.mark.slow
def test_ctrl_c_stops_a_23_job_grid_and_the_next_run_finishes_it(tmp_path):
    results = tmp_path / "results"
    args = ("run", str(REPO / "experiments.toml"), *DEMO, "-r", str(results), "--jobs", "2")
    run = tscl_background(*args, log=tmp_path / "run.log")
    try:
        wait_for(lambda: _some_step_recorded(results), 180, "the first CMDP step")
        os.killpg(run.pid, signal.SIGINT)  # what a terminal does on Ctrl-C: the whole group
        sent = time.monotonic()
        code = run.wait(timeout=20 * patience())
        stopped_in = time.monotonic() - sent
        wait_for(lambda: not session_processes(run.pid), 5, "the workers and shards to exit")
    finally:
        kill_session(run)
    log = (tmp_path / "run.log").read_text()
    assert code == 130, log
    assert stopped_in < 10 * patience(), f"took {stopped_in:.1f} s"
    assert "Traceback" not in log and "KeyboardInterrupt" not in log, log
    assert "leaked semaphore" not in log, log
    [line] = [line for line in log.splitlines() if line.startswith("stopped by SIGINT")]
    assert "Resume with: tscl run " in line and "--only experiment=gridworld-best" in line, line

    again = tscl(*args)
    assert again.returncode == 0, again.stderr
    # a run that ends normally lets its workers exit by themselves (none is interrupted in its
    # atexit callbacks: "Exception ignored in atexit callback ... SystemExit: 143")
    assert "Traceback" not in again.stderr and "Exception ignored" not in again.stderr
    done = connect(results).execute("SELECT count(*) FROM jobs WHERE status = 'done'").fetchone()[0]
    assert done == 23
    _no_duplicate_rows(results)


@pytest.mark.slow
def test_sigterm_exits_143_and_ends_the_workers(tmp_path):
    grid = write_grid(tmp_path, steps=400)
    # one worker: on a machine of 2 or more cores its job evaluates on a pool of processes,
    # whose semaphores the worker releases as it exits (tscl.foundation.interrupt.exit_on_sigterm)
    run = tscl_background("run", str(grid), "--scale", "tiny", "-r", str(tmp_path / "r"),
                          "--jobs", "1", log=tmp_path / "run.log")  # fmt: skip
    try:
        wait_for(lambda: _some_step_recorded(tmp_path / "r"), 120, "the first CMDP step")
        run.send_signal(signal.SIGTERM)  # the main process only, as a scheduler would
        code = run.wait(timeout=20 * patience())
        wait_for(lambda: not session_processes(run.pid), 5, "the workers to exit")
    finally:
        kill_session(run)
    log = (tmp_path / "run.log").read_text()
    assert code == 143, log
    assert "Traceback" not in log, log
    assert "leaked semaphore" not in log, log  # multiprocessing's resource tracker, at exit
    # (how many of the two jobs had finished a step by then depends on the machine's load)
    assert (
        "stopped by SIGTERM: " in log and "will resume from" in log and "last checkpoint" in log
    ), log


# Loaded through PYTHONPATH into every process of a run: logs each named semaphore that
# multiprocessing registers with its resource tracker, and each it unregisters, with the pid.
_SEMAPHORE_LOG = """
import os
from multiprocessing import resource_tracker

def _logged(call, kind):
    def logged(name, rtype):
        with open(os.environ["TSCL_TEST_SEMAPHORES"], "a") as log:
            log.write(f"{os.getpid()} {kind} {name}\\n")
        return call(name, rtype)
    return logged

resource_tracker.register = _logged(resource_tracker.register, "register")
resource_tracker.unregister = _logged(resource_tracker.unregister, "unregister")
with open(os.environ["TSCL_TEST_SEMAPHORES"], "a") as log:
    log.write(f"{os.getpid()} loaded -\\n")
"""


@pytest.mark.slow
def test_ctrl_c_leaves_no_named_semaphore_registered(tmp_path):
    """No process of a run makes a named semaphore: not the `tscl run` process (its job queue
    once had three, and after a Ctrl-C the queue's feeder thread could be stopped by the
    interpreter's exit between unlinking one and unregistering it: "1 leaked semaphore", "No
    such file or directory"), not a job's worker (its evaluation pool's queues had five, left
    to the resource tracker when the worker was killed before releasing them)."""
    (tmp_path / "hooks").mkdir()
    (tmp_path / "hooks" / "sitecustomize.py").write_text(_SEMAPHORE_LOG)
    semaphores = tmp_path / "semaphores.log"
    env = {"PYTHONPATH": os.pathsep.join([str(tmp_path / "hooks"), os.environ.get("PYTHONPATH", "")]),
           "TSCL_TEST_SEMAPHORES": str(semaphores)}  # fmt: skip
    grid = write_grid(tmp_path, steps=400)
    run = tscl_background("run", str(grid), "--scale", "tiny", "-r", str(tmp_path / "r"),
                          "--jobs", "1", log=tmp_path / "run.log", env=env)  # fmt: skip
    try:
        wait_for(lambda: _some_step_recorded(tmp_path / "r"), 120, "the first CMDP step")
        os.killpg(run.pid, signal.SIGINT)
        code = run.wait(timeout=20 * patience())
        wait_for(lambda: not session_processes(run.pid), 5, "the workers to exit")
    finally:
        kill_session(run)
    log = (tmp_path / "run.log").read_text()
    assert code == 130 and "leaked semaphore" not in log, log
    events = [line.split() for line in semaphores.read_text().splitlines()]
    loaded = {int(pid) for pid, kind, _ in events if kind == "loaded"}
    # at least the run, its worker and (on 2 or more cores) an evaluation shard
    assert run.pid in loaded and len(loaded) >= (3 if (os.cpu_count() or 1) >= 2 else 2), events
    assert not [e for e in events if e[1] != "loaded"], events


@pytest.mark.slow
@pytest.mark.skipif(sys.platform != "linux", reason="pty semantics")
def test_ctrl_c_on_a_terminal_restores_the_cursor(tmp_path):
    grid = write_grid(tmp_path, steps=400)
    pid, fd = pty.fork()
    if pid == 0:  # the child: `tscl run` on a terminal, so the Rich progress display is used
        os.environ["COLUMNS"] = "100"
        os.execv(sys.executable, [sys.executable, "-m", "tscl", "run", str(grid), "--scale",
                                  "tiny", "-r", str(tmp_path / "r")])  # fmt: skip
    terminal = _Terminal(fd)
    try:
        wait_for(lambda: _some_step_recorded(tmp_path / "r"), 120, "the first CMDP step")
        os.write(fd, b"\x03")  # Ctrl-C typed on the terminal
        _, status = os.waitpid(pid, 0)
    finally:
        output = terminal.close()
    assert os.waitstatus_to_exitcode(status) == 130, output
    text = output.decode(errors="replace")
    assert "Traceback" not in text, text
    assert text.rfind("\x1b[?25h") > text.rfind("\x1b[?25l") >= 0, "cursor left hidden"
    assert "Resume with: tscl run" in text.replace("\r\n", " ").replace("\n", " ")


# ---------------------------------------------------------------- the cost confirmation
EXPENSIVE = "--scale", "thesis", "--only", "experiment=gridworld-best"  # 15 jobs, ~10 core-hours


def test_an_expensive_run_off_a_terminal_is_refused_with_its_estimate(tmp_path):
    results = tmp_path / "results"
    # eight curriculum jobs at the thesis's budget (about 5.4 core-hours): a small file, so
    # that the test reads little besides the question
    grid = tmp_path / "expensive.toml"
    grid.write_text('[experiment.a]\nteacher = "uniform"\nseed = [1, 2, 3, 4, 5, 6, 7, 8]\n')
    refused = tscl("run", str(grid), "--scale", "thesis", "-r", str(results))
    assert refused.returncode == 2, refused.stderr
    assert "core-hours" in refused.stderr and "add --yes" in refused.stderr, refused.stderr
    assert not results.exists(), "a refused run must not touch the store"


def test_hours_of_a_suite_without_a_cost_model_are_refused_off_a_terminal_too(tmp_path):
    results = tmp_path / "results"
    # forty gymnasium jobs at the thesis's budget: the cost model has no gymnasium costs; their
    # training alone at MiniGrid's cost per step is several core-hours (6.8 with the shipped
    # model: the test holds while the model's training cost stays above a third of that)
    grid = tmp_path / "own.toml"
    grid.write_text(
        '[experiment.a]\nsuite = "gymnasium"\ntasks = ["CartPole-v1"]\nteacher = "uniform"\n'
        f"seed = {list(range(1, 41))}\n"
    )
    refused = tscl("run", str(grid), "-r", str(results))
    assert refused.returncode == 2, refused.stderr
    assert re.search(
        r"40 jobs of unknown cost: about [\d.]+ core-hours of training", refused.stderr
    )
    assert "add --yes" in refused.stderr and not results.exists()


@pytest.mark.slow
def test_yes_starts_an_expensive_run(tmp_path):
    # tiny steps, but so many that it costs hours
    grid = write_grid(tmp_path, steps=200_000, every_task=True)
    args = ("run", str(grid), "--scale", "tiny", "-r", str(tmp_path / "r"))
    assert tscl(*args).returncode == 2
    run = tscl_background(*args, "--yes", log=tmp_path / "run.log")
    try:
        wait_for(lambda: _some_step_recorded(tmp_path / "r"), 120, "the first CMDP step")
        run.send_signal(signal.SIGTERM)
        assert run.wait(timeout=20 * patience()) == 143
    finally:
        kill_session(run)
    assert "estimated " in (tmp_path / "run.log").read_text()


@pytest.mark.slow  # a terminal, the whole experiments file and a question: 5.4 s on a busy VM
def test_on_a_terminal_an_expensive_run_asks_first_and_no_means_nothing_runs(tmp_path):
    results = tmp_path / "results"
    pid, fd = pty.fork()
    if pid == 0:
        os.execv(sys.executable, [sys.executable, "-m", "tscl", "run", str(REPO / "experiments.toml"),
                                  *EXPENSIVE, "-r", str(results)])  # fmt: skip
    terminal = _Terminal(fd)
    try:
        wait_for(lambda: b"Start it?" in terminal.output, 60, "the question")
        os.write(fd, b"n\r")
        _, status = os.waitpid(pid, 0)
    finally:
        output = terminal.close()
    assert os.waitstatus_to_exitcode(status) == 1, output
    assert b"core-hours" in output
    assert not results.exists()
