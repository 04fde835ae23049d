"""`tscl report --experiment NAME --html DIR` (or `--table NAME --html DIR`): one page to look
at and share, DIR/index.html, self-contained (its figures are embedded PNGs, its style inline,
no script, no link to anything outside), with, in order:

1. the table, as `tscl report` prints it, with its notes;
2. the learning curves: the total and each task's, a line per column (mean over seeds, a band
   from the lowest to the highest seed);
3. each job's teacher-sampling map (its task distribution over CMDP steps);
4. the statistics with their intervals and what they mean: the probability that each column
   beats another, and the seeds a t-test would need to separate neighbouring columns;
5. the jobs, with their status, steps and what tells them apart.

Everything comes from the same builders as the terminal's reports; the page only lays them out.
"""

from __future__ import annotations

import base64
import html
import io
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

from markdown_it import MarkdownIt

from tscl.experiments.spec import PlannedJob
from tscl.foundation.atomic import atomic_write_bytes
from tscl.foundation.errors import UsageError
from tscl.reports.catalog import Request, build_store_table
from tscl.reports.tables import TableSpec

PAGE_NAME = "index.html"
MOST_COMPARED = 8  # columns in the probability-of-improvement table (pairs grow as n^2)
TASKS_PER_ROW = 4

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1400px; padding: 0 1em;
       color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #bbb; padding: 0.25em 0.6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
