"""The `tscl` command line: thin Typer commands over the library. Data goes to stdout, logs and
progress to stderr; bad input exits with code 2 (full traceback with --debug)."""

from __future__ import annotations

import json
import os
import shlex
import sys
from dataclasses import replace
from enum import StrEnum
from pathlib import Path
from typing import TYPE_CHECKING, Annotated

import typer
from rich.console import Console
from rich.text import Text

from tscl import __version__
from tscl.cost import CONFIRM_ABOVE_CORE_HOURS, CostEstimate, format_core_hours
from tscl.cpus import usable_cpus
from tscl.errors import UsageError
from tscl.interrupt import Interrupted, stop_on_signals
from tscl.reports.statistic_names import PER_RUN, PER_SEED
from tscl.spec import NO_SCALE_LABEL
from tscl.terminal import print_table, reader_may_stop

if TYPE_CHECKING:  # the reports import matplotlib: only the commands that need them do
    from tscl.reports.catalog import Report, Request
    from tscl.spec import JobSpec


class _App(typer.Typer):
    """The Typer app, with a results folder (or an output file) that refuses a write ending in
    one line and exit code 3 instead of a traceback, whichever command and whichever process (a
    worker, a Ray task) met it."""

    def __call__(self, *args, **kwargs):
        from tscl.errors import UNWRITABLE_EXIT, StoreUnwritable, is_unwritable

        try:
            return super().__call__(*args, **kwargs)
        except (StoreUnwritable, OSError) as error:
            if (isinstance(error, OSError) and not is_unwritable(error)) or _state["debug"]:
                raise
            if isinstance(error, OSError):
                error = StoreUnwritable.from_os_error(error, "the results folder")
            stderr.print(
                Text.assemble(("error:", "bold red"), f" {error}. {_UNWRITABLE_ADVICE}"),
                highlight=False,
            )
            sys.exit(UNWRITABLE_EXIT)


# What the line of a refused write says after the path and the error.
_UNWRITABLE_ADVICE = (
    "Nothing finished was lost; once the disk has room or the folder is writable, run the same "
    "command again: every unfinished job resumes from its last checkpoint"
)

app = _App(
    help="Teacher-student curriculum learning: declare experiments as TOML grids, run them as "
    "deterministic resumable jobs, query the Parquet results with SQL.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
    # Plain click help: no Rich markup, which ate "[scale.NAME]" and "'tscl[ray]'" from the help
    # text, and no "<bool>"-style type labels on flags.
    rich_markup_mode=None,
)
# no markup: messages carry TOML tables, extras and paths in brackets ("[scale.NAME]",
# "'tscl[stats]'"), which Rich would take for style tags and drop
stdout = Console(soft_wrap=True, markup=False)
stderr = Console(stderr=True, soft_wrap=True, markup=False)
_state = {"debug": False}

FileArg = Annotated[
    Path, typer.Argument(metavar="FILE", help="The experiments file, e.g. experiments.toml.")
]
ScaleOpt = Annotated[
    str | None,
    typer.Option(
        "--scale",
        "-s",
        metavar="NAME",
        help="Budget preset: tscl's smoke, mini or thesis (for any file), or one of the file's "
        "own [scale.NAME] tables. Without it the file's own values run and the jobs are "
        "labelled scale 'none'.",
    ),
]
OnlyOpt = Annotated[
    list[str] | None,
    typer.Option(
        "--only",
        metavar="KEY=VALUE",
        help="Keep jobs with KEY=VALUE (experiment, job, or any parameter such as task, seed, "
        "student.learning_rate). Repeat a key for any of several values; different keys must all match.",
    ),
]
ResultsOpt = Annotated[
    Path, typer.Option("--results", "-r", metavar="FOLDER", help="The results folder.")
]
ExperimentsFileOpt = Annotated[
    Path,
    typer.Option(
        "--experiments", metavar="FILE", help="The experiments file that declares the jobs."
    ),
]


class TableFormat(StrEnum):
    table = "table"
    csv = "csv"
    json = "json"


class Executor(StrEnum):
    local = "local"
    ray = "ray"


class PlanFormat(StrEnum):
    table = "table"
    json = "json"


def _fail(error: Exception) -> typer.Exit:
    if _state["debug"]:
        raise error
    stderr.print(Text.assemble(("error:", "bold red"), f" {error}"), highlight=False)
    return typer.Exit(2)


def _version(value: bool) -> None:
    if value:
        stdout.print(f"tscl {__version__}")
        raise typer.Exit()


@app.callback()
def main(
    debug: Annotated[bool, typer.Option("--debug", help="Show full tracebacks.")] = False,
    version: Annotated[
        bool, typer.Option("--version", callback=_version, is_eager=True, help="Print the version.")
    ] = False,
) -> None:
    _state["debug"] = debug


def _check_results_folder(results: Path) -> None:
    if results.exists() and not results.is_dir():
        raise UsageError(f"--results {results}: expected a folder, found a file")


