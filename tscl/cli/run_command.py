"""`tscl run`: run the pending, partial and failed jobs of a grid, resuming each."""

from __future__ import annotations

import os
import shlex
import sys
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer

from tscl.cli.common import (
    FileArg,
    OnlyOpt,
    ResultsOpt,
    ScaleOpt,
    app,
    check_results_folder,
    fail,
    load_selected,
    stderr,
)
from tscl.foundation.cpus import usable_cpus
from tscl.foundation.errors import UsageError
from tscl.foundation.interrupt import Interrupted, stop_on_signals
from tscl.planning.cost import CONFIRM_ABOVE_CORE_HOURS, CostEstimate, format_core_hours
from tscl.remote.bucket import is_bucket_url

if TYPE_CHECKING:  # annotations only
    from tscl.experiments.spec import JobSpec
    from tscl.remote.location import Results


class Executor(StrEnum):
    local = "local"
    ray = "ray"


JobsOpt = Annotated[
    int,
    typer.Option(
        "--jobs", "-j", min=1, metavar="N", show_default="the CPUs this process may use",
        help="Jobs run at once, one worker process each. A job evaluates on its share of the "
        "CPUs this process may use (--jobs 1 on an idle machine: all of them), or on its "
        "resources.cpus if that is more.",
    ),
]  # fmt: skip
ExecutorOpt = Annotated[
    Executor,
    typer.Option(
        "--executor", "-e",
        help="local: worker processes here; ray: Ray tasks (pip install 'tscl[ray]').",
    ),
]  # fmt: skip
AddressOpt = Annotated[
    str | None,
    typer.Option(
        "--address", metavar="HOST:PORT",
        help="Ray: join this cluster (HOST:PORT or auto); default: start a local one with "
        "--jobs CPUs.",
    ),
]  # fmt: skip
YesOpt = Annotated[
    bool,
    typer.Option(
        "--yes", "-y",
        help=f"Start without asking even when the estimate is above "
        f"{CONFIRM_ABOVE_CORE_HOURS:g} core-hours (needed when not on a terminal).",
    ),
]  # fmt: skip
RerunOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--rerun", metavar="KEY=VALUE",
        help="Delete what the store holds for the selected jobs matching KEY=VALUE (as "
        "--only), and run them again from scratch: repairs a damaged job.",
    ),
]  # fmt: skip


@app.command()
def run(
    file: FileArg,
    scale: ScaleOpt = None,
    only: OnlyOpt = None,
    jobs: JobsOpt = usable_cpus(),  # noqa: B008  (read once, at import: the help shows it)
    results: ResultsOpt = "results",
    executor: ExecutorOpt = Executor.local,
    address: AddressOpt = None,
    yes: YesOpt = False,
    rerun: RerunOpt = None,
) -> None:
    """Run the pending, partial and failed jobs of the grid; resume each from its last checkpoint.

    Prints the estimated cost first; above 2 core-hours it asks (off a terminal: needs --yes).
    Ctrl-C stops every worker within seconds and prints the command that resumes. Exit code 0
    when every selected job is done, 1 when any failed, 2 on bad input, 3 when the results
    folder refuses writes (full, read-only, no permission: fix it and run again) or the bucket
    cannot be reached, 130/143 when stopped.

    \b
    Examples:
      tscl run experiments.toml --scale smoke --only experiment=gridworld-best
      tscl run experiments.toml --scale mini --only task=Empty-5x5 --jobs 2
      tscl run experiments.toml --scale thesis --only experiment=gridworld-none --yes
      tscl run experiments.toml --scale smoke --executor ray --address auto
      tscl run experiments.toml --scale mini -r s3://my-bucket/tscl --executor ray
    """
    from tscl.executors.batch import discard_for_rerun, plan_run
    from tscl.remote.location import as_results

    try:
        target = as_results(results)  # a folder, or a bucket (docs/cluster.md)
        selected, again = _selection(file, scale, only, rerun, target, executor, address)
        planned = plan_run(selected, target, again)
        check_installed(planned.todo, len(selected))
    except UsageError as error:
        raise fail(error) from None
    if not planned.todo:
        stderr.print(f"all {len(selected)} selected jobs are done; nothing to run")
        return
    workers = min(jobs, len(planned.todo))
    if planned.cost.needs_confirmation and not yes:
        _confirm_cost(planned.cost, workers)
    try:
        discard_for_rerun(target, again)
    except UsageError as error:
        raise fail(error) from None
    for job in again:
        stderr.print(f"discarded what the store held for job {job.job_id}; it runs from scratch")
    where = (
        f"on Ray ({address or f'local cluster, {jobs} CPUs'})"
        if executor == Executor.ray
        else f"with {workers} worker{'s' if workers != 1 else ''}"
    )
    stderr.print(
        f"running {len(planned.todo)} of {len(selected)} jobs ({planned.resumed} resumed, "
        f"{planned.already_done} already done) {where}; estimated {planned.cost.describe()}; "
        f"results in {results}/"
    )
    _run_and_report(planned, target, jobs, workers, executor, address)


