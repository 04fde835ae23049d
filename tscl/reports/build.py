"""Compute a declared table from the store: every cell's value, the jobs behind it, what is missing."""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from tscl.experiments.spec import PlannedJob, differing_keys
from tscl.foundation.errors import UsageError
from tscl.planning.selection import matches
from tscl.reports.queries import final_returns, last_step_returns
from tscl.reports.statistics import RUN_STATISTICS, STATISTICS, Aggregate, estimate, fraction_above
from tscl.reports.tables import TableSpec, generality_filters


@dataclass(frozen=True)
class Cell:
    block: str
    row: str
    column: str
    aggregate: Aggregate | None
    needed: tuple[str, ...]  # job ids the cell needs
    used: tuple[str, ...]  # of those, the done ones whose rows went in
    seeds: tuple[int, ...]
    store_rows: int
    applicable: bool = True  # False: the thesis leaves this cell empty ("-")
    counted: str = "seeds"  # what `needed` counts: one job per seed, or per (task, seed) for None
    run: str | None = None  # a best-run column's cell: the one job whose value it is

    @property
    def status(self) -> str:
        if not self.applicable:
            return "n/a"
        if not self.needed:
            return "undeclared"
        if not self.used:
            return "missing"
        return "partial" if len(self.used) < len(self.needed) else "complete"


@dataclass(frozen=True)
class Choice:
    """The configuration a best-configuration column took (TableSpec.configurations): its
    label, the run with the highest total among every configuration's done runs (None before
    any has a total), that total, and the configurations' jobs not yet done."""

    label: str
    run: str | None
    total: float | None
    declared: int  # the jobs of all of the column's configurations
    missing: tuple[str, ...]  # of those, the ones not done

    @property
    def provisional(self) -> bool:
        """Another configuration's jobs are not all done: the choice may still change."""
        return bool(self.missing)


@dataclass(frozen=True)
class TableResult:
    spec: TableSpec  # with each best-configuration column's choice in its filters
    scale: str
    stat: str
    cells: tuple[Cell, ...]
    choices: dict[tuple[str, str], Choice] = field(default_factory=dict)  # (block, column)

    def cell(self, block: str, row: str, column: str) -> Cell:
        return next(c for c in self.cells if (c.block, c.row, c.column) == (block, row, column))

    def missing_jobs(self) -> list[str]:
        """The jobs a cell needs that are not done, and those of the configurations a
        best-configuration column has yet to compare."""
        seen: dict[str, None] = {}
        for cell in self.cells:
            for job_id in cell.needed:
                if job_id not in cell.used:
                    seen[job_id] = None
        for choice in self.choices.values():
            seen.update(dict.fromkeys(choice.missing))
        return list(seen)


def per_job_returns(results: Path, scale: str, source: str) -> tuple[dict, dict[str, int]]:
    counts: dict[str, int] = defaultdict(int)
    if source == "last":
        data: dict = defaultdict(dict)
        for job_id, task, value in last_step_returns(results, scale):
            data[job_id][task] = value
            counts[job_id] += 1
        return data, counts
    data = defaultdict(lambda: defaultdict(dict))
    for job_id, eval_seed, task, value in final_returns(results, scale):
        data[job_id][eval_seed][task] = value
        counts[job_id] += 1
    return data, counts


def row_value(row: str, returns: dict[str, float], tasks: Sequence[str]) -> float | None:
    """A job's value in `row`: "total" (sum of the tasks' mean returns) and "solved" (the
    fraction of the tasks with mean return > 0) need every one of `tasks`; a task row its own."""
    if row in ("total", "solved"):
        if not tasks or not set(returns) >= set(tasks):
            return None
        scores = [returns[t] for t in tasks]
        return float(sum(scores)) if row == "total" else float(np.mean([v > 0 for v in scores]))
    return returns.get(row)


def _total(returns: dict[str, float], tasks: Sequence[str]) -> float | None:
    return row_value("total", returns, tasks)