def _require_store(results: Path) -> None:
    """A store to read: the folder exists and holds at least one job."""
    from tscl.store import job_dirs

    _check_results_folder(results)
    if not results.exists():
        raise UsageError(
            f"--results {results}: no such folder; `tscl run` creates it, or pass the folder "
            "that holds your results"
        )
    if not job_dirs(results):
        raise UsageError(f"--results {results}: holds no results (no jobs/ folder with jobs in it)")


def _report_scale(results: Path, asked: str | None) -> str:
    """The scale label a report reads ("none" for jobs run without --scale): the one asked
    for, or the only one in the store."""
    from tscl.store import distinct_values

    present = distinct_values(results, "scale")
    shown = ", ".join(present)
    if asked is not None:
        label = asked
        if label not in present:
            raise UsageError(
                f"--scale {asked}: no results at that scale in {results}; it holds: {shown}"
            )
        return label
    if len(present) != 1:
        raise UsageError(
            f"{results} holds results of several scales ({shown}): choose one with --scale"
        )
    return present[0]


def _report_version(results: Path, asked: int | None) -> int:
    """The algorithm version a report reads: the one asked for, else this tscl's; a store with
    rows of older versions only is refused with the option that reads it."""
    from tscl import ALGORITHM_VERSION
    from tscl.store import distinct_values

    present = distinct_values(results, "algorithm_version")
    shown = ", ".join(map(str, present))
    if asked is not None:
        if asked not in present:
            raise UsageError(
                f"--algorithm-version {asked}: no rows of that version in {results}; "
                f"it holds: {shown}"
            )
        return asked
    if present and ALGORITHM_VERSION not in present:
        raise UsageError(
            f"{results} holds rows of algorithm version {shown} only, and this tscl writes "
            f'version {ALGORITHM_VERSION} (docs/store.md, "Algorithm versions"): read them with '
            f"--algorithm-version {present[-1]}"
        )
    return ALGORITHM_VERSION


def _load(file: Path, scale: str | None, only: list[str] | None):
    import warnings

    from tscl.dsl import load_jobs
    from tscl.errors import DSLWarning
    from tscl.plan import select

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", DSLWarning)
        jobs = load_jobs(file, scale)
    selected = select(jobs, only or [])
    chosen = {name for job in selected for name in job.experiments}
    for warning in caught:
        if issubclass(warning.category, DSLWarning):
            # of the experiments this command runs or plans, not of every one in the file
            experiment = getattr(warning.message, "experiment", None)
            if experiment is None or experiment in chosen:
                stderr.print(f"warning: {warning.message}", highlight=False, markup=False)
        else:
            warnings.warn_explicit(
                warning.message, warning.category, warning.filename, warning.lineno
            )
    return selected


@app.command()
def run(
    file: FileArg,
    scale: ScaleOpt = None,
    only: OnlyOpt = None,
    jobs: Annotated[
        int,
        typer.Option(
            "--jobs",
            "-j",
            min=1,
            metavar="N",
            show_default="the CPUs this process may use",
            help="Jobs run at once, one worker process each. A job "
            "evaluates on its share of the CPUs this process may use (--jobs 1 on an idle machine: all of them), or on "
            "its resources.cpus if that is more.",
        ),
    ] = usable_cpus(),
    results: ResultsOpt = Path("results"),
    executor: Annotated[
        Executor,
        typer.Option(
            "--executor",
            "-e",
            help="local: worker processes here; ray: Ray tasks (pip install 'tscl[ray]').",
        ),
    ] = Executor.local,
    address: Annotated[
        str | None,
        typer.Option(
            "--address",
            metavar="HOST:PORT",
            help="Ray: join this cluster (HOST:PORT or auto); default: start a local one with --jobs CPUs.",
        ),
    ] = None,
    yes: Annotated[
        bool,
        typer.Option(
            "--yes",
            "-y",
            help=f"Start without asking even when the estimate is above "
            f"{CONFIRM_ABOVE_CORE_HOURS:g} core-hours (needed when not on a terminal).",
        ),
    ] = False,
    rerun: Annotated[
        list[str] | None,
        typer.Option(
            "--rerun",
            metavar="KEY=VALUE",
            help="Delete what the store holds for the selected jobs matching KEY=VALUE (as "
            "--only), and run them again from scratch: repairs a damaged job.",
        ),
    ] = None,
) -> None:
    """Run the pending, partial and failed jobs of the grid; resume each from its last checkpoint.

    Prints the estimated cost first; above 2 core-hours it asks (off a terminal: needs --yes).
    Ctrl-C stops every worker within seconds and prints the command that resumes. Exit code 0
    when every selected job is done, 1 when any failed, 2 on bad input, 3 when the results
    folder refuses writes (full, read-only, no permission: fix it and run again), 130/143 when
    stopped.

    \b
    Examples:
      tscl run experiments.toml --scale smoke --only experiment=gridworld-best
      tscl run experiments.toml --scale mini --only task=Empty-5x5 --jobs 2
      tscl run experiments.toml --scale thesis --only experiment=gridworld-none --yes
      tscl run experiments.toml --scale smoke --executor ray --address auto
    """
    from tscl.grid import discard_for_rerun, plan_run, run_planned
    from tscl.plan import select
    from tscl.progress import make_reporter

    try:
        _check_results_folder(results)
        selected = _load(file, scale, only)
        again = select(selected, rerun, "--rerun") if rerun else []
        if executor == Executor.ray:
            _require_ray()
        elif address is not None:
            raise UsageError(
                f"--address {address} is for Ray: add --executor ray (the local executor runs "
                "on this machine and joins no cluster)"
            )
    except UsageError as error:
        raise _fail(error) from None
    planned = plan_run(selected, results, again)
    try:
        _check_installed(planned.todo, len(selected))
    except UsageError as error:
        raise _fail(error) from None
    if not planned.todo:
        stderr.print(f"all {len(selected)} selected jobs are done; nothing to run")
        return
    workers = min(jobs, len(planned.todo))
    if planned.cost.needs_confirmation and not yes:
        _confirm_cost(planned.cost, workers)
    try:
        discard_for_rerun(results, again)
    except UsageError as error:
        raise _fail(error) from None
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
    reporter = make_reporter(
        planned.todo,
        {j.job_id: planned.statuses[j.job_id].steps_done for j in planned.todo},
        workers,
        results,
    )
    try:
        with stop_on_signals():
            outcomes = run_planned(planned, results, jobs, executor.value, address, reporter)
    except Interrupted as stop:
        stderr.print(
            _resume_line(stop, list(planned.todo), results), highlight=False, soft_wrap=True
        )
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
    if note := _calibration_note(planned.todo, outcomes, results):
        stderr.print(note, highlight=False)
    for job_id in failed:
        stderr.print(f"  failed: {job_id}  (log: {results}/jobs/{job_id}/log.txt)")
    if failed:
        raise typer.Exit(1)


