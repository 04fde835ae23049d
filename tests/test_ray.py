"""The Ray executor on a real local Ray cluster (2 CPUs): same rows as the local executor, a
killed worker's job retried and resumed, a killed driver's grid resumed."""

import os
import signal
import time

import pytest
from helpers import all_rows, kill_session, straight_run, tscl, tscl_background
from test_resume import steps_recorded, wait_dead, wait_for

from tscl.store import JobStore, job_dirs

pytest.importorskip("ray")
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory):
    return straight_run(tmp_path_factory.mktemp("local"), steps=4)


def ray_args(grid, results):
    return (
        "run",
        str(grid),
        "--scale",
        "tiny",
        "-r",
        str(results),
        "--executor",
        "ray",
        "--jobs",
        "2",
    )


def test_ray_gives_the_same_rows_as_the_local_executor(tmp_path, local_reference):
    grid, expected = local_reference
    done = tscl(*ray_args(grid, tmp_path / "results"))
    assert done.returncode == 0, done.stderr
    assert "on Ray (local cluster, 2 CPUs)" in done.stderr and "2 done, 0 failed" in done.stderr
    assert all_rows(tmp_path / "results") == expected


def _running_worker_pid(results) -> int | None:
    """The pid of a worker that is in the middle of a job (past its first CMDP step)."""
    for job_dir in job_dirs(results):
        row = JobStore(results, job_dir.name).job_row()
        log = job_dir / "log.txt"
        if row and row["status"] == "running" and 1 <= row["steps_done"] < row["teacher_steps"]:
            return int(log.read_text().split("(pid ")[-1].split()[0])
    return None


def test_a_killed_ray_worker_is_retried_and_its_job_resumes(tmp_path, local_reference):
    grid, expected = local_reference
    results = tmp_path / "results"
    run = tscl_background(*ray_args(grid, results), log=tmp_path / "run.log")
    wait_for(lambda: _running_worker_pid(results) is not None, timeout=300)
    os.kill(_running_worker_pid(results), signal.SIGKILL)
    assert run.wait(600) == 0, (tmp_path / "run.log").read_text()
    logs = "".join((d / "log.txt").read_text() for d in job_dirs(results))
    assert "resuming job" in logs
    assert all_rows(results) == expected


def test_killing_the_driver_and_running_again_resumes_the_grid(tmp_path, local_reference):
    grid, expected = local_reference
    results = tmp_path / "results"
    run = tscl_background(*ray_args(grid, results), log=tmp_path / "first.log")
    wait_for(lambda: steps_recorded(results) >= 2, timeout=300)
    run.send_signal(signal.SIGKILL)
    wait_dead(run)
    time.sleep(3)  # Ray ends the dead driver's tasks
    try:
        again = tscl(*ray_args(grid, results))
    finally:
        kill_session(run)
    assert again.returncode == 0, again.stderr
    assert all_rows(results) == expected
