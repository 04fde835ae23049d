"""Shared by the end-to-end tests: a small grid and a way to run the real `tscl` command."""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
from pathlib import Path

import duckdb

# Two real single-task jobs, each a few CMDP steps of real MiniGrid training and evaluation.
SMALL_GRID = """
[scale.tiny]
teacher_steps = {steps}
student_steps = 128
eval_episodes = 1
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 64
hidden_sizes = [64]

[experiment.small]
teacher = "none"
task = ["Empty-5x5", "DoorKey-5x5"]
seed = {seeds}
"""


def write_grid(folder: Path, steps: int = 3, seeds: str = "[1]") -> Path:
    path = folder / "experiments.toml"
    path.write_text(SMALL_GRID.format(steps=steps, seeds=seeds))
    return path


def tscl(*args: str, **kwargs) -> subprocess.CompletedProcess:
    env = {**os.environ, "COLUMNS": "200"}
    return subprocess.run(
        [sys.executable, "-m", "tscl", *args], capture_output=True, text=True, env=env, **kwargs
    )


def tscl_background(*args: str, log: Path) -> subprocess.Popen:
    """`tscl ARGS` in the background, in a session of its own (see `kill_session`)."""
    handle = open(log, "w")  # noqa: SIM115  (closed by the process's end)
    return subprocess.Popen(
        [sys.executable, "-m", "tscl", *args],
        stdout=handle,
        stderr=subprocess.STDOUT,
        start_new_session=True,
    )


def kill_session(process: subprocess.Popen) -> None:
    """Kill whatever the process left behind in its session (e.g. Ray's agents after its driver
    was killed), so a test leaves no processes running."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)


# Columns that legitimately differ between two runs of the same job: when and where it ran.
TIMING_COLUMNS = {"started_at", "finished_at", "wall_s", "host"}


def all_rows(results: Path) -> dict[str, list[tuple]]:
    """Every row of every table, sorted, timing columns left out."""
    from tscl.store import connect

    connection: duckdb.DuckDBPyConnection = connect(results)
    rows = {}
    for table in ("jobs", "steps", "evals", "train", "final"):
        columns = [d[0] for d in connection.execute(f"SELECT * FROM {table} LIMIT 0").description]
        keep = ", ".join(c for c in columns if c not in TIMING_COLUMNS)
        rows[table] = connection.execute(f"SELECT {keep} FROM {table} ORDER BY ALL").fetchall()
    return rows


def straight_run(folder: Path, steps: int) -> tuple[Path, dict[str, list[tuple]]]:
    """Write the small grid with `steps` CMDP steps, run it uninterrupted with the local
    executor, and return (the grid file, all its rows): the reference a crash test compares to."""
    grid = write_grid(folder, steps=steps)
    done = tscl("run", str(grid), "--scale", "tiny", "-r", str(folder / "results"), "--jobs", "2")
    assert done.returncode == 0, done.stderr
    return grid, all_rows(folder / "results")