def _check_installed(todo, selected: int) -> None:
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
    next estimate on this kind of machine uses (tscl/calibration.py)."""
    from tscl.calibration import record
    from tscl.cost import calibration, cost_key, job_core_seconds
    from tscl.store import JobStore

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
    raise _fail(UsageError(f"{message}; not on a terminal, so not started: add --yes to run it"))


def _resume_line(stop: Interrupted, todo: list, results: Path) -> str:
    """One line after an interrupt: what will resume from where, and the command that does it."""
    from tscl.plan import job_status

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


@app.command()
def plan(
    file: FileArg,
    scale: ScaleOpt = None,
    only: OnlyOpt = None,
    results: ResultsOpt = Path("results"),
    format: Annotated[
        PlanFormat, typer.Option("--format", "-f", help="table or json.")
    ] = PlanFormat.table,
) -> None:
    """List the jobs of the grid with their status (done, running, partial with progress, failed,
    pending), the counts and the estimated core-hours still to run. Starts nothing.

    \b
    Examples:
      tscl plan experiments.toml --scale smoke
      tscl plan experiments.toml --scale thesis --only experiment=gridworld-best
      tscl plan experiments.toml --scale mini --format json | jq '.core_hours.total'
    """
    from tscl.plan import STATUSES, job_status
    from tscl.spec import LABEL_KEYS, differing_keys

    try:
        _check_results_folder(results)
        selected = _load(file, scale, only)
    except UsageError as error:
        raise _fail(error) from None
    from tscl.calibration import load
    from tscl.cost import calibrated_core_seconds, rough_core_seconds

    calibration = load(results)
    rows = []
    for job in selected:
        status = job_status(results, job)
        remaining = (
            0.0
            if status.status == "done"
            else calibrated_core_seconds(job.spec, status.steps_done, calibration)
        )
        rows.append(
            {
                "job_id": job.job_id, "experiments": list(job.experiments), "scale": job.spec.scale,
                **job.spec.axis_values(), "network": job.spec.student.network,
                "status": status.status, "steps_done": status.steps_done,
                "teacher_steps": job.spec.teacher_steps, "error": status.error,
                "core_hours": None if remaining is None else remaining / 3600,
                "rough_core_hours": (
                    rough_core_seconds(job.spec, status.steps_done) / 3600
                    if remaining is None else None
                ),
            }
        )  # fmt: skip
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    from tscl.plan import parse_only

    cost = _cost_by_experiment(rows, parse_only(only or []).get("experiment"))
    # the total as `tscl run` prices it: the same jobs, with the run's own start-up
    from tscl.cost import estimate

    todo = [(j.spec, r["steps_done"]) for j, r in zip(selected, rows, strict=True)
            if r["status"] != "done"]  # fmt: skip
    whole = estimate(todo, calibration)
    cost["total"], cost["calibrated"] = whole.core_hours, whole.calibrated
    if format == PlanFormat.json:
        document = {"jobs": rows, "counts": counts, "total": len(rows), "core_hours": cost}
        with reader_may_stop():
            stdout.print_json(json.dumps(document))
        return
    varying = differing_keys([job.spec for job in selected], LABEL_KEYS)
    lines = []
    for r, job in zip(rows, selected, strict=True):
        progress = (
            f"{r['status']} {r['steps_done']}/{r['teacher_steps']}"
            if r["status"] in ("partial", "running", "failed")
            else r["status"]
        )
        lines.append(
            [
                r["job_id"],
                ",".join(r["experiments"]),
                *(str(job.spec.flat()[k]) for k in varying),
                progress,
            ]
        )
    with reader_may_stop():
        columns = ["job", "experiment", *varying, "status"]
        print_table(columns, lines, stdout, whole=["job"], lists=["experiment"])
    # the counts and the cost go to stderr, so that stdout in a pipe is the table alone
    stderr.print(f"{len(rows)} jobs: " + ", ".join(f"{n} {s}" for s, n in counts.items() if n))
    stderr.print(
        f"estimated core-hours still to run: {_cost_text(cost, cost['total'])}; an "
        'upper bound for students that learn (docs/experiments.md, "What a run costs")',
        highlight=False,
    )
    if cost["calibrated"]:
        stderr.print(f"  {cost['calibrated']}", highlight=False)
    if len(cost["experiments"]) > 1:
        stderr.print(
            "core-hours by experiment (a job that several experiments declare counts in each):",
            highlight=False,
        )
        for name, entry in cost["experiments"].items():
            stderr.print(f"  {name}  {_cost_text(entry, entry['core_hours'])}", highlight=False)
    chosen = parse_only(only or []).get("experiment")
    for warning in _power_warnings(file, scale, selected, results, chosen):
        stderr.print(warning, highlight=False)
    try:
        _check_installed(selected, len(selected))
    except UsageError as error:  # `tscl run` would refuse these jobs: say so now
        stderr.print(f"note: {error}", highlight=False)


def _power_warnings(
    file: Path, scale: str | None, selected: list, results: Path, chosen: set[str] | None
) -> list[str]:
    """For each thesis table named like a selected experiment (those of `--only experiment=`
    when given): how many of its neighbouring column pairs the declared seeds cannot tell apart
    at the thesis's differences (80% power, tscl/reports/power.py)."""
    from tscl.reports import power
    from tscl.reports.tables import TABLES

    experiments = {e for job in selected for e in job.experiments}
    names = sorted((experiments & chosen if chosen else experiments) & set(TABLES))
    if not names:
        return []
    if not power.available():
        return [f"note: the seeds' power check needs scipy: {power.INSTALL_HINT}"]
    jobs = _quietly_loaded(file, scale)  # its warnings were printed when it was planned
    label = jobs[0].spec.scale if jobs else NO_SCALE_LABEL
    warnings = []
    for name in names:
        rows = [
            r for r in power.power_rows(TABLES[name], jobs, results, label) if r.sigma is not None
        ]
        short = [r for r in rows if r.too_few]
        if short:
            declared = sorted({r.seeds_declared for r in short})
            warnings.append(
                f"warning: {name}: {len(short)} of {len(rows)} neighbouring column pairs cannot be "
                f"told apart with {'/'.join(map(str, declared))} seeds per column at the "
                f"thesis's differences (80% power; tscl report --table {name} --power)"
            )
    return warnings


