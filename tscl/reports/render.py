"""Layouts of a computed table: Markdown, LaTeX (thesis style) and CSV, plus the completeness
summary and the per-cell provenance (--explain)."""

from __future__ import annotations

import csv
import io
from collections.abc import Callable, Sequence

from tscl import ALGORITHM_VERSION
from tscl.experiments.spec import NO_SCALE_LABEL, PlannedJob
from tscl.planning.selection import shortest_selection
from tscl.reports.build import Cell, TableResult
from tscl.reports.statistic_names import RECORDS, RUNS, SEEDS
from tscl.reports.thesis import best_results_sources, thesis_cells

ROW_LABELS = {"total": "Total mean return", "solved": "% environments solved"}


def row_label(row: str, stat: str) -> str:
    """Under a runs x tasks statistic (tscl/reports/statistics.py) the aggregate rows mean something
    else, and say so."""
    if RECORDS[stat].over == RUNS:
        if row == "total":
            return RECORDS[stat].label
        if row == "solved":
            return "% runs x tasks solved"
    return ROW_LABELS.get(row, row)


def _is_percent(cell: Cell) -> bool:
    return cell.row == "solved" or cell.column.startswith("%")


def _format(cell: Cell) -> tuple[int, str, int]:
    """How a cell's numbers are shown: (scale, unit, decimals)."""
    return (100, "%", 0) if _is_percent(cell) else (1, "", 2)


# Under every table with a "% solved" row: what it counts, which a reader would not guess.
SOLVED_NOTE = (
    "% environments solved: the share of the tasks whose mean return is above 0 (the thesis's "
    "definition, its section 4.2.2), so a task at 0.01 counts as solved, and a task set whose "
    "every return is positive (CartPole) reads 100%."
)
# Marks a thesis number that is not the run of its column's total (`notes` says so below).
OTHER_RUN = "†"


def _with_thesis(
    text: str, cell: Cell, thesis: tuple[float | None, float | None], other_run: bool = False
) -> str:
    """`text (thesis 4.44 ± 0.33, Δ -0.12)`: the published number beside ours; `other_run`
    marks a thesis cell taken from another run than its column's total (OTHER_RUN)."""
    value, spread = thesis
    if value is None:
        return f"{text} (thesis –)"
    scale, unit, digits = _format(cell)
    shown = (
        f"{value * scale:.{digits}f}{unit}"
        + ("" if spread is None else f" ± {spread * scale:.{digits}f}")
        + (OTHER_RUN if other_run else "")
    )
    if cell.aggregate is None:
        return f"{text} (thesis {shown})"
    return f"{text} (thesis {shown}, Δ {(cell.aggregate.value - value) * scale:+.{digits}f})"


def cell_text(cell: Cell, stat: str) -> str:
    """'4.44 ± 0.33', '55%', '4.4 [4.1, 4.7]'; 'missing (0/3)', '... (2/3 seeds)', 'needs every
    task (20/54 jobs)', 'not declared'."""
    if cell.status == "n/a":
        return "–"
    if cell.status == "undeclared":
        return "not declared"
    if cell.aggregate is None and cell.used:  # a total or % solved still lacks a task
        return f"needs every task ({len(cell.used)}/{len(cell.needed)} {cell.counted})"
    if cell.aggregate is None:
        return f"missing (0/{len(cell.needed)})"
    a = cell.aggregate
    scale, unit, digits = _format(cell)

    def number(x: float) -> str:
        return f"{x * scale:.{digits}f}{unit}"

    if cell.run is None and len(cell.seeds) == 1 and RECORDS[stat].over == SEEDS:
        # no spread to show, not "± 0.00"; a partial cell's "(1/3 seeds)" below says it
        text = number(a.value) + ("" if cell.status == "partial" else " (1 seed)")
    elif RECORDS[stat].spread:
        text = (
            number(a.value)
            if _is_percent(cell) or cell.run is not None  # one run's value has no spread
            else f"{number(a.value)} ± {number(a.spread or 0.0)}"
        )
    else:
        text = f"{number(a.value)} [{number(a.low)}, {number(a.high)}]"
    if cell.status == "partial":
        text += f" ({len(cell.used)}/{len(cell.needed)} {cell.counted})"
    return text