def _selection(file: Path, scale: str | None, only: list[str] | None, rerun: list[str] | None,
               results: Results, executor: Executor, address: str | None) -> tuple[list, list]:  # fmt: skip
    """The checked options: (the selected jobs, those of them --rerun discards)."""
    from tscl.planning.selection import select

    if not is_bucket_url(results):
        check_results_folder(Path(results))
    selected = load_selected(file, scale, only)
    again = select(selected, rerun, "--rerun") if rerun else []
    if executor == Executor.ray:
        _require_ray()
    elif address is not None:
        raise UsageError(
            f"--address {address} is for Ray: add --executor ray (the local executor runs "
            "on this machine and joins no cluster)"
        )
    return selected, again


def _run_and_report(planned, results: Results, jobs: int, workers: int, executor: Executor,
                    address: str | None) -> None:  # fmt: skip
    """Run the planned jobs with a progress display; the done line, the failures (exit 1), or
    after a stop the line that says how to resume (exit 130/143)."""
    from tscl.executors.batch import run_planned
    from tscl.planning.display import make_reporter
    from tscl.remote.location import readable

    steps = {j.job_id: planned.statuses[j.job_id].steps_done for j in planned.todo}
    # the done lines' teacher notes read a folder's finished rows (a bucket's: none)
    notes_from = None if is_bucket_url(results) else Path(results)
    reporter = make_reporter(planned.todo, steps, workers, notes_from)
    try:
        with stop_on_signals():
            outcomes = run_planned(planned, results, jobs, executor.value, address, reporter)
    except Interrupted as stop:
        todo = list(planned.todo)
        stderr.print(_resume_line(stop, todo, readable(results)), highlight=False, soft_wrap=True)
        raise typer.Exit(stop.exit_code) from None
    finally:
        reporter.close()
    failed = [job_id for job_id, status in outcomes.items() if status != "done"]
    elsewhere = len(reporter.counts.elsewhere) if hasattr(reporter, "counts") else 0
    stderr.print(
        f"{len(outcomes) - len(failed) - elsewhere} done"
        + (f", {elsewhere} done by another run on {results}/" if elsewhere else "")
        + f", {len(failed)} failed"
    )
    if note := _calibration_note(planned.todo, outcomes, readable(results)):
        stderr.print(note, highlight=False)
    for job_id in failed:
        stderr.print(f"  failed: {job_id}  (log: {results}/jobs/{job_id}/log.txt)")
    if failed:
        raise typer.Exit(1)


def check_installed(todo, selected: int) -> None:
    """Refuse (UsageError) a run of which some jobs need an engine that is not installed (the
    football extra after a `make demo` install), before any of them fails one by one, with the
    install line and the --only that leaves them out."""
    from tscl.envs.suite import missing_install

    missing: dict[tuple[str, str], list] = {}
    for job in todo:
        if install := missing_install(job.spec.suite, job.spec.backend):
            missing.setdefault((job.spec.suite, install), []).append(job)
    if not missing:
        return
    others = sorted({j.spec.suite for j in todo} - {suite for suite, _ in missing})
    keep = " ".join(f"--only suite={suite}" for suite in others)
    (suite, install), jobs = next(iter(missing.items()))
    raise UsageError(
        f"{len(jobs)} of the {selected} selected jobs run suite {suite!r}, whose engine is not "
        f"installed: {install}" + (f"; or leave them out: {keep}" if keep else "")
    )