def _cost_by_experiment(rows: list[dict], chosen: set[str] | None) -> dict:
    """Remaining core-hours per experiment (those `chosen` by --only, if any) and in total (a job
    two experiments declare counts in each of them, and once in the total)."""
    experiments: dict[str, dict] = {}
    for row in rows:
        for name in row["experiments"]:
            if chosen and name not in chosen:
                continue
            entry = experiments.setdefault(
                name, {"core_hours": 0.0, "unknown": 0, "rough_core_hours": 0.0}
            )
            entry["core_hours"] += row["core_hours"] or 0.0
            entry["unknown"] += row["core_hours"] is None
            entry["rough_core_hours"] += row["rough_core_hours"] or 0.0
    return {
        "experiments": experiments,
        "total": sum(row["core_hours"] or 0.0 for row in rows),
        "unknown": sum(row["core_hours"] is None for row in rows),
        "rough_core_hours": sum(row["rough_core_hours"] or 0.0 for row in rows),
    }


def _cost_text(entry: dict, hours: float) -> str:
    from tscl.cost import format_core_hours, unknown_cost_text

    return format_core_hours(hours) + unknown_cost_text(entry["unknown"], entry["rough_core_hours"])


@app.command()
def query(
    sql: Annotated[
        str,
        typer.Argument(
            metavar="SQL", help="DuckDB SQL over the tables jobs, steps, evals, train, final."
        ),
    ],
    results: ResultsOpt = Path("results"),
    format: Annotated[
        TableFormat, typer.Option("--format", "-f", help="table, csv or json.")
    ] = TableFormat.table,
) -> None:
    """Run DuckDB SQL over the result store (tables: docs/store.md).

    In a pipe the table is tab-separated; --format csv writes list columns as JSON text.

    \b
    Examples:
      tscl query "SELECT task, max(mean_return) FROM evals GROUP BY task"
      tscl query "SELECT job_id, status, steps_done FROM jobs WHERE status <> 'done'"
      tscl query "SELECT * FROM evals WHERE task = 'Empty-5x5'" --format csv > evals.csv
    """
    import duckdb

    from tscl import query_output
    from tscl.store import connect

    try:
        _require_store(results)
        answer = connect(results).execute(sql)
        if answer.description is None:
            return
        columns = [described[0] for described in answer.description]
        rows = query_output.fetched_rows(answer)
        with reader_may_stop():
            if format == TableFormat.csv:
                query_output.write_csv(columns, rows, sys.stdout)
            elif format == TableFormat.json:
                query_output.write_json(columns, rows, sys.stdout)
            else:
                cells = [[_cell(v) for v in row] for row in rows]
                print_table(columns, cells, stdout, whole=_id_columns(columns),
                            lists=_list_columns(columns, cells))  # fmt: skip
    except duckdb.Error as error:
        raise _fail(UsageError(f"query failed: {error}")) from None
    except UsageError as error:
        raise _fail(error) from None


