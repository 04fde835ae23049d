"""Crash consistency by construction: a job killed right before any one of its filesystem
changes, then run again, ends with the rows and final model of a straight run (docs/store.md,
"Crash consistency"; docs/testing.md, "Crash tests").

The kill points are counted, not guessed: tscl/foundation/fault_injection.py's change hook sees every
change the job's process makes in its folder through Python's audit events, and ends the
process with `os._exit` before the Nth. tests/crash_sweep.py kills a single-task job and a
PPO-teacher job (evaluating on two processes) at every point, and the resume of a first kill at
every point of its own; the quick part kills a sample in this process. Through the real
`tscl run`: tests/test_resume.py kills a worker inside its compaction, tests/test_ray.py the
driver mid-grid."""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from crash_sweep import kill_then_resume, outcome, same
from helpers import FAULT_VARIABLE

from tscl.experiments.parser import load_jobs
from tscl.job.runner import run_job

pytestmark = pytest.mark.xdist_group("crash_points")

HERE = Path(__file__).resolve().parent

# One single-task job of 2 CMDP steps (84 changes from start to done).
SINGLE_TASK = """
[scale.tiny]
teacher_steps = 2
student_steps = 128
eval_episodes = 1
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 64
hidden_sizes = [64]

[experiment.alone]
teacher = "none"
task = "Empty-5x5"
tasks = ["Empty-5x5", "DoorKey-5x5"]  # two of the suite's 18 (a short evaluation)
seed = 1
"""

# The PPO teacher over two tasks for 2 CMDP steps, updating after each, so that a kill in step 1
# loses a teacher update in memory that the resume must make again.
CURRICULUM = (
    SINGLE_TASK.replace(
        '[experiment.alone]\nteacher = "none"\ntask = "Empty-5x5"',
        '[experiment.curriculum]\nteacher = "ppo"\nobservation = "ptr"',
    )
    + "[experiment.curriculum.teacher_ppo]\nunroll_length = 1\n"
)


def sweep(folder: Path, grid_text: str, *options: str) -> dict:
    grid = folder / "grid.toml"
    grid.write_text(grid_text)
    done = subprocess.run(
        [sys.executable, str(HERE / "crash_sweep.py"), str(grid), "tiny", *options],
        capture_output=True, text=True, timeout=1500,
    )  # fmt: skip
    assert done.returncode == 0, done.stderr[-4000:]
    return json.loads(done.stdout)


def failures(report: dict) -> list[dict]:
    return [p for p in report["points"] + report["second"] if not (p["killed"] and p["identical"])]


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_a_single_task_job_killed_before_any_change_then_resumed_is_identical(tmp_path):
    report = sweep(tmp_path, SINGLE_TASK, "--second-kill")
    changes = report["changes"]
    # the phases the points cover: every table's parts, checkpoints, the compaction of each
    # table (its merged file, the retiring rename, each part's removal), the final model
    for needle in (
        "parts/steps/",
        "parts/evals/",
        "parts/train/",
        "parts/final/",
        ".checkpoint.pt",
        ".steps.retired/",
        ".final_student.pt",
        "checkpoint.pt",
    ):
        assert any(needle in line for line in changes), needle  # fmt: skip
    assert len(report["points"]) == len(changes) > 80
    assert len(report["second"]) > 30  # the first kill's resume, at each of its own changes
    assert not failures(report), failures(report)


@pytest.mark.slow
@pytest.mark.timeout(1500)
def test_a_curriculum_job_with_two_evaluation_processes_killed_anywhere_is_identical(tmp_path):
    report = sweep(tmp_path, CURRICULUM, "--eval-processes", "2")
    assert len(report["points"]) == len(report["changes"]) > 80
    assert not failures(report), failures(report)


# -- the quick part's sample, forked from this process


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    """The single-task job run straight through in this process, its changes logged."""
    folder = tmp_path_factory.mktemp("straight")
    grid = folder / "grid.toml"
    grid.write_text(SINGLE_TASK)
    (job,) = load_jobs(grid, "tiny")
    log = folder / "changes.log"
    os.environ[FAULT_VARIABLE] = f"at=change log={log}"
    try:
        assert run_job(job.spec, folder / "results", job.experiments) == "done"
    finally:
        os.environ.pop(FAULT_VARIABLE)
    changes = log.read_text().splitlines()
    return job, changes, outcome(folder / "results", job.job_id), folder / "results"


def point(changes: list[str], needle: str) -> int:
    """The number of the first change whose line contains `needle`."""
    return next(i for i, line in enumerate(changes, 1) if needle in line)


@pytest.mark.parametrize(
    "needle",
    [
        "os.remove parts/.steps.retired/",  # inside the compaction: rows were lost here
        "open parts/train/.0000001",  # a CMDP step half written
        "os.rename .job.parquet",  # the final job row, after the compaction
    ],
)
def test_a_kill_before_a_sampled_change_resumes_to_the_straight_run(tmp_path, straight, needle):
    job, changes, reference, _ = straight
    result = kill_then_resume(job, tmp_path / "results", 1, point(changes, needle), reference)
    assert result["killed"] and result["resumed"] == 0 and result["identical"], result


# -- a --rerun's discard, stopped part-way


class _Stopped(BaseException):
    """Raised by the test's audit hook where a kill would have ended the process."""


_stop_at: dict = {"left": None}


def _stop_hook(event: str, args: tuple) -> None:
    if _stop_at["left"] is None or event not in ("os.remove", "os.rmdir"):
        return
    if _stop_at["left"] == 0:
        _stop_at["left"] = None
        raise _Stopped
    _stop_at["left"] -= 1


@pytest.mark.slow
def test_a_rerun_stopped_at_any_removal_of_its_discard_runs_from_scratch_to_the_straight_rows(
    tmp_path, straight
):
    """`tscl run --rerun` empties a job's folder (JobStore.discard) before running it; stopped
    before any one of its removals, the next run starts the job from step 0 and ends with the
    straight run's rows, whatever the half-emptied folder still holds."""
    import shutil
    import sys

    from tscl.job.store import JobStore

    job, _, reference, finished_store = straight
    done = tmp_path / "done"
    shutil.copytree(finished_store, done)  # a finished job's store
    sys.addaudithook(_stop_hook)  # one per process; inert while _stop_at["left"] is None
    removals = 0
    while True:
        results = tmp_path / f"stopped{removals}"
        shutil.copytree(done, results)
        _stop_at["left"] = removals
        try:
            JobStore(results, job.job_id).discard()
            finished = True
        except _Stopped:
            finished = False
        _stop_at["left"] = None
        status = run_job(job.spec, results, job.experiments)
        # stopped before the job row went, the folder still holds a finished job: "done
        # elsewhere" (done before this run looked); after, the job runs again: "done"
        assert status == ("done elsewhere" if removals < 3 and not finished else "done"), removals
        assert same(outcome(results, job.job_id), reference), f"stopped after {removals}"
        shutil.rmtree(results)
        if finished:
            break
        removals += 1
    assert removals == 11  # checkpoint, PCA basis, job row, spec, log, 4 tables, model, parts/