def _calibration_note(todo, outcomes: dict[str, str], results: Path) -> str | None:
    """The cost model against the wall times the finished jobs' rows recorded, which the
    next estimate on this kind of machine uses (tscl/planning/calibration.py)."""
    from tscl.job.store import JobStore
    from tscl.planning.calibration import record
    from tscl.planning.cost import calibration, cost_key, job_core_seconds

    finished, measured = [], []
    for job in todo:
        if outcomes.get(job.job_id) == "done":
            row = JobStore(results, job.job_id).job_row() or {}
            finished.append((job.spec, row.get("wall_s"), job.resources.cpus))
            estimated = job_core_seconds(job.spec)
            if row.get("wall_s") and estimated:
                key = cost_key(job.spec.suite, job.spec.student.network)
                measured.append((job.job_id, key, row["wall_s"] * job.resources.cpus, estimated))
    record(results, measured)
    return calibration(finished)


def _confirm_cost(cost: CostEstimate, workers: int) -> None:
    """Ask before a run above the threshold; refuse (exit 2) where nobody can be asked."""
    wall = format_core_hours((cost.core_hours + cost.rough_core_hours) / max(workers, 1))
    message = (
        f"this run is estimated at {cost.describe()} (about {wall} h on {workers} workers; "
        f"tscl plan shows the cost per experiment)"
    )
    if sys.stdin.isatty() and sys.stderr.isatty():
        if typer.confirm(f"{message}. Start it?", default=False, err=True):
            return
        raise typer.Exit(1)
    raise fail(UsageError(f"{message}; not on a terminal, so not started: add --yes to run it"))


def _resume_line(stop: Interrupted, todo: list, results: Path) -> str:
    """One line after an interrupt: what will resume from where, and the command that does it."""
    from tscl.planning.selection import job_status

    statuses = {j.job_id: job_status(results, j) for j in todo}
    done = [i for i, s in statuses.items() if s.status == "done"]
    started = {i: s for i, s in statuses.items() if s.status != "done" and s.steps_done > 0}
    # begun: stopped before its first checkpoint (the rows it wrote are dropped on the resume)
    begun = sum(1 for i, s in statuses.items() if i not in done and i not in started
                and s.status != "pending")  # fmt: skip
    fresh = len(statuses) - len(done) - len(started) - begun
    shown = ", ".join(
        f"{i} from step {s.steps_done}" for i, s in list(started.items())[:_RESUME_LISTED]
    )
    if len(started) > _RESUME_LISTED:
        shown += f" and {len(started) - _RESUME_LISTED} more"
    parts = [f"{len(done)} finished"] if done else []
    if started:
        which = (
            "1 job will resume from its"
            if len(started) == 1
            else f"{len(started)} jobs will resume from their"
        )
        parts.append(f"{which} last checkpoint ({shown})")
    if begun:
        jobs, their = ("1 job", "its") if begun == 1 else (f"{begun} jobs", "their")
        parts.append(f"{jobs} will start again (stopped before {their} first checkpoint)")
    if fresh:
        parts.append(f"{fresh} not started yet")
    command = shlex.join(["tscl", *sys.argv[1:]])
    if os.environ.get("PYTHONPATH") and any(_imports_user_code(j.spec) for j in todo):
        # a plugin was imported through PYTHONPATH: the resume needs it too
        command = f"PYTHONPATH={shlex.quote(os.environ['PYTHONPATH'])} {command}"
    return f"stopped by {stop}: " + "; ".join(parts) + f". Resume with: {command}"


_RESUME_LISTED = 3


def _imports_user_code(spec: JobSpec) -> bool:
    """Whether `spec`'s job imports a module of the user's: a plugin teacher or suite, or a
    Gymnasium id of the "module:Env-v0" form (gymnasium imports the module first)."""
    from tscl.envs.suite import is_suite_plugin
    from tscl.teachers.registry import is_builtin

    return (
        not is_builtin(spec.teacher)
        or is_suite_plugin(spec.suite)
        or any(":" in task.env_id for task in spec.task_definitions)
    )


def _require_ray() -> None:
    try:
        import ray  # noqa: F401
    except ImportError:
        raise UsageError("the Ray executor needs Ray: pip install 'tscl[ray]'") from None