def _id_columns(columns: list[str]) -> list[str]:
    """A query's id columns (job_id, ...): never broken on a terminal, so they can be copied."""
    return [c for c in columns if c == "id" or c.endswith("_id")]


def _list_columns(columns: list[str], cells: list[list[str]]) -> list[str]:
    """A query's columns of comma-separated names (the jobs' `experiments`): a terminal breaks
    them after a comma, not inside a name such as first-result."""
    return [
        name for i, name in enumerate(columns)
        if any("," in row[i] for row in cells) and not any(", " in row[i] for row in cells)
    ]  # fmt: skip


def _cell(value: object) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return "NULL" if value is None else str(value)


class ReportFormat(StrEnum):
    md = "md"
    latex = "latex"
    csv = "csv"


# the --stat choices: the statistics' names (tscl/reports/statistic_names.py, no scipy import)
StatisticName = StrEnum(
    "StatisticName", {name.replace("-", "_"): name for name in (*PER_SEED, *PER_RUN)}
)


def _emit(text: str, out: Path | None) -> None:
    """A report's text to `out` (atomically) or to stdout."""
    if out is None:
        with reader_may_stop():
            sys.stdout.write(text)
        return
    from tscl.atomic import atomic_write_bytes

    atomic_write_bytes(out, text.encode())
    stderr.print(f"wrote {out}")