def _shown_value(cell: Cell) -> float | None:
    """The cell's value as the reader sees it (rounded as printed), so that two cells that read
    the same are both bold or neither: 0.004 is not the best of a row of 0.00s."""
    if cell.aggregate is None:
        return None
    scale, _, digits = _format(cell)
    return round(cell.aggregate.value * scale, digits)


def _best(cells: list[Cell], lower_is_better: bool = False) -> set[int]:
    values = [_shown_value(c) for c in cells]
    present = [v for v in values if v is not None]
    if len(present) < 2 or min(present) == max(present):
        return set()  # nothing to single out (the thesis does not bold rows of equal values)
    top = min(present) if lower_is_better else max(present)
    return {i for i, v in enumerate(values) if v is not None and v == top}


def _grid(result: TableResult) -> list[tuple[str, str, list[Cell]]]:
    columns = [c for c, _ in result.spec.columns]
    rows = []
    for block, _ in result.spec.blocks:
        for row in result.spec.rows:
            rows.append((block, row, [result.cell(block, row, column) for column in columns]))
    return rows


def _table(
    result: TableResult,
    bold: Callable[[str], str],
    escape: Callable[[str], str],
    compare: bool = False,
) -> tuple[list[str], list[list[str]]]:
    thesis = thesis_cells(result.spec.name)
    header = (
        ["Transfer" if result.spec.blocks[0][0] else ""] if result.spec.blocks[0][0] else []
    ) + ["Environment / Metric", *(c for c, _ in result.spec.columns)]
    lines = []
    for block, row, cells in _grid(result):
        # a gap is better low; the fraction solved stays better high under any statistic
        best = _best(
            cells, lower_is_better=RECORDS[result.stat].lower_is_better and row != "solved"
        )
        texts = [
            bold(escape(cell_text(c, result.stat)))
            if i in best
            else escape(cell_text(c, result.stat))
            for i, c in enumerate(cells)
        ]
        # a runs x tasks aggregate is not the thesis's total or % solved, a gap not a return
        record = RECORDS[result.stat]
        comparable = record.over != RUNS or (row not in ROW_LABELS and not record.lower_is_better)
        if compare and comparable:
            others = _other_runs(result)
            texts = [
                escape(_with_thesis(t, c, thesis.get((c.block, c.row, c.column), (None, None)),
                                    (c.column, c.row) in others))
                for t, c in zip(texts, cells, strict=True)
            ]  # fmt: skip
        lines.append(
            ([block] if result.spec.blocks[0][0] else []) + [row_label(row, result.stat), *texts]
        )
    return header, lines


def _other_runs(result: TableResult) -> dict[tuple[str, str], str]:
    """{(column, row): the configuration whose run it is} for the thesis's cells that are not
    the run of their column's total (tab:gridworldBestResults only)."""
    if result.spec.name != "gridworld-best":
        return {}
    return {(column, row): other for column, source in best_results_sources().items()
            for row, other in source.other_runs.items()}  # fmt: skip


def notes(result: TableResult, compare: bool = False) -> list[str]:
    """The lines under a table that say how it was built: a best-configuration table's choice
    per column and the run its cells are (TableSpec.best_run), and, beside the thesis, which
    thesis numbers come from another run than their column's total."""
    lines = []
    if result.choices:
        chosen, waiting = [], set()
        for column, _ in result.spec.columns:
            choice = result.choices.get((result.spec.blocks[0][0], column))
            run = next((c for c in result.cells if c.column == column and c.run), None)
            seed = f"seed {run.seeds[0]}" if run and run.seeds else ""
            if choice:
                chosen.append(
                    f"{column}: {choice.label.lower()} transfer" + (f", {seed}" if seed else "")
                )
                waiting.update(choice.missing)
            elif seed:
                chosen.append(f"{column}: {seed}")
        best = result.spec.best_run and result.stat == "max"
        lines.append(
            "Each column is its teacher's best configuration, the one with the run of the "
            "highest total (" + "; ".join(chosen) + "); "
            + ("its cells are that run's, so that they add up to its total and its % solved is "
               "that run's. " if best else "its cells are the statistic over that "
               "configuration's seeds. ")
            + "CMDP is the configuration of the thesis's column (PTR, policy transfer); None "
            "is each task's own best seed (its single-task runs). "
            + (f"The choice is provisional: {len(waiting)} runs of the other configurations "
               "are not done. " if waiting else "")
            + "The maximum per task over seeds, policy transfer only: "
            "`--table gridworld-best-per-task`."
        )  # fmt: skip
    if "solved" in result.spec.rows:
        lines.append(SOLVED_NOTE)
    others = _other_runs(result)
    if compare and others:
        sources = best_results_sources()
        by_column: dict[str, list[str]] = {}
        for (column, row), other in others.items():
            by_column.setdefault(column, []).append(
                f"{row} ({other or 'none of its configurations'})"
            )
        lines.append(
            f"{OTHER_RUN} The thesis's number is another run's than its column's total (found by "
            "comparing its best-results cells with its transfer tables, within 0.015): "
            + "; ".join(f"{column}, whose total is its {sources[column].configuration} run: "
                        + ", ".join(rows) for column, rows in by_column.items())
            + "."
        )  # fmt: skip
    return lines


