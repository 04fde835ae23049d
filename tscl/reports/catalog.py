"""Every report tscl makes, in one table: name -> kind, thesis label, title and builder.

`tscl report --table NAME` and `--figure NAME` build one report of this table, `--list` prints
it and `--all` builds every one of them (tscl/reports/index.py): a report added here is in all
four. A builder takes a Request (which jobs, which store, how to render) and returns a Built:
the rendered table or the figure, whether anything is missing (`--strict`), the notes for
stderr and the provenance of every cell (`--explain`).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tscl.experiments.spec import PlannedJob
from tscl.foundation.errors import UsageError

if TYPE_CHECKING:
    from matplotlib.figure import Figure

    from tscl.reports.power import PowerRow
    from tscl.reports.tables import TableSpec

TABLE, FIGURE = "table", "figure"


@dataclass(frozen=True)
class Request:
    """What to build from: the planned jobs, the store, the scale, and how to render it."""

    jobs: Sequence[PlannedJob]
    results: Path
    scale: str
    stat: str = "max"
    format: str = "md"  # md, latex or csv (tables)
    compare: bool = False  # show the thesis's number beside every cell
    threshold: float = 0.5  # sample-efficiency: the return of "time to threshold"
    experiments_file: str = "experiments.toml"
    selected: bool = False  # `--only` chose `jobs`: a figure draws those, not its default ones


@dataclass
class Built:
    text: str = ""  # a table, rendered
    figure: Figure | None = None
    incomplete: bool = False  # a cell or curve is missing or partial (`--strict` exits 1)
    empty: bool = False  # a figure with nothing to draw
    missing: list[str] = field(default_factory=list)  # a figure's curves without a done job
    notes: str = ""  # for stderr: what is complete, what is missing and how to fill it
    explanation: str = ""  # the jobs, seeds and rows behind every cell (`--explain`)


@dataclass(frozen=True)
class Report:
    name: str
    kind: str  # TABLE or FIGURE
    label: str  # the thesis's \label
    title: str
    build: Callable[[Request], Built] = field(repr=False)
    needs_store: bool = True  # False: the thesis's own numbers


def build_store_table(spec: TableSpec, request: Request) -> Built:
    """A table whose cells come from the store (a thesis table or an experiment's)."""
    from tscl.planning.selection import job_status
    from tscl.reports.build import build_table
    from tscl.reports.render import RENDERERS, explain, summary

    result = build_table(spec, request.jobs, request.results, request.scale, request.stat)
    statuses = {j.job_id: job_status(request.results, j).status for j in request.jobs}
    return Built(
        text=RENDERERS[request.format](result, request.compare),
        incomplete=any(c.status in ("missing", "partial", "undeclared") for c in result.cells),
        notes=summary(result, statuses, request.experiments_file, request.jobs),
        explanation=explain(result) + _collapses(result, request),
    )


def _collapses(result: Any, request: Request) -> str:
    """For `--explain`: each job of the table whose teacher stayed on one task for
    COLLAPSE_STEPS CMDP steps or more, or whose learned teacher stayed uniform for
    STALL_STEPS (tscl/planning/collapse.py)."""
    from tscl.planning.collapse import COLLAPSE_STEPS, STALL_STEPS, teacher_notes

    planned = {j.job_id: j for j in request.jobs}
    used = dict.fromkeys(job_id for cell in result.cells for job_id in cell.used)
    lines = [
        f"- job {job_id} (teacher {planned[job_id].spec.teacher}, seed "
        f"{planned[job_id].spec.seed}): {note}"
        for job_id in used
        if job_id in planned
        for note in teacher_notes(request.results, planned[job_id])
    ]
    if not lines:
        return ""
    return (
        f"teachers that stayed on one task for {COLLAPSE_STEPS} or more CMDP steps, or learned "
        f"teachers that stayed uniform for {STALL_STEPS} or more:\n" + "\n".join(lines) + "\n"
    )


def built_figure(figure: Figure, drawn: Any, scale: str, name: str) -> Built:
    """A drawn figure (tscl.reports.drawn.Drawn) with its notes."""
    notes = []
    if drawn.empty:
        notes.append(f"figure {name}: no data (no done job at scale {scale})")
    notes += [f"missing: {item} (no done job at scale {scale})" for item in drawn.missing]
    return Built(
        figure=figure,
        incomplete=bool(drawn.missing or drawn.empty),
        empty=drawn.empty,
        missing=list(drawn.missing),
        notes="".join(f"{line}\n" for line in notes),
    )


def _sample_efficiency(request: Request) -> Built:
    from tscl.reports.efficiency import markdown, sample_efficiency

    rows, missing = sample_efficiency(
        request.jobs, request.results, request.scale, request.threshold
    )
    return Built(
        text=markdown(rows, missing, request.scale, request.threshold, request.format),
        incomplete=bool(missing),
    )


# ---------------------------------------------------------------- reports beside the catalog's


def power_report(request: Request, table: str | None, experiment: str | None = None) -> Built:
    """`--power`: the seeds per column a t-test needs for each pair of neighbouring columns
    (a thesis table at the thesis's differences; an experiment, or a table beyond the thesis
    such as teacher-zoo, at its store's own)."""
    from tscl.reports.power import markdown, own_power_rows, power_rows
    from tscl.reports.tables import TABLES
    from tscl.reports.thesis import thesis_cells

    if experiment is not None:
        from tscl.reports.experiment import experiment_table

        spec = experiment_table(request.jobs, experiment)
        own = True
    elif table in TABLES:
        spec = TABLES[table]
        own = not thesis_cells(table)  # no thesis totals to take the differences from
    else:
        raise UsageError(f"--power needs --table (one of {', '.join(TABLES)}) or --experiment")
    build_rows = own_power_rows if own else power_rows
    rows = build_rows(spec, request.jobs, request.results, request.scale)
    return Built(
        text=markdown(spec, request.scale, rows, own=own, fmt=request.format),
        notes=_too_few_note(rows),
    )


def _too_few_note(rows: Sequence[PowerRow]) -> str:
    short = sum(r.too_few for r in rows)
    return f"{short} of {len(rows)} column pairs need more seeds than declared\n" if short else ""


def comparison_report(
    request: Request,
    table: str | None,
    experiment: str | None,
    compare_columns: str | None,
    profile: bool,
    out: Path | None,
) -> Built:
    """--compare-columns (a probability-of-improvement table) or --profile (a figure) of a
    thesis table or an experiment's table."""
    from tscl.reports.comparisons import improvement_table, profile_figure
    from tscl.reports.tables import TABLES

    if compare_columns is not None and profile:
        raise UsageError("--compare-columns and --profile: one at a time")
    if experiment is not None:
        from tscl.reports.experiment import experiment_table

        spec = experiment_table(request.jobs, experiment)
    elif table in TABLES:
        spec = TABLES[table]
    else:
        option = "--profile" if profile else "--compare-columns"
        raise UsageError(f"{option} needs --table (one of {', '.join(TABLES)}) or --experiment")
    if profile:
        if out is None:
            raise UsageError("--profile needs --out FILE (written as .png and .pdf)")
        fig, left_out = profile_figure(spec, request.jobs, request.results, request.scale)
        notes = "".join(f"left out: {c} (a task without done runs)\n" for c in left_out)
        return Built(figure=fig, incomplete=bool(left_out), notes=notes)
    assert compare_columns is not None
    text = improvement_table(
        spec, request.jobs, request.results, request.scale, compare_columns, request.format
    )
    return Built(text=text)


def experiment_report(request: Request, experiment: str, figure: str | None) -> Built:
    """`--experiment NAME`: its table, or with --figure its figure."""
    from tscl.reports.experiment import experiment_figure, experiment_table

    spec = experiment_table(request.jobs, experiment)
    if figure is None:
        return build_store_table(spec, request)
    drawn = experiment_figure(figure, request.jobs, experiment, request.results, request.scale)
    return built_figure(*drawn, request.scale, figure)


def _reports() -> dict[tuple[str, str], Report]:
    from tscl.reports.figures import FIGURES, make_figure
    from tscl.reports.reference import TITLES, reference_table, render_reference
    from tscl.reports.tables import TABLES

    def store_table(spec: TableSpec) -> Callable[[Request], Built]:
        return lambda request: build_store_table(spec, request)

    def reference(name: str) -> Callable[[Request], Built]:
        return lambda request: Built(text=render_reference(name, request.format))

    def figure(name: str) -> Callable[[Request], Built]:
        def build(request: Request) -> Built:
            drawn = make_figure(
                name, request.jobs, request.results, request.scale, request.selected
            )
            return built_figure(*drawn, request.scale, name)

        return build

    reports = [
        *(Report(n, TABLE, s.label, s.title, store_table(s)) for n, s in TABLES.items()),
        Report(
            "sample-efficiency", TABLE, "fig:sampleEfficiency",
            "Sample-efficiency metrics vs the task alone", _sample_efficiency,
        ),
        *(
            Report(n, TABLE, reference_table(n)["label"], t, reference(n), needs_store=False)
            for n, t in TITLES.items()
        ),
        *(Report(n, FIGURE, label, t, figure(n)) for n, (label, t) in FIGURES.items()),
    ]  # fmt: skip
    return {(r.kind, r.name): r for r in reports}


# (kind, name) -> report: a table and a figure may share a name (sample-efficiency).
REPORTS: dict[tuple[str, str], Report] = _reports()


def reports_of(kind: str) -> dict[str, Report]:
    """name -> report of one kind, in the catalog's order."""
    return {name: r for (k, name), r in REPORTS.items() if k == kind}