@app.command()
def report(
    table: Annotated[
        str | None,
        typer.Option("--table", "-t", metavar="NAME", help="The table to build (see --list)."),
    ] = None,
    figure: Annotated[
        str | None,
        typer.Option(
            "--figure", metavar="NAME", help="The figure to draw, as PNG and PDF (see --list)."
        ),
    ] = None,
    all_reports: Annotated[
        bool,
        typer.Option("--all", help="Every table (md) and figure into --out DIR, with an index.md."),
    ] = False,
    list_reports: Annotated[
        bool, typer.Option("--list", help="List the reports with their thesis labels.")
    ] = False,
    scale: Annotated[
        str | None,
        typer.Option(
            "--scale",
            "-s",
            metavar="NAME",
            help="Which scale's results to show ('none': jobs run without --scale). Default: "
            "the scale of the results in the store, when they are all of one.",
        ),
    ] = None,
    format: Annotated[
        ReportFormat,
        typer.Option(
            "--format",
            "-f",
            help="md, latex or csv, for every table (--power, --compare-columns and "
            "sample-efficiency included).",
        ),
    ] = ReportFormat.md,
    stat: Annotated[
        StatisticName,
        typer.Option(
            "--stat",
            help="Over a cell's seeds: max (± std, the thesis's), mean or iqm (95% bootstrap CIs). "
            "Over a column's runs x tasks with stratified-bootstrap CIs (Agarwal et al. 2021): "
            "iqm-runs, mean-runs, median-runs, optimality-gap (docs/reports.md).",
        ),
    ] = StatisticName.max,
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            "-o",
            metavar="PATH",
            help="Table: a file (default stdout). Figure: FILE (.png and .pdf). --all: a folder.",
        ),
    ] = None,
    strict: Annotated[
        bool, typer.Option("--strict", help="Exit 1 when any cell is missing or partial.")
    ] = False,
    explain: Annotated[
        bool,
        typer.Option(
            "--explain", help="List the jobs, seeds and rows behind every cell (on stderr)."
        ),
    ] = False,
    experiments: ExperimentsFileOpt = Path("experiments.toml"),
    compare: Annotated[
        str | None,
        typer.Option(
            "--compare",
            metavar="thesis",
            help="thesis: show the thesis's number and the difference in every cell.",
        ),
    ] = None,
    threshold: Annotated[
        float,
        typer.Option(
            "--threshold",
            metavar="RETURN",
            help="sample-efficiency: the return of 'time to threshold'.",
        ),
    ] = 0.5,
    experiment: Annotated[
        str | None,
        typer.Option(
            "--experiment",
            "-x",
            metavar="NAME",
            help="Any experiment of --experiments, yours included: a table comparing whatever "
            "varies in it (a column per combination, rows total, % solved and each task), or "
            "with --figure learning-curves|teacher-sampling its figure.",
        ),
    ] = None,
    compare_columns: Annotated[
        str | None,
        typer.Option(
            "--compare-columns",
            metavar="A,B[,C...]",
            help="With --table or --experiment: the probability that each column beats each "
            "later one (runs x tasks, stratified-bootstrap 95% CI) instead of the table.",
        ),
    ] = None,
    power: Annotated[
        bool,
        typer.Option(
            "--power",
            help="How many seeds per column a t-test needs to separate each pair of "
            "neighbouring columns with 80% power: with --table at the thesis's difference, with "
            "--experiment (or a table beyond the thesis, such as teacher-zoo) at the store's own "
            "difference and spread.",
        ),
    ] = False,
    profile: Annotated[
        bool,
        typer.Option(
            "--profile",
            help="With --table or --experiment and --out FILE: performance profiles (fraction of "
            "runs x tasks above each score) per column, with 95% bands.",
        ),
    ] = False,
    only: Annotated[
        list[str] | None,
        typer.Option(
            "--only",
            metavar="KEY=VALUE",
            help="With --figure: draw these jobs (as tscl run's --only), e.g. --figure "
            "teacher-sampling --only teacher=lp --only seed=2.",
        ),
    ] = None,
    algorithm_version: Annotated[
        int | None,
        typer.Option(
            "--algorithm-version",
            metavar="N",
            help="Read the rows an older tscl wrote (its tscl.ALGORITHM_VERSION), e.g. "
            "results/published/previous. Default: this tscl's version.",
        ),
    ] = None,
    html_page: Annotated[
        Path | None,
        typer.Option(
            "--html",
            metavar="DIR",
            help="With --experiment or --table: one self-contained page, DIR/index.html (the "
            "table, learning curves per task, each job's teacher sampling, the statistics "
            "with their intervals, the jobs).",
        ),
    ] = None,
    results: ResultsOpt = Path("results"),
) -> None:
    """Regenerate a thesis table or figure from the store, saying exactly which cells are missing.

    Cells are the thesis's (rows, columns, best value per row in bold); a missing or partial cell
    says so, and the summary on stderr gives the `tscl run` that fills it.

    \b
    Examples:
      tscl report --list
      tscl report --table gridworld-best --scale smoke
      tscl report --table gridworld-transfer --stat iqm --compare thesis
      tscl report --figure transfer-learning-curves --out figures/curves
      tscl report --all --out reports/
      tscl report --experiment my-curriculum --experiments mine.toml --stat iqm
      tscl report --experiment my-curriculum --experiments mine.toml --figure learning-curves --out curves
      tscl report --table gridworld-best --stat iqm-runs
      tscl report --table gridworld-best --compare-columns CMDP,LP,Uniform
      tscl report --table gridworld-best --profile --out figures/profiles
      tscl report --table gridworld-transfer --power
      tscl report --experiment my-curriculum --experiments mine.toml --power
      tscl report --figure teacher-sampling --only teacher=ppo --only seed=2 --out sampling
      tscl report --table gridworld-best --results results/published/previous \\
          --algorithm-version 2
      tscl report --experiment my-curriculum --experiments mine.toml --html report/
    """
    from tscl.reports.catalog import REPORTS, comparison_report, experiment_report, power_report

    if list_reports or (
        table is None and figure is None and not all_reports and experiment is None
        and html_page is None
    ):  # fmt: skip
        listing = [(r.name, r.kind, r.label, r.title) for r in REPORTS.values()]
        print_table(["report", "kind", "thesis label", "title"], listing, stdout, whole=["report"])
        return
    try:
        if html_page is not None:  # before the other options' checks: the page has them all
            _check_page_options(experiment, table, figure is not None or all_reports or power
                                or profile or compare_columns is not None)  # fmt: skip
        request, chosen = _report_request(
            table, figure, all_reports, experiment, experiments, results, scale, out, compare,
            algorithm_version,
        )  # fmt: skip
        request = replace(
            request, stat=stat.value, format=format.value, threshold=threshold, compare=compare == "thesis",
            experiments_file=str(experiments),
        )  # fmt: skip
        if only:
            request = _selected(request, only, figure)
        if html_page is not None:
            _write_page(request, html_page, experiment, table)
            return
        built = None
        if power:
            built = power_report(request, table, experiment)
        elif compare_columns is not None or profile:
            built = comparison_report(request, table, experiment, compare_columns, profile, out)
        elif experiment is not None:
            built = experiment_report(request, experiment, figure)
        elif all_reports:
            from tscl.reports.index import write_all

            assert out is not None
            index, empty, incomplete = write_all(request, out)
            stderr.print(f"wrote {index}")
            for name in empty:
                stderr.print(f"figure {name}: no data (no done job at scale {request.scale})")
            if strict and incomplete:
                raise typer.Exit(1)
            return
        else:
            assert chosen is not None
            built = chosen.build(request)
    except UsageError as error:
        raise _fail(error) from None
    if built.figure is not None:
        from tscl.reports.figures import save

        assert out is not None
        try:
            written = save(built.figure, out)
        except OSError as error:
            raise _fail(UsageError(f"cannot write {out}: {error.strerror}")) from None
        for path in written:
            stderr.print(f"wrote {path}")
    else:
        _emit(built.text, out)
        if explain and built.explanation:  # stderr: stdout stays the table alone (valid CSV)
            sys.stderr.write(built.explanation)
    stderr.print(built.notes, highlight=False, end="")
    if strict and built.incomplete:
        raise typer.Exit(1)