def resolve_configurations(
    spec: TableSpec, jobs: Sequence[PlannedJob], data: dict
) -> tuple[TableSpec, dict[tuple[str, str], Choice]]:
    """`spec` with each best-configuration column (TableSpec.configurations) narrowed to the
    configuration of its best run: the done run with the highest total over all of the column's
    configurations (ties: the configuration declared first, then the lower seed). Before any
    run has a total, the first configuration (the thesis's default, policy transfer)."""
    if not spec.configurations:
        return spec, {}
    if len(spec.blocks) != 1:
        raise ValueError(f"{spec.name}: best-configuration columns need a table of one block")
    ((block, block_filters),) = spec.blocks
    choices: dict[tuple[str, str], Choice] = {}
    columns = []
    for column, column_filters in spec.columns:
        options = spec.configurations.get(column)
        if not options:
            columns.append((column, column_filters))
            continue
        shared = {**spec.base, **block_filters, **column_filters}
        runs = [
            (index, job)
            for index, (_, option_filters) in enumerate(options)
            for job in jobs
            if matches(job, {**shared, **option_filters})
        ]
        totals = [
            (-total, index, job.spec.seed, job.job_id)
            for index, job in runs
            if (total := _total(data.get(job.job_id, {}), spec.tasks)) is not None
        ]
        best = min(totals) if totals else None
        label, chosen = options[best[1] if best else 0]
        choices[(block, column)] = Choice(
            label,
            best[3] if best else None,
            -best[0] if best else None,
            len(runs),
            tuple(job.job_id for _, job in runs if job.job_id not in data),
        )
        columns.append((column, {**column_filters, **chosen}))
    return replace(spec, columns=tuple(columns), configurations={}), choices


def column_run_scores(
    spec: TableSpec, jobs: Sequence[PlannedJob], results: Path | str, scale: str
) -> dict[tuple[str, str], dict[str, list[float]]]:
    """{(block, column): {task: its runs' scores}}: what the runs x tasks statistics, the
    probability of improvement and the performance profiles of a table are computed from."""
    if spec.source == "final":
        raise UsageError(f"{spec.name}'s cells are medians over evaluation seeds, not runs x tasks")
    data, _ = per_job_returns(Path(results), scale, spec.source)
    spec, _ = resolve_configurations(spec, jobs, data)
    found = {}
    for block, block_filters in spec.blocks:
        for column, column_filters in spec.columns:
            filters = {**spec.base, **block_filters, **column_filters}
            used = [j for j in jobs if matches(j, filters) and j.job_id in data]
            per_task = column in spec.per_task_columns
            found[(block, column)] = _run_scores(used, data, spec.tasks, per_task)
    return found


def _run_scores(
    used: Sequence[PlannedJob], data: dict, tasks: Sequence[str], per_task: bool
) -> dict[str, list[float]]:
    """{task: its runs' scores} of a column: every job's score on every task, or (the None
    column, `per_task`) each task's own single-task jobs."""
    return {
        task: [
            data[j.job_id][task]
            for j in used
            if task in data[j.job_id] and (not per_task or j.spec.task == task)
        ]
        for task in tasks
    }


def _by_runs(row: str, stat: str, scores: dict[str, list[float]]) -> Aggregate | None:
    """A cell under a runs x tasks statistic (tscl/reports/statistics.py): "total" the statistic over
    every task's runs, "solved" the fraction of runs x tasks above 0, a task row the statistic
    over that task's runs. Like the per-seed cells, the first two need every task."""
    if row in ("total", "solved"):
        if not scores or any(not runs for runs in scores.values()):
            return None
        statistic = RUN_STATISTICS[stat] if row == "total" else fraction_above(0.0)
        found = estimate(scores, statistic)
    else:
        if not scores.get(row):
            return None
        found = estimate({row: scores[row]}, RUN_STATISTICS[stat])
    return Aggregate(found.value, low=found.low, high=found.high)


def _solved_by_best_seed(
    used: Sequence[PlannedJob], data: dict, tasks: Sequence[str]
) -> Aggregate | None:
    """The None column's "% environments solved": the fraction of `tasks` whose best seed
    solves them (mean return > 0). This is the thesis's number: its 50% is 9 of the 18 best-seed
    None values of tab:gridworldBestResults above zero. Single-task jobs of different tasks that
    share a seed number have nothing to do with each other, so seeds are not paired. Like
    "total", it needs every task (at least one done seed each); None otherwise."""
    best: dict[str, float] = {}
    for job in used:
        value = data[job.job_id].get(job.spec.task)
        if value is not None:
            best[job.spec.task] = max(best.get(job.spec.task, value), value)
    if not tasks or not set(best) >= set(tasks):
        return None
    return Aggregate(float(np.mean([best[t] > 0 for t in tasks])))


def _generality_value(
    column: str, per_seed: dict[int, dict[str, float]], tasks: Sequence[str]
) -> float:
    """Median over the evaluation seeds of the total mean return or the fraction solved."""
    row = "total" if column.startswith("Total") else "solved"
    values = [row_value(row, returns, tasks) for returns in per_seed.values()]
    return float(np.median([v for v in values if v is not None]))


