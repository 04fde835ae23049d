"""Crash safety end to end, with real `tscl run` processes: SIGKILL and resume bit for bit, two
runs on one results folder, a worker killed mid-job, a worker lost before it starts its job.

Every kill happens at a chosen place of a chosen CMDP step through the runner's fault hook
(tscl/foundation/fault_injection.py), never after a sleep; "bit for bit" compares every row of every table
(timing columns aside) and each job's whole final state: student weights and Adam moments, the
PPO teacher's network, optimizer and update count, the evaluation history, the saved models."""

from pathlib import Path

import pytest
from helpers import (
    FAULT_VARIABLE,
    KEEP_CHECKPOINT_VARIABLE,
    all_rows,
    assert_same_state,
    final_states,
    patience,
    session_processes,
    straight_run,
    tscl,
    tscl_background,
    wait_for,
    write_grid,
)

from tscl.foundation.cpus import usable_cpus
from tscl.job.store import JobStore, job_dirs

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600), pytest.mark.xdist_group("resume")]

KEEP = {KEEP_CHECKPOINT_VARIABLE: "1"}


def steps_recorded(results: Path) -> int:
    total = 0
    for job_dir in job_dirs(results):
        row = JobStore(results, job_dir.name).job_row()
        total += row["steps_done"] if row else 0
    return total


def wait_dead(process, timeout=300):
    """Wait for a run the fault hook kills (it has to reach the fault first: minutes on a loaded
    machine) and then for every process of its session (workers, evaluation shards), which must
    follow within 30 s."""
    process.wait(timeout * patience())
    wait_for(lambda: not session_processes(process.pid), 30, "the session's processes to end")


def ppo_job(grid_results: Path) -> str:
    import json

    (job_id,) = [
        d.name for d in job_dirs(grid_results)
        if json.loads((d / "spec.json").read_text())["teacher"] == "ppo"
    ]  # fmt: skip
    return job_id


@pytest.fixture(scope="module")
def reference(tmp_path_factory):
    """The grid (two single-task jobs and a PPO-teacher job) run straight through, once."""
    folder = tmp_path_factory.mktemp("reference")
    grid, rows = straight_run(folder, steps=6, ppo=True, changes=folder / "changes.log")
    ppo = ppo_job(folder / "results")
    # where the PPO job's compaction deletes its second merged part (the window in which a kill
    # lost rows for good before the parts were retired in one rename, docs/store.md)
    lines = (folder / "changes.log").read_text().splitlines()
    removals = [
        int(count) for job, count, event, path in map(str.split, lines)
        if job == ppo and event == "os.remove" and path.startswith("parts/")
        and path.endswith(".parquet")
    ]  # fmt: skip
    compaction = removals[1]  # one part of the first table deleted, five of its six left
    return grid, rows, final_states(folder / "results"), ppo, compaction


def fault(at: str, step: int, job: str = "", kill: str = "run", once: Path | None = None) -> dict:
    plan = f"at={at} step={step} kill={kill}" + (f" job={job}" if job else "")
    return {**KEEP, FAULT_VARIABLE: plan + (f" once={once}" if once else "")}


