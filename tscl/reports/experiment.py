"""Reports for any experiment, not only the thesis's: `tscl report --experiment NAME`.

The experiment's own jobs decide the layout. Every parameter whose value differs between its
jobs, other than the seed, makes the columns (one column per combination, e.g. "teacher=lp");
the rows are the total mean return over the evaluated tasks, the fraction solved and each task
(after the last CMDP step, as the thesis's tables); a cell aggregates the seeds with `--stat`
(max ± std, or mean / IQM with bootstrap CIs). A single-task experiment (teacher "none" with a
`task` axis) gets a column per remaining combination whose rows are each task's own jobs, as
the thesis's None column. The table is an ordinary TableSpec, so it renders, explains and says
what is missing exactly as the thesis's tables do.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt

from tscl.experiments.spec import PlannedJob, differing_keys, evaluation_tasks
from tscl.foundation.errors import UsageError
from tscl.reports.drawn import Drawn
from tscl.reports.figures import EXPERIMENT_FIGURES, FIGURE_REGISTRY
from tscl.reports.tables import TableSpec

# Parameters that never make a column: they label or place a job, they do not compare.
_NOT_COMPARED = {"seed", "scale", "algorithm_version", "backend", "teacher_version"}


def experiment_jobs(jobs: Sequence[PlannedJob], name: str) -> list[PlannedJob]:
    chosen = [j for j in jobs if name in j.experiments]
    if not chosen:
        names = sorted({e for j in jobs for e in j.experiments})
        raise UsageError(
            f"--experiment {name!r}: no such experiment; experiments: {', '.join(names)}"
        )
    return chosen


def varying(jobs: Sequence[PlannedJob]) -> list[str]:
    """The parameters whose values differ between `jobs` (seed and labels left out), in the
    order of the spec."""
    return [k for k in differing_keys([j.spec for j in jobs]) if k not in _NOT_COMPARED]


def _columns(jobs: Sequence[PlannedJob], keys: Sequence[str]) -> list[tuple[str, dict]]:
    combos: dict[tuple, dict] = {}
    for job in jobs:
        flat = job.spec.flat()
        combos.setdefault(tuple(repr(flat.get(k)) for k in keys), {k: flat.get(k) for k in keys})
    every = list(combos.values())
    columns = []
    for filters in every:
        if len(keys) == 1:
            header = str(next(iter(filters.values())))
        else:
            header = ", ".join(f"{k}={filters[k]}" for k in _telling_keys(filters, every, keys))
        columns.append((header or "all", filters))
    return columns


def _telling_keys(filters: dict, every: list[dict], keys: Sequence[str]) -> list[str]:
    """The keys a column's header names: the first varying key, then each later one only where
    it tells this column from the others that agree with it so far. The teacher zoo's uniform
    column is "teacher=uniform", not also the PPO teacher's learning rate, discount and
    network that vary only between the two PPO columns; headers stay unique (columns that agree
    on every key named are the same column)."""
    shown = list(keys[:1])
    for key in keys[1:]:
        peers = [f for f in every if all(repr(f[k]) == repr(filters[k]) for k in shown)]
        if len({repr(f[key]) for f in peers}) > 1:
            shown.append(key)
    return shown


def experiment_table(jobs: Sequence[PlannedJob], name: str) -> TableSpec:
    """The comparison table of experiment `name` (see the module's docstring)."""
    own = experiment_jobs(jobs, name)
    keys = varying(own)
    tasks = tuple(dict.fromkeys(t for j in own for t in evaluation_tasks(j.spec)))
    single_task = all(j.spec.teacher == "none" for j in own) and "task" in keys
    if single_task:
        keys = [k for k in keys if k != "task"]
    columns = tuple((header, {"experiment": name, **f}) for header, f in _columns(own, keys))
    return TableSpec(
        name=f"experiment-{name}",
        label=f"experiment {name}",
        title=f"Experiment {name}" + (f": varying {', '.join(keys)}" if keys else ""),
        columns=columns,
        rows=("total", "solved", *tasks),
        per_task_columns=frozenset(h for h, _ in columns) if single_task else frozenset(),
        tasks=tasks,
    )


def experiment_figure(
    figure: str, jobs: Sequence[PlannedJob], name: str, results: Path, scale: str
) -> tuple[plt.Figure, Drawn]:
    """The figure `figure` of experiment `name` (an entry of tscl/reports/figures.py's registry
    with an experiment builder: learning-curves, teacher-sampling)."""
    entry = FIGURE_REGISTRY.get(figure)
    if entry is None or entry.of_experiment is None:
        raise UsageError(
            f"--figure {figure!r} with --experiment: one of {', '.join(EXPERIMENT_FIGURES)}"
        )
    table = experiment_table(jobs, name)
    return entry.of_experiment(table, experiment_jobs(jobs, name), jobs, name, results, scale)