def _check_page_options(experiment: str | None, table: str | None, other: bool) -> None:
    if other or (experiment is None) == (table is None):
        raise UsageError(
            "--html DIR takes --experiment NAME or --table NAME, and none of --figure, --all, "
            "--power, --profile, --compare-columns (the page has them all)"
        )


def _write_page(request: Request, out: Path, experiment: str | None, table: str | None) -> None:
    """`--html DIR`: the page of an experiment or a table (tscl/reports/page.py)."""
    from tscl.reports.page import write_page

    try:
        path = write_page(request, out, experiment, table)
    except OSError as error:
        raise UsageError(f"cannot write {out}: {error.strerror}") from None
    stderr.print(f"wrote {path}", highlight=False)


def _report_request(
    table: str | None,
    figure: str | None,
    all_reports: bool,
    experiment: str | None,
    experiments: Path,
    results: Path,
    scale: str | None,
    out: Path | None,
    compare: str | None,
    algorithm_version: int | None = None,
) -> tuple[Request, Report | None]:
    """The checked options of `tscl report`: (the request, the catalog's report or None)."""
    from tscl.reports.catalog import FIGURE, TABLE, Request, reports_of

    tables, figures = reports_of(TABLE), reports_of(FIGURE)
    if compare not in (None, "thesis"):
        raise UsageError(f"--compare {compare!r}: the only comparison is 'thesis'")
    if table is not None and table not in tables:
        raise UsageError(f"unknown table {table!r}; tables: {', '.join(tables)}")
    if experiment is not None and (table is not None or all_reports):
        raise UsageError("--experiment builds its own table: leave out --table and --all")
    if figure is not None and figure not in figures and experiment is None:
        raise UsageError(f"unknown figure {figure!r}; figures: {', '.join(figures)}")
    if (figure is not None or all_reports) and out is None:
        raise UsageError(
            "--figure and --all need --out (a file name for a figure, a folder for --all)"
        )
    chosen = tables.get(table or "") or (figures.get(figure or "") if experiment is None else None)
    if chosen is not None and not chosen.needs_store:  # the thesis's own numbers
        return Request((), results, NO_SCALE_LABEL), chosen
    _require_store(results)
    scale = _report_scale(results, scale)
    version = _report_version(results, algorithm_version)
    if not experiments.is_file():
        raise UsageError(
            f"--experiments {experiments}: no such file. A report finds its jobs in the "
            "experiments file that declares them: pass yours with --experiments FILE (the "
            "default is experiments.toml in the current folder)"
        )
    request = Request(_quietly_loaded(experiments, scale, version), results, scale)
    return request, chosen


def _quietly_loaded(file: Path, scale: str | None, version: int | None = None):
    """The file's jobs without its DSLWarnings: a report of the file, or a second reading of it
    within one command, is not the place to repeat what `plan` and `run` say of its budget."""
    import warnings

    from tscl import ALGORITHM_VERSION
    from tscl.dsl import load_jobs
    from tscl.errors import DSLWarning

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", DSLWarning)
        return load_jobs(file, scale, ALGORITHM_VERSION if version is None else version)


def _selected(request: Request, only: list[str], figure: str | None) -> Request:
    """`--only`: a figure of the chosen jobs (tables show every declared job of their cells)."""
    from tscl.plan import select

    if figure is None:
        raise UsageError(
            "--only chooses the jobs of a figure (e.g. --figure teacher-sampling --only "
            "teacher=lp --only seed=2); a table shows every job its cells declare"
        )
    return replace(request, jobs=tuple(select(request.jobs, only)), selected=True)


