"""`tscl plan`: the jobs of a grid with their status and what is left to run. Starts nothing."""

from __future__ import annotations

import json
from enum import StrEnum
from pathlib import Path
from typing import Annotated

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
    quietly_loaded,
    stderr,
    stdout,
)
from tscl.cli.run_command import check_installed
from tscl.experiments.spec import NO_SCALE_LABEL
from tscl.foundation.errors import UsageError
from tscl.foundation.terminal import print_table, reader_may_stop
from tscl.planning.cost import format_core_hours


class PlanFormat(StrEnum):
    table = "table"
    json = "json"


@app.command()
def plan(
    file: FileArg,
    scale: ScaleOpt = None,
    only: OnlyOpt = None,
    results: ResultsOpt = "results",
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
    from tscl.planning.selection import STATUSES, parse_only
    from tscl.remote.location import as_results, readable

    try:
        results = readable(as_results(results))  # a bucket's rows: in the local cache, now
        check_results_folder(results)
        selected = load_selected(file, scale, only)
    except UsageError as error:
        raise fail(error) from None
    rows, cost = _plan_rows(selected, results, parse_only(only or []).get("experiment"))
    counts = {s: sum(r["status"] == s for r in rows) for s in STATUSES}
    if format == PlanFormat.json:
        document = {"jobs": rows, "counts": counts, "total": len(rows), "core_hours": cost}
        with reader_may_stop():
            stdout.print_json(json.dumps(document))
        return
    _print_plan(rows, selected)
    # the counts and the cost go to stderr, so that stdout in a pipe is the table alone
    stderr.print(f"{len(rows)} jobs: " + ", ".join(f"{n} {s}" for s, n in counts.items() if n))
    _print_cost(cost)
    chosen = parse_only(only or []).get("experiment")
    for warning in _power_warnings(file, scale, selected, results, chosen):
        stderr.print(warning, highlight=False)
    try:
        check_installed(selected, len(selected))
    except UsageError as error:  # `tscl run` would refuse these jobs: say so now
        stderr.print(f"note: {error}", highlight=False)


def _plan_rows(selected: list, results: Path, chosen: set[str] | None) -> tuple[list[dict], dict]:
    """(one row per job with its status and remaining core-hours, the cost by experiment and
    in total as `tscl run` prices it)."""
    from tscl.planning.calibration import load
    from tscl.planning.cost import calibrated_core_seconds, estimate, rough_core_seconds
    from tscl.planning.selection import job_status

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
    cost = _cost_by_experiment(rows, chosen)
    # the total as `tscl run` prices it: the same jobs, with the run's own start-up
    todo = [(j.spec, r["steps_done"]) for j, r in zip(selected, rows, strict=True)
            if r["status"] != "done"]  # fmt: skip
    whole = estimate(todo, calibration)
    cost["total"], cost["calibrated"] = whole.core_hours, whole.calibrated
    return rows, cost


def _print_plan(rows: list[dict], selected: list) -> None:
    """The jobs' table on stdout: id, experiments, the keys that vary, status."""
    from tscl.experiments.spec import LABEL_KEYS, differing_keys

    varying = differing_keys([job.spec for job in selected], LABEL_KEYS)
    lines = []
    for r, job in zip(rows, selected, strict=True):
        progress = (
            f"{r['status']} {r['steps_done']}/{r['teacher_steps']}"
            if r["status"] in ("partial", "running", "failed")
            else r["status"]
        )
        flat = job.spec.flat()
        lines.append([r["job_id"], ",".join(r["experiments"]), *(str(flat[k]) for k in varying),
                      progress])  # fmt: skip
    with reader_may_stop():
        columns = ["job", "experiment", *varying, "status"]
        print_table(columns, lines, stdout, whole=["job"], lists=["experiment"])


def _print_cost(cost: dict) -> None:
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
    jobs = quietly_loaded(file, scale)  # its warnings were printed when it was planned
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
    from tscl.planning.cost import unknown_cost_text

    return format_core_hours(hours) + unknown_cost_text(entry["unknown"], entry["rough_core_hours"])
