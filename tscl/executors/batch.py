"""Running a grid of jobs: which of them to run, what that costs, and the executor that runs
them. `tscl run` is this module behind a command line (it asks about the cost, prints, stops on
Ctrl-C); a script or a notebook calls the same two functions:

    from tscl.experiments.parser import load_jobs
    from tscl.executors.batch import plan_run, run_planned
    from tscl.planning.selection import select

    jobs = select(load_jobs("experiments.toml", "mini"), ["experiment=first-result"])
    planned = plan_run(jobs, "results")
    print(planned.cost.describe())
    outcomes = run_planned(planned, "results", workers=2)   # {job id: "done" | "failed"}
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Protocol

from tscl.experiments.spec import PlannedJob
from tscl.foundation.errors import UsageError
from tscl.job.rows import DONE, FAILED
from tscl.job.runner import BUSY
from tscl.planning.cost import CostEstimate, estimate
from tscl.planning.display import Reporter, make_reporter
from tscl.planning.selection import JobStatus, job_status
from tscl.remote.location import (
    Results,
    check_writable_at,
    discard_at,
    is_bucket_url,
    readable,
    wait_until_one_is_free_at,
)

LOCAL, RAY = "local", "ray"  # the executors


class Executor(Protocol):
    """Where jobs run (tscl/executors/local.py, ray_executor.py): a batch of jobs at a time."""

    def run_batch(self, jobs: Sequence[PlannedJob]) -> dict[str, str]:
        """Run `jobs`: {job id: "done", "failed", or BUSY where another run holds the job}."""
        ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class PlannedRun:
    """What running `selected` would do: `todo` (the jobs not done, in the grid's order), each
    job's status before the run, and the estimated cost of the rest of `todo`."""

    selected: tuple[PlannedJob, ...]
    todo: tuple[PlannedJob, ...]
    statuses: dict[str, JobStatus]
    cost: CostEstimate

    @property
    def resumed(self) -> int:
        """Jobs of `todo` that continue from a checkpoint or rerun after a failure."""
        return sum(self.statuses[j.job_id].status in ("partial", "failed") for j in self.todo)

    @property
    def already_done(self) -> int:
        return len(self.selected) - len(self.todo)


def plan_run(
    selected: Sequence[PlannedJob], results: Results, rerun: Sequence[PlannedJob] = ()
) -> PlannedRun:
    """The run of `selected` into the store at `results` (a folder, or a bucket's rows read
    now); `rerun`: jobs of `selected` to run again from scratch (`discard_for_rerun` empties
    them before the run)."""
    results = readable(results)
    statuses = {j.job_id: job_status(results, j) for j in selected}
    for job in rerun:
        statuses[job.job_id] = JobStatus("pending", 0)
    todo = tuple(j for j in selected if statuses[j.job_id].status != "done")
    from tscl.planning.calibration import load

    cost = estimate([(j.spec, statuses[j.job_id].steps_done) for j in todo], load(results))
    return PlannedRun(tuple(selected), todo, statuses, cost)


def discard_for_rerun(results: Results, jobs: Sequence[PlannedJob]) -> None:
    """Empty each job's folder so that it runs from scratch (refused for a job another process
    is running: UsageError, and nothing is touched for it)."""
    for job in jobs:
        if not discard_at(results, job.job_id):
            raise UsageError(
                f"--rerun: job {job.job_id} is running in another process; not touched"
            )


def run_planned(
    planned: PlannedRun,
    results: Results,
    workers: int,
    executor: str = LOCAL,
    address: str | None = None,
    reporter: Reporter | None = None,
) -> dict[str, str]:
    """Run `planned.todo` ({job id: "done" or "failed"}): `workers` processes here (`local`),
    or Ray tasks (`ray`, on the cluster at `address`, else a local one with `workers` CPUs).
    `reporter`: the progress display (default: a bar on a terminal, plain lines otherwise).
    A stop signal raises tscl.foundation.interrupt.Interrupted where `stop_on_signals` is active."""
    if not planned.todo:
        return {}
    check_writable_at(results)  # a read-only or full store: one clear error, no worker started
    steps_done = {j.job_id: planned.statuses[j.job_id].steps_done for j in planned.todo}
    # the done lines' teacher notes read finished rows from a folder (a bucket's: none)
    notes_from = None if is_bucket_url(results) else Path(results)
    shown = reporter or make_reporter(
        planned.todo, steps_done, min(workers, len(planned.todo)), notes_from
    )
    try:
        return _until_none_is_busy(
            _executor(executor, results, shown, workers, address), planned.todo, results
        )
    finally:
        if reporter is None:
            shown.close()


def _executor(
    name: str, results: Results, reporter: Reporter, workers: int, address: str | None
) -> Executor:
    if name == RAY:
        from tscl.executors.ray_executor import RayExecutor

        return RayExecutor(results, reporter, address=address, num_cpus=workers)
    from tscl.executors.local import LocalExecutor

    return LocalExecutor(results, reporter, workers)


def _until_none_is_busy(
    executor: Executor, jobs: Sequence[PlannedJob], results: Results, poll: float = 1.0
) -> dict[str, str]:
    """Run `jobs` on `executor`; those another `tscl run` holds are waited for and taken again:
    they are done by then, or resumed here if that process died. {job id: "done" | "failed"}."""
    outcomes: dict[str, str] = {}
    todo = list(jobs)
    try:
        while todo:
            batch = executor.run_batch(todo)
            outcomes.update({job_id: s for job_id, s in batch.items() if s != BUSY})
            todo = [j for j in todo if batch.get(j.job_id) == BUSY]
            wait_until_one_is_free_at(results, [j.job_id for j in todo], poll)
    finally:
        executor.close()
    return {job_id: (DONE if s == DONE else FAILED) for job_id, s in outcomes.items()}