@app.command()
def prune(results: ResultsOpt = Path("results")) -> None:
    """Free the disk that finished jobs no longer need: their checkpoints and PCA bases.

    A finished job keeps its rows, spec, log and final student (final_student.pt, written from
    the checkpoint for jobs finished before tscl did this itself); unfinished jobs are not
    touched (docs/store.md lists every file).

    \b
    Examples:
      tscl prune
      tscl prune --results /shared/tscl-results
    """
    from tscl.migrations import final_models_of_checkpoint
    from tscl.store import JobStore, job_dirs

    try:
        _require_store(results)
    except UsageError as error:
        raise _fail(error) from None
    freed, pruned = 0, 0
    for folder in job_dirs(results):
        store = JobStore(results, folder.name)
        with store.lock() as acquired:
            row = store.job_row() if acquired else None
            if not row or row["status"] != "done":
                continue
            if not store.final_path.exists() and store.checkpoint_path.exists():
                store.save_final(final_models_of_checkpoint(store.load_checkpoint()))
                freed -= store.final_path.stat().st_size
            released = store.drop_resume_files()
            freed += released
            pruned += released > 0
    stderr.print(f"pruned {pruned} finished jobs, freed {freed / 2**20:.1f} MiB in {results}/")


@app.command()
def tasks(
    suite: Annotated[
        str | None,
        typer.Argument(
            metavar="SUITE",
            help='minigrid (the default), football, or a suite of your own ("package.module:Class").',
            show_default=False,
        ),
    ] = None,
    experiment: Annotated[
        str | None,
        typer.Option(
            "--experiment",
            "-x",
            metavar="NAME",
            help="The tasks of this experiment's suite instead (a gymnasium suite's "
            "tasks are an experiment's own), with their environment ids and arguments.",
        ),
    ] = None,
    experiments: ExperimentsFileOpt = Path("experiments.toml"),
    scale: Annotated[
        str | None,
        typer.Option(
            "--scale", "-s", metavar="NAME", help="The scale the experiment's jobs are read at."
        ),
    ] = None,
) -> None:
    """List the tasks of a suite with their episode limits, and its observations and actions
    (on stderr).

    \b
    Examples:
      tscl tasks
      tscl tasks football
      PYTHONPATH=examples tscl tasks corridor_suite:CorridorSuite
      tscl tasks --experiment gymnasium-doorkey-sizes --experiments experiments.toml
    """
    import numpy

    from tscl.envs import get_suite
    from tscl.envs.suite import takes_tasks_from_experiment

    try:
        if experiment is not None:
            if suite is not None:
                raise UsageError("give a SUITE or --experiment, not both")
            found, definitions = _experiment_suite(experiments, experiment, scale)
        elif takes_tasks_from_experiment(suite or "minigrid"):
            raise UsageError(
                f"suite {suite!r} takes its tasks from an experiment: tscl tasks --experiment "
                "NAME --experiments FILE lists an experiment's"
            )
        else:
            found, definitions = get_suite(suite or "minigrid"), {}
    except ValueError as error:
        raise _fail(UsageError(str(error))) from None
    except UsageError as error:
        raise _fail(error) from None
    rows = [(t, found.max_steps(t)) for t in found.tasks]
    if definitions:
        columns = ["task", "max_steps", "id", "kwargs"]
        rows = [
            (t, limit, definitions[t].env_id, json.dumps(definitions[t].kwargs_dict()))
            for t, limit in rows
        ]
    else:
        columns = ["task", "max_steps"]
    with reader_may_stop():
        print_table(columns, rows, stdout, whole=["task", "id"])
    dtype = numpy.dtype(found.obs_dtype).name  # get_suite completes a plugin's defaults
    if found.frame_shape:  # an image followed by a vector (football's frames, previous action)
        shape = "x".join(map(str, found.frame_shape))
        observed = f"{shape} {dtype} frames and {found.extra_inputs} more inputs"
    else:
        observed = f"{'x'.join(map(str, found.obs_shape))} {dtype}"
    stderr.print(
        f"{len(found.tasks)} tasks; observations {observed}, {found.num_actions} actions",
        highlight=False,
    )


def _experiment_suite(file: Path, name: str, scale: str | None) -> tuple:
    """The suite of experiment `name`'s jobs (a UsageError if they run several) and its task
    definitions by name ({} for a suite with tasks of its own)."""
    from tscl.reports.experiment import experiment_jobs
    from tscl.spec import resolve

    jobs = experiment_jobs(_load(file, scale, None), name)
    suites = sorted({j.spec.suite for j in jobs})
    if len(suites) > 1:
        raise UsageError(
            f"--experiment {name!r} runs several suites ({', '.join(suites)}): name one"
        )
    spec = jobs[0].spec
    return resolve(spec).suite, {d.name: d for d in spec.task_definitions}


if __name__ == "__main__":
    app()