def test_sigkill_at_two_moments_then_resume_gives_identical_records(tmp_path, reference):
    grid, expected, states, ppo, _ = reference
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "2")

    # 1. the whole run dies after the PPO job wrote step 3's rows but before its checkpoint:
    # its teacher has updated twice (after steps 1 and 3) in memory, once on disk
    first = tscl_background(*args, log=tmp_path / "first.log", env=fault("parts", 3, ppo))
    wait_dead(first)
    assert first.returncode == -9
    killed = JobStore(results, ppo).job_row()
    assert (killed["steps_done"], killed["attempts"], killed["status"]) == (3, 1, "running")

    # 2. the next run dies just after the PPO job's step 4 checkpoint
    second = tscl_background(*args, log=tmp_path / "second.log", env=fault("checkpoint", 4, ppo))
    wait_dead(second)
    assert second.returncode == -9
    assert JobStore(results, ppo).load_checkpoint()["teacher"]["updates"] == 2

    final = tscl(*args, env=KEEP)
    assert final.returncode == 0, final.stderr
    assert "resumed" in final.stderr
    assert all_rows(results) == expected
    assert_same_state(final_states(results), states)
    log = (results / "jobs" / ppo / "log.txt").read_text()
    assert log.count("resuming job") == 2, log
    # the job's row across the kills (docs/store.md, "jobs"): the first start, three attempts
    row = JobStore(results, ppo).job_row()
    assert row["started_at"] == killed["started_at"] and row["attempts"] == 3
    assert row["wall_s"] > killed["wall_s"] and row["status"] == "done"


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
    # each run says which jobs it ran and which the other one finished
    import re

    said = []
    for i in range(2):
        log = (tmp_path / f"run{i}.log").read_text()
        ran, other = re.search(r"^(\d+) done(?:, (\d+) done by another run on .*?)?, 0 failed$",
                               log, re.MULTILINE).groups()  # fmt: skip
        said.append((int(ran), int(other or 0)))
        assert log.count("(another run on this folder finished it)") == int(other or 0), log
    assert said[0][0] + said[1][0] == 4 and all(ran + other == 4 for ran, other in said), said


def test_a_worker_killed_inside_its_compaction_fails_only_its_job_and_the_rerun_resumes_it(
    tmp_path, reference
):
    grid, expected, states, ppo, compaction = reference
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "2")
    killed = {**KEEP, FAULT_VARIABLE: f"at=change n={compaction} job={ppo} kill=worker"}
    run = tscl(*args, env=killed)
    assert run.returncode == 1
    assert "2 done, 1 failed" in run.stderr, run.stderr
    errors = [r for r in all_rows(results)["jobs"] if r[4] == "failed"]
    assert len(errors) == 1 and "worker process died with exit code -9" in str(errors[0])
    assert JobStore(results, ppo).job_row()["status"] == "failed"
    # killed with the first table merged and one of its six parts deleted
    job = results / "jobs" / ppo
    assert (job / "steps.parquet").exists() and len(list(job.glob("parts/*steps*/*"))) == 5

    rerun = tscl(*args, env=KEEP)
    assert rerun.returncode == 0, rerun.stderr
    assert all_rows(results) == expected
    assert_same_state(final_states(results), states)


def test_a_worker_lost_before_it_starts_its_job_fails_the_job_not_the_run(tmp_path, reference):
    """The worker dies after receiving the job and before saying it started it: the executor,
    which knows the job it handed that worker, records the job lost and goes on."""
    grid, expected, states, ppo, _ = reference
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "2")
    lost = {FAULT_VARIABLE: f"at=taken job={ppo} kill=worker once={tmp_path / 'fired'}", **KEEP}
    run = tscl(*args, env=lost)
    assert run.returncode == 1 and (tmp_path / "fired").exists()
    assert "2 done, 1 failed" in run.stderr, run.stderr
    assert JobStore(results, ppo).job_row()["error"] == "lost: its worker died before starting it"
    rerun = tscl(*args, env=KEEP)
    assert rerun.returncode == 0, rerun.stderr
    assert all_rows(results) == expected
    assert_same_state(final_states(results), states)


def test_a_job_killed_outright_leaves_no_evaluation_shard_behind(tmp_path, reference):
    """With --jobs 1 on this 2-core machine a job evaluates on 2 processes; SIGKILL its worker
    mid-job and its shard process must end too (no process of the run's session outlives it),
    and the rerun still gives the reference records."""

    if usable_cpus() < 2:
        pytest.skip("needs two cores for a shard process")
    grid, expected, states, ppo, _ = reference
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "1")
    run = tscl_background(
        *args, log=tmp_path / "run.log", env=fault("checkpoint", 1, ppo, "worker")
    )
    wait_dead(run)  # every process of the session, the shard included, has ended
    assert run.returncode == 1, (tmp_path / "run.log").read_text()
    rerun = tscl(*args, env=KEEP)
    assert rerun.returncode == 0, rerun.stderr
    assert all_rows(results) == expected
    assert_same_state(final_states(results), states)