pre { background: #f4f4f4; padding: 0.8em; overflow-x: auto; font-size: 0.85em; }
img { max-width: 100%; border: 1px solid #ddd; }
.meaning { color: #444; max-width: 60em; }
"""

POWER_MEANING = (
    "A pair that needs far more seeds per column than were run is not answered by this grid, "
    "whatever the table above shows: its difference is within the spread of the seeds."
)


def write_page(
    request: Request, out: Path, experiment: str | None = None, table: str | None = None
) -> Path:
    """Writes out/index.html for `experiment` (or the thesis table `table`); returns its path."""
    spec, jobs = _table_and_jobs(request, experiment, table)
    what = f"experiment {experiment}" if experiment else f"table {table}"
    built = build_store_table(spec, replace(request, format="md", compare=False))
    body = [
        f"<h1>tscl report: {html.escape(what)}</h1>",
        f"<p>{html.escape(spec.title)}. Scale {html.escape(request.scale)}, statistic "
        f"{html.escape(request.stat)}, store {html.escape(str(request.results))}.</p>",
        "<h2>Table</h2>",
        _markdown(built.text),
        _pre(built.notes),
        "<h2>Learning curves</h2>",
        *_learning_curves(spec, request),
        "<h2>Teacher sampling</h2>",
        *_sampling(jobs, request),
        "<h2>Statistics</h2>",
        *_statistics(spec, request),
        "<h2>Jobs</h2>",
        _jobs_table(jobs, request),
    ]
    page = (
        '<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n'
        f"<title>tscl report: {html.escape(what)}</title>\n<style>{STYLE}</style>\n</head>\n"
        "<body>\n" + "\n".join(body) + "\n</body>\n</html>\n"
    )
    out.mkdir(parents=True, exist_ok=True)
    path = out / PAGE_NAME
    atomic_write_bytes(path, page.encode())
    return path


def _table_and_jobs(
    request: Request, experiment: str | None, table: str | None
) -> tuple[TableSpec, list[PlannedJob]]:
    """The table the page is about and the jobs its cells need (done or not)."""
    from tscl.reports.build import build_table

    if experiment is not None:
        from tscl.reports.experiment import experiment_jobs, experiment_table

        return experiment_table(request.jobs, experiment), experiment_jobs(request.jobs, experiment)
    from tscl.reports.tables import TABLES

    if table not in TABLES:
        raise UsageError(f"--html needs --experiment NAME or --table (one of {', '.join(TABLES)})")
    spec = TABLES[table]
    result = build_table(spec, request.jobs, request.results, request.scale, request.stat)
    needed = dict.fromkeys(job_id for cell in result.cells for job_id in cell.needed)
    for choice in result.choices.values():
        needed.update(dict.fromkeys(choice.missing))
    by_id = {j.job_id: j for j in request.jobs}
    return result.spec, [by_id[job_id] for job_id in needed if job_id in by_id]


def _learning_curves(spec: TableSpec, request: Request) -> list[str]:
    from tscl.reports.figures import CurveFigure, Panel, Series, curve_figure

    series = []
    for block, block_filters in spec.blocks:
        for column, column_filters in spec.columns:
            label = f"{block}: {column}" if block else column
            series.append((label, column, {**spec.base, **block_filters, **column_filters}))

    def panel(task: str | None) -> Panel:
        return Panel(
            task or "total mean return",
            tuple(
                Series(label, {**filters, "task": task} if column in spec.per_task_columns else filters)
                for label, column, filters in series
                if task is not None or column not in spec.per_task_columns
            ),
            task=task,
        )  # fmt: skip

    parts = []
    if any(column not in spec.per_task_columns for _, column, _ in series):
        total = CurveFigure("page-total", "mean over seeds, min-max band", "Total mean return",
                            (panel(None),), seeds="mean", tasks=spec.tasks)  # fmt: skip
        parts.append(_figure(*curve_figure(total, request.jobs, request.results, request.scale)))
    per_task = CurveFigure(
        "page-tasks", "mean over seeds, min-max band", "Mean return on each task",
        tuple(panel(task) for task in spec.tasks), seeds="mean", tasks=spec.tasks,
        wrap=TASKS_PER_ROW,
    )  # fmt: skip
    parts.append(_figure(*curve_figure(per_task, request.jobs, request.results, request.scale)))
    return parts


def _sampling(jobs: Sequence[PlannedJob], request: Request) -> list[str]:
    from tscl.reports.figures import sampling_maps

    taught = [j for j in jobs if j.spec.teacher != "none"]
    if not taught:
        return ["<p>No job of this page has a teacher (single-task training only).</p>"]
    fig, drawn = sampling_maps(taught, request.results, request.scale,
                               "Each job's task distribution over CMDP steps")  # fmt: skip
    if drawn.empty:
        import matplotlib.pyplot as plt

        plt.close(fig)
        return ["<p>No job with a teacher has finished a CMDP step yet.</p>"]
    return [_figure(fig, drawn)]


def _statistics(spec: TableSpec, request: Request) -> list[str]:
    from tscl.reports.comparisons import improvement_table
    from tscl.reports.power import markdown, own_power_rows

    columns = [column for column, _ in spec.columns]
    parts = []
    if len(columns) > 1:
        compared = columns[:MOST_COMPARED]
        try:
            text = improvement_table(spec, request.jobs, request.results, request.scale,
                                     ",".join(compared), "md")  # fmt: skip
            left = len(columns) - len(compared)
            if left:
                parts.append(f"<p>The first {len(compared)} columns; {left} more left out.</p>")
            parts.append(_markdown(text))  # its heading and what P(X > Y) means, as printed
        except UsageError as error:  # e.g. a table of median final returns, not runs x tasks
            parts.append(
                f"<p>Probability of improvement: not computed ({html.escape(str(error))}).</p>"
            )
        rows = own_power_rows(spec, request.jobs, request.results, request.scale)
        parts += [_markdown(markdown(spec, request.scale, rows, own=True, fmt="md")),
                  f"<p class=\"meaning\">{POWER_MEANING}</p>"]  # fmt: skip
    else:
        parts.append("<p>One column: nothing to compare.</p>")
    return parts


def _jobs_table(jobs: Sequence[PlannedJob], request: Request) -> str:
    from tscl.experiments.spec import job_labels, labels_telling_apart
    from tscl.planning.selection import job_status

    labels = [job_labels(job) for job in jobs]
    # the parameters that tell the jobs apart, as the run's progress lines name them (a
    # curriculum job's unused single-task default left out)
    keys = labels_telling_apart(jobs)
    header = ["job", "status", "CMDP steps", *keys, "seed"]
    lines = []
    for job, values in zip(jobs, labels, strict=True):
        status = job_status(request.results, job)
        lines.append([job.job_id, status.status, f"{status.steps_done}/{job.spec.teacher_steps}",
                      *(str(values.get(k, "")) for k in keys), str(job.spec.seed)])  # fmt: skip
    done = sum(line[1] == "done" for line in lines)
    rows = "\n".join(
        "<tr>" + "".join(f"<td>{html.escape(cell)}</td>" for cell in line) + "</tr>"
        for line in lines
    )
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    return f"<p>{done} of {len(lines)} done.</p>\n<table>\n<tr>{head}</tr>\n{rows}\n</table>"


def _figure(fig, drawn) -> str:
    """The figure as an embedded PNG, with what it could not draw under it."""
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=80)
    title = fig.get_suptitle() if hasattr(fig, "get_suptitle") else ""
    plt.close(fig)
    data = base64.b64encode(buffer.getvalue()).decode()
    image = f'<img alt="{html.escape(title)}" src="data:image/png;base64,{data}">'
    if drawn.missing:
        image += f"<p>Not drawn (no done job): {html.escape('; '.join(drawn.missing))}</p>"
    return f"<figure>{image}</figure>"


def _markdown(text: str) -> str:
    return MarkdownIt("commonmark", {"html": False}).enable("table").render(text)


def _pre(text: str) -> str:
    return f"<pre>{html.escape(text.rstrip())}</pre>" if text.strip() else ""
