"""Running a grid of jobs: which of them to run, what that costs, and the executor that runs
them. `tscl run` is this module behind a command line (it asks about the cost, prints, stops on
Ctrl-C); a script or a notebook calls the same two functions:

    from tscl.dsl import load_jobs
    from tscl.grid import plan_run, run_planned
    from tscl.plan import select

    jobs = select(load_jobs("experiments.toml", "mini"), ["experiment=first-result"])
    planned = plan_run(jobs, "results")
    print(planned.cost.describe())
    outcomes = run_planned(planned, "results", workers=2)   # {job id: "done" | "failed"}
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tscl.cost import CostEstimate, estimate
from tscl.errors import UsageError
from tscl.plan import JobStatus, job_status
from tscl.progress import Reporter, make_reporter
from tscl.spec import PlannedJob
from tscl.store import JobStore, check_writable

LOCAL, RAY = "local", "ray"  # the executors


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
    selected: Sequence[PlannedJob], results: Path | str, rerun: Sequence[PlannedJob] = ()
) -> PlannedRun:
    """The run of `selected` into the store at `results`; `rerun`: jobs of `selected` to run
    again from scratch (`discard_for_rerun` empties them before the run)."""
    statuses = {j.job_id: job_status(results, j) for j in selected}
    for job in rerun:
        statuses[job.job_id] = JobStatus("pending", 0)
    todo = tuple(j for j in selected if statuses[j.job_id].status != "done")
    from tscl.calibration import load

    cost = estimate([(j.spec, statuses[j.job_id].steps_done) for j in todo], load(results))
    return PlannedRun(tuple(selected), todo, statuses, cost)


def discard_for_rerun(results: Path | str, jobs: Sequence[PlannedJob]) -> None:
    """Empty each job's folder so that it runs from scratch (refused for a job another process
    is running: UsageError, and nothing is touched for it)."""
    for job in jobs:
        if not JobStore(results, job.job_id).discard():
            raise UsageError(
                f"--rerun: job {job.job_id} is running in another process; not touched"
            )


def run_planned(
    planned: PlannedRun,
    results: Path | str,
    workers: int,
    executor: str = LOCAL,
    address: str | None = None,
    reporter: Reporter | None = None,
) -> dict[str, str]:
    """Run `planned.todo` ({job id: "done" or "failed"}): `workers` processes here (`local`),
    or Ray tasks (`ray`, on the cluster at `address`, else a local one with `workers` CPUs).
    `reporter`: the progress display (default: a bar on a terminal, plain lines otherwise).
    A stop signal raises tscl.interrupt.Interrupted where `stop_on_signals` is active."""
    if not planned.todo:
        return {}
    check_writable(results)  # a read-only or full folder: one clear error, no worker started
    steps_done = {j.job_id: planned.statuses[j.job_id].steps_done for j in planned.todo}
    shown = reporter or make_reporter(
        planned.todo, steps_done, min(workers, len(planned.todo)), Path(results)
    )
    try:
        if executor == RAY:
            from tscl.executors.ray_executor import run_ray

            return run_ray(planned.todo, results, shown, address=address, num_cpus=workers)
        from tscl.executors.local import run_local

        return run_local(planned.todo, results, workers, shown)
    finally:
        if reporter is None:
            shown.close()
