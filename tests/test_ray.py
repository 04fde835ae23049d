"""The Ray executor on a real local Ray cluster (2 CPUs): same rows as the local executor (own
suites: tests/test_gymnasium_jobs.py), a killed worker's job retried and resumed, a killed
driver's grid resumed. Each test has a time limit, so a hung cluster fails the test instead of
blocking CI."""

import signal

import pytest
from helpers import (
    FAULT_VARIABLE,
    all_rows,
    kill_session,
    ray_args,
    straight_run,
    tscl,
    tscl_background,
    wait_for,
)
from test_resume import steps_recorded

from tscl.job.store import job_dirs

pytest.importorskip("ray")
pytestmark = [pytest.mark.slow, pytest.mark.timeout(600), pytest.mark.xdist_group("ray")]


@pytest.fixture(scope="module")
def local_reference(tmp_path_factory):
    return straight_run(tmp_path_factory.mktemp("local"), steps=4)


def test_ray_gives_the_same_rows_as_the_local_executor(tmp_path, local_reference):
    grid, expected = local_reference
    done = tscl(*ray_args(grid, tmp_path / "results"))
    assert done.returncode == 0, done.stderr
    assert "on Ray (local cluster, 2 CPUs)" in done.stderr and "2 done, 0 failed" in done.stderr
    assert all_rows(tmp_path / "results") == expected


def test_a_killed_ray_worker_is_retried_and_its_job_resumes(tmp_path, local_reference):
    """The fault hook SIGKILLs the Ray worker right after one job's step-1 checkpoint, once."""
    grid, expected = local_reference
    results = tmp_path / "results"
    kill = f"at=checkpoint step=1 kill=worker once={tmp_path / 'fired'}"
    run = tscl(*ray_args(grid, results), env={FAULT_VARIABLE: kill})
    assert run.returncode == 0, run.stderr
    assert (tmp_path / "fired").exists()
    logs = "".join((d / "log.txt").read_text() for d in job_dirs(results))
    assert logs.count("resuming job") == 1 and "at CMDP step 2/4" in logs, logs
    assert all_rows(results) == expected


def test_killing_the_driver_and_running_again_resumes_the_grid(tmp_path, local_reference):
    grid, expected = local_reference
    results = tmp_path / "results"
    run = tscl_background(*ray_args(grid, results), log=tmp_path / "first.log")
    wait_for(lambda: steps_recorded(results) >= 2, timeout=300)
    # Killed by the test, at whatever step it has reached: the fault hook runs in a Ray worker,
    # which cannot reach the driver. The cluster outlives its driver; the rerun waits for any
    # task the dead driver left running (its job is "busy") and resumes the rest.
    run.send_signal(signal.SIGKILL)
    run.wait(30)
    try:
        again = tscl(*ray_args(grid, results))
    finally:
        kill_session(run)
    assert again.returncode == 0, again.stderr
    assert all_rows(results) == expected


def test_a_disk_that_fills_up_under_ray_gives_the_local_executors_one_line(
    tmp_path, local_reference
):
    """A Ray task meets a full disk (the change hook's ENOSPC in its job, docs/store.md, "A sick
    disk"): the driver ends with the same line and exit code 3 as the local executor, not a
    RayTaskError's traceback, and no temporary file is left."""
    grid, _ = local_reference
    results = tmp_path / "results"
    full = tscl(*ray_args(grid, results), env={FAULT_VARIABLE: "at=change n=40 errno=28"})
    assert full.returncode == 3, full.stderr
    assert "Traceback" not in full.stderr and "RayTaskError" not in full.stderr, full.stderr
    [line] = [line for line in full.stderr.splitlines() if line.startswith("error:")]
    assert "[Errno 28] No space left on device" in line and str(results / "jobs") in line
    assert not [p for p in results.rglob("*") if p.name.endswith(".tmp")]
