"""Crash safety end to end, with real `tscl run` processes: SIGKILL and resume bit for bit, two
runs on one results folder, a worker killed mid-job."""

import os
import signal
import time
from pathlib import Path

import pytest
from helpers import all_rows, straight_run, tscl, tscl_background, write_grid

from tscl.store import JobStore, job_dirs

pytestmark = pytest.mark.slow


def steps_recorded(results: Path) -> int:
    total = 0
    for job_dir in job_dirs(results):
        row = JobStore(results, job_dir.name).job_row()
        total += row["steps_done"] if row else 0
    return total


def wait_for(condition, timeout=120.0):
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if condition():
            return
        time.sleep(0.05)
    raise AssertionError("timed out")


def wait_dead(process, timeout=30):
    process.wait(timeout)
    time.sleep(1.0)  # workers notice their parent is gone within 0.5 s and exit


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The grid run straight through, once."""
    return straight_run(tmp_path_factory.mktemp("reference"), steps=6)


def test_sigkill_at_two_moments_then_resume_gives_identical_rows(tmp_path, reference):
    grid, expected = reference
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "2")

    first = tscl_background(*args, log=tmp_path / "first.log")
    wait_for(lambda: steps_recorded(results) >= 3)
    first.send_signal(signal.SIGKILL)
    wait_dead(first)
    at_first_kill = steps_recorded(results)
    assert 3 <= at_first_kill < 12

    second = tscl_background(*args, log=tmp_path / "second.log")
    wait_for(lambda: steps_recorded(results) >= at_first_kill + 2)
    second.send_signal(signal.SIGKILL)
    wait_dead(second)

    final = tscl(*args)
    assert final.returncode == 0, final.stderr
    assert "resumed" in final.stderr
    assert all_rows(results) == expected
    logs = [(d / "log.txt").read_text() for d in job_dirs(results)]
    assert sum(log.count("resuming job") for log in logs) >= 2


def test_two_runs_on_one_results_folder_never_run_a_job_twice(tmp_path):
    grid = write_grid(tmp_path, steps=3, seeds="[1, 2]")
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "1")
    runs = [tscl_background(*args, log=tmp_path / f"run{i}.log") for i in range(2)]
    for run in runs:
        assert run.wait(300) == 0, (tmp_path / "run0.log").read_text() + (
            tmp_path / "run1.log"
        ).read_text()
    dirs = job_dirs(results)
    assert len(dirs) == 4
    for job_dir in dirs:
        log = (job_dir / "log.txt").read_text()
        assert log.count("starting job") == 1 and "resuming" not in log, log
    rows = all_rows(results)
    assert len(rows["steps"]) == 12 and len({(r[0], r[1]) for r in rows["steps"]}) == 12
    assert [r[4] for r in rows["jobs"]] == ["done"] * 4


def _worker_pids(parent: int) -> list[int]:
    pids = []
    for child in Path(f"/proc/{parent}/task/{parent}/children").read_text().split():
        command = Path(f"/proc/{child}/cmdline").read_bytes().replace(b"\0", b" ")
        if b"spawn_main" in command and b"resource_tracker" not in command:
            pids.append(int(child))
    return pids


def test_a_killed_worker_fails_only_its_job_and_the_rerun_resumes_it(tmp_path, reference):
    grid, expected = reference
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "2")
    run = tscl_background(*args, log=tmp_path / "run.log")
    wait_for(lambda: steps_recorded(results) >= 2)
    workers = _worker_pids(run.pid)
    assert len(workers) == 2
    os.kill(workers[0], signal.SIGKILL)
    assert run.wait(300) == 1
    output = (tmp_path / "run.log").read_text()
    assert "1 done, 1 failed" in output, output
    rows = all_rows(results)["jobs"]
    errors = [r for r in rows if r[4] == "failed"]
    assert len(errors) == 1 and "worker process died with exit code -9" in str(errors[0])

    rerun = tscl(*args)
    assert rerun.returncode == 0, rerun.stderr
    assert all_rows(results) == expected


def test_a_job_killed_outright_leaves_no_evaluation_shard_behind(tmp_path, reference):
    """With --jobs 1 on this 2-core machine a job evaluates on 2 processes; SIGKILL its worker
    and its shard process must end too, and the rerun still gives the reference rows."""
    if (os.cpu_count() or 1) < 2:
        pytest.skip("needs two cores for a shard process")
    grid, expected = reference
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "1")
    run = tscl_background(*args, log=tmp_path / "run.log")
    wait_for(lambda: steps_recorded(results) >= 1)
    (worker,) = _worker_pids(run.pid)
    wait_for(lambda: len(_worker_pids(worker)) == 1)  # the job's evaluation shard
    (shard,) = _worker_pids(worker)
    os.kill(worker, signal.SIGKILL)
    wait_for(lambda: not Path(f"/proc/{shard}").exists() or _is_zombie(shard), timeout=10)
    run.wait(300)
    rerun = tscl(*args)
    assert rerun.returncode == 0, rerun.stderr
    assert all_rows(results) == expected


def _is_zombie(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] == "Z"
    except FileNotFoundError:
        return True