def markdown(result: TableResult, compare: bool = False) -> str:
    header, lines = _table(result, lambda s: f"**{s}**", lambda s: s.replace("|", "\\|"), compare)
    out = [
        f"### {result.spec.title} ({result.spec.label}, scale {result.scale}, stat {result.stat})", "",
        "| " + " | ".join(header) + " |", "|" + "|".join(["---"] * len(header)) + "|",
    ]  # fmt: skip
    out += ["| " + " | ".join(line) + " |" for line in lines]
    out += [line for note in notes(result, compare) for line in ("", note)]
    return "\n".join(out) + "\n"


def latex(result: TableResult, compare: bool = False) -> str:
    def escape(text: str) -> str:
        return text.replace("%", r"\%").replace("±", r"$\pm$").replace("–", "-")

    header, lines = _table(result, lambda s: rf"\textbf{{{s}}}", escape, compare)
    out = [
        r"\begin{tabular}{" + "l" * (len(header) - len(result.spec.columns)) + "c" * len(result.spec.columns) + "}",
        r"\hline", " & ".join(rf"\textbf{{{h}}}" for h in header) + r" \\", r"\hline\hline",
    ]  # fmt: skip
    out += [" & ".join(line) + r" \\" for line in lines]
    out += [r"\end{tabular}", f"% {result.spec.label}: scale {result.scale}, stat {result.stat}"]
    out += [f"% {note}" for note in notes(result, compare)]
    return "\n".join(out) + "\n"


def csv_text(result: TableResult, compare: bool = False) -> str:
    thesis = thesis_cells(result.spec.name)
    buffer = io.StringIO()
    writer = csv.writer(buffer)
    writer.writerow(
        [
            "table",
            "scale",
            "stat",
            "block",
            "row",
            "column",
            "value",
            "std",
            "ci_low",
            "ci_high",
            "jobs_done",
            "jobs_needed",
            "seeds_done",
            "status",
            "thesis_value",
            "thesis_std",
        ]
    )
    for cell in result.cells:
        a = cell.aggregate
        writer.writerow([
            result.spec.name, result.scale, result.stat, cell.block, cell.row, cell.column,
            "" if a is None else a.value, "" if a is None or a.spread is None else a.spread,
            "" if a is None or a.low is None else a.low, "" if a is None or a.high is None else a.high,
            len(cell.used), len(cell.needed), len(cell.seeds), cell.status,
            *("" if x is None else x for x in thesis.get((cell.block, cell.row, cell.column), (None, None))),
        ])  # fmt: skip
    return buffer.getvalue()


RENDERERS = {"md": markdown, "latex": latex, "csv": csv_text}
FORMATS = tuple(RENDERERS)


def _latex_text(text: str) -> str:
    return (
        text.replace("\\", r"\textbackslash{}").replace("%", r"\%").replace("&", r"\&")
        .replace("_", r"\_").replace("#", r"\#").replace("±", r"$\pm$").replace("–", "-")
    )  # fmt: skip