def _one_job_per_seed(cell: str, used: Sequence[PlannedJob]) -> None:
    """A cell takes one value per seed: two matching jobs with one seed are two configurations
    the table's filters do not tell apart, and keeping either would be a silent choice."""
    by_seed: dict[int, list[PlannedJob]] = defaultdict(list)
    for job in used:
        by_seed[job.spec.seed].append(job)
    for seed, same in sorted(by_seed.items()):
        if len(same) > 1:
            differ = differing_keys([j.spec for j in same])
            raise UsageError(
                f"report cell {cell}: {len(same)} matching jobs have seed {seed} "
                f"({', '.join(j.job_id for j in same)}), differing in {', '.join(differ)}; "
                f"keep one with --only KEY=VALUE"
            )


def build_table(
    spec: TableSpec, jobs: Sequence[PlannedJob], results: Path | str, scale: str, stat: str = "max"
) -> TableResult:
    by_runs = stat in RUN_STATISTICS
    if by_runs and spec.source == "final":
        raise UsageError(
            f"--stat {stat}: {spec.name}'s cells are medians over evaluation seeds, not runs x "
            f"tasks scores; use {', '.join(STATISTICS)}"
        )
    aggregate = STATISTICS.get(stat)
    data, counts = per_job_returns(Path(results), scale, spec.source)
    spec, choices = resolve_configurations(spec, jobs, data)
    best_run = spec.best_run and stat == "max"
    cells = []
    # the jobs of each (block, column), matched once rather than once per row: a row narrows
    # them further (a task, a generality row), and matching is most of a report's time
    selected: dict[tuple[str, str], list[PlannedJob]] = {}
    for block, block_filters in spec.blocks:
        for row in spec.rows:
            for column, column_filters in spec.columns:
                filters = {**spec.base, **block_filters, **column_filters}
                per_task = column in spec.per_task_columns
                if per_task and row == "total" and not by_runs:  # the runs x tasks have one
                    cells.append(Cell(block, row, column, None, (), (), (), 0, applicable=False))
                    continue
                row_filters = (
                    generality_filters(row) if spec.source == "final"
                    else {"task": row} if per_task and row not in ("solved", "total")
                    else {}
                )  # fmt: skip
                if set(row_filters) & set(filters):  # the row's value replaces the column's
                    needed = [j for j in jobs if matches(j, {**filters, **row_filters})]
                else:
                    if (block, column) not in selected:
                        selected[block, column] = [j for j in jobs if matches(j, filters)]
                    needed = [j for j in selected[block, column] if matches(j, row_filters)]
                used = [j for j in needed if j.job_id in data]
                if not (per_task and row in ("solved", "total")):  # one job per task and seed
                    _one_job_per_seed(f"{block or spec.name}/{row}/{column}", used)
                values: dict[int, float] = {}  # per seed, what the per-seed statistic takes
                result: Aggregate | None = None
                seeds: set[int] | None = None  # the seeds that went in, where not `values`'s
                if spec.source == "final":
                    values = {
                        j.spec.seed: _generality_value(column, data[j.job_id], spec.tasks)
                        for j in used
                    }
                elif per_task and row == "solved":
                    result = _solved_by_best_seed(used, data, spec.tasks)
                    seeds = {j.spec.seed for j in used}
                else:
                    for j in used:
                        value = row_value(
                            row if not per_task else j.spec.task, data[j.job_id], spec.tasks
                        )
                        if value is not None:
                            values[j.spec.seed] = value
                run = None
                if best_run and not per_task:  # the best run's own value, not a max per cell
                    run = _best_run(used, data, spec.tasks)
                    seed = next((j.spec.seed for j in used if j.job_id == run), None)
                    values = {seed: values[seed]} if seed in values else {}
                if by_runs:
                    result = _by_runs(row, stat, _run_scores(used, data, spec.tasks, per_task))
                elif seeds is None and values:
                    assert aggregate is not None
                    result = aggregate(np.array(list(values.values())))
                cells.append(
                    Cell(
                        block, row, column, result,
                        tuple(j.job_id for j in needed), tuple(j.job_id for j in used),
                        tuple(sorted(values if seeds is None else seeds)),
                        sum(counts[j.job_id] for j in used),
                        counted="jobs" if per_task and row in ("solved", "total") else "seeds",
                        run=run,
                    )
                )  # fmt: skip
    return TableResult(spec, scale, stat, tuple(cells), choices)


def _best_run(used: Sequence[PlannedJob], data: dict, tasks: Sequence[str]) -> str | None:
    """The job of `used` with the highest total (ties: the lower seed); None before any of them
    has one (a total needs every task)."""
    totals = [(-t, j.spec.seed, j.job_id) for j in used
              if (t := _total(data[j.job_id], tasks)) is not None]  # fmt: skip
    return min(totals)[2] if totals else None
