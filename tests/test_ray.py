"""The Ray executor on a real local Ray cluster (2 CPUs): same rows as the local executor, a
killed worker's job retried and resumed, a killed driver's grid resumed. Each test has a time
limit, so a hung cluster fails the test instead of blocking CI."""

import signal

import pytest
from helpers import (
    FAULT_VARIABLE,
    all_rows,
    kill_session,
    straight_run,
    tscl,
    tscl_background,
    wait_for,
)
from test_resume import steps_recorded

from tscl.store import job_dirs

pytest.importorskip("ray")
pytestmark = [pytest.mark.slow, pytest.mark.timeout(600), pytest.mark.xdist_group("ray")]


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


def test_own_suites_on_ray_give_the_local_executors_rows(tmp_path):
    """The gymnasium suite and a plugin suite (with a plugin teacher) under Ray: its workers
    import the plugins through the driver's PYTHONPATH and compute the local executor's rows."""
    from test_gymnasium_jobs import EXAMPLES, GRID

    grid = tmp_path / "own.toml"
    grid.write_text(GRID)
    local = tscl("run", str(grid), "--scale", "tiny", "-r", str(tmp_path / "local"), "--jobs", "2",
                 env=EXAMPLES)  # fmt: skip
    assert local.returncode == 0, local.stderr
    on_ray = tscl(*ray_args(grid, tmp_path / "ray"), env=EXAMPLES)
    assert on_ray.returncode == 0, on_ray.stderr
    assert "6 done, 0 failed" in on_ray.stderr
    assert all_rows(tmp_path / "ray") == all_rows(tmp_path / "local")