def plain_table(
    title: str,
    intro: str,
    header: Sequence[str],
    rows: Sequence[Sequence[object]],
    fmt: str = "md",
    footer: str = "",
) -> str:
    """A report table that is not a grid of cells (power, comparisons, sample efficiency) in
    any of the formats: md (a heading, `intro`, the table, `footer`), latex (a tabular with the
    title as a comment) or csv (the header and the rows only)."""
    cells = [[str(v) for v in row] for row in rows]
    if fmt == "csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(header)
        writer.writerows(cells)
        return buffer.getvalue()
    if fmt == "latex":
        out = [f"% {title}", r"\begin{tabular}{" + "l" * len(header) + "}", r"\hline",
               " & ".join(rf"\textbf{{{_latex_text(h)}}}" for h in header) + r" \\", r"\hline\hline"]  # fmt: skip
        out += [" & ".join(_latex_text(c) for c in row) + r" \\" for row in cells]
        out += [r"\end{tabular}"] + ([f"% {footer}"] if footer else [])
        return "\n".join(out) + "\n"
    out = [f"### {title}", ""] + ([intro, ""] if intro else [])
    out += ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(c.replace("|", "\\|") for c in row) + " |" for row in cells]
    out += ["", footer] if footer else []
    return "\n".join(out) + "\n"


def summary(
    result: TableResult,
    statuses: dict[str, str],
    experiments_file: str,
    jobs: Sequence[PlannedJob] = (),
) -> str:
    """What is missing, and the `tscl run` that fills it (the shortest `--only` selection of
    `jobs` that does, tscl.planning.selection.shortest_selection). A job that is done but whose rows are not in
    the store is damaged: `--rerun` runs it again from scratch."""
    cells = [c for c in result.cells if c.status != "n/a"]
    complete = sum(c.status == "complete" for c in cells)
    scale = result.scale
    lines = [f"{complete} of {len(cells)} cells complete (scale {scale})."]
    undeclared = sum(c.status == "undeclared" for c in cells)
    if undeclared:
        lines.append(
            f"{undeclared} cells have no job declared in {experiments_file} at this scale."
        )
    missing = result.missing_jobs()
    damaged = [j for j in missing if statuses.get(j) == "done"]
    missing = [j for j in missing if j not in damaged]
    planned = {j.job_id: j for j in jobs}
    version = jobs[0].spec.algorithm_version if jobs else ALGORITHM_VERSION
    if version != ALGORITHM_VERSION:  # an older tscl's rows: this one cannot add to them
        lines.append(
            f"Rows of algorithm version {version}; this tscl runs version {ALGORITHM_VERSION} "
            "only, so `tscl run` fills no cell of this table (it runs the new version's jobs)."
        )
        return "\n".join(lines) + "\n"
    run = f"tscl run {experiments_file}" + (
        f" --scale {result.scale}" if result.scale != NO_SCALE_LABEL else ""
    )
    if missing:
        by_status: dict[str, int] = {}
        for job_id in missing:
            by_status[statuses.get(job_id, "pending")] = (
                by_status.get(statuses.get(job_id, "pending"), 0) + 1
            )
        lines.append(
            f"{len(missing)} jobs missing ("
            + ", ".join(f"{n} {s}" for s, n in sorted(by_status.items()))
            + "); to fill them:"
        )
        if all(j in planned for j in missing):
            selection = shortest_selection([planned[j] for j in missing], jobs, statuses)
        else:
            selection = [f"job={j}" for j in missing]
        lines.append(f"  {run} " + " ".join(f"--only {f}" for f in selection))
    if damaged:
        lines.append(
            f"{len(damaged)} jobs are marked done but their rows are missing from the store "
            "(damaged); to run them again from scratch:"
        )
        lines.append(f"  {run} " + " ".join(f"--rerun job={j}" for j in damaged))
    return "\n".join(lines) + "\n"


def explain(result: TableResult) -> str:
    lines = [f"provenance of {result.spec.name} (scale {result.scale}):"]
    for cell in result.cells:
        if cell.status == "n/a":
            continue
        where = " / ".join(
            x for x in (cell.block, row_label(cell.row, result.stat), cell.column) if x
        )
        lines.append(
            f"- {where}: {cell.status}; seeds {list(cell.seeds)}; {cell.store_rows} store rows; "
            f"jobs {', '.join(cell.used) or '-'}"
            + (
                f"; missing {', '.join(j for j in cell.needed if j not in cell.used)}"
                if cell.status in ("partial", "missing")
                else ""
            )
        )
    return "\n".join(lines) + "\n"
