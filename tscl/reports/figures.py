"""The thesis's figures from the store (matplotlib, PNG and PDF), as declared series.

A learning-curve figure declares panels; a panel declares series; a series is a set of spec
filters (the same rules as the tables) whose jobs' curves are drawn: x = student steps, y = the
total mean return over the 18 tasks after each evaluated CMDP step (or the return on one task).
Over seeds a series shows either the best seed (the one with the highest final value: the
thesis's fig:transferMethodLC) or the mean with a min-max band (fig:alphaLC).
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")  # files only, no display
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import MaxNLocator

from tscl.experiments.spec import PlannedJob, job_labels, labels_telling_apart, teacher_tasks
from tscl.job.rows import distribution_summary
from tscl.planning.selection import matches
from tscl.reports import queries
from tscl.reports.drawn import Drawn
from tscl.reports.style import (
    REFERENCE_ZORDER,
    legend_beside,
    series_colour,
    series_style,
    shared_legend,
)
from tscl.reports.tables import OBSERVATION_COLUMNS, TASKS, TRANSFER_BLOCKS, TableSpec, ppo_filters
from tscl.teachers.observations import OBSERVATIONS


@dataclass(frozen=True)
class Series:
    label: str
    filters: dict[str, Any]


@dataclass(frozen=True)
class Panel:
    title: str
    series: tuple[Series, ...]
    task: str | None = None  # None: total mean return over all tasks


@dataclass(frozen=True)
class CurveFigure:
    name: str
    label: str
    title: str
    panels: tuple[Panel, ...]
    seeds: str = "best"  # "best" or "mean"
    extra: dict[str, Any] = field(default_factory=dict)
    tasks: tuple[str, ...] = TASKS  # a point of the total curve needs all of them
    wrap: int = 0  # panels per row (0: all in one row)


CURVE_FIGURES: dict[str, CurveFigure] = {
    f.name: f
    for f in (
        CurveFigure(
            "transfer-learning-curves", "fig:transferMethodLC", "Learning curves per transfer method (best seed)",
            panels=tuple(
                Panel(block, tuple(Series(h, ppo_filters(o, **flt)) for h, o in (*OBSERVATION_COLUMNS, (OBSERVATIONS["pca"].label, "pca"))))
                for block, flt in TRANSFER_BLOCKS
            ),
        ),
        CurveFigure(
            "alpha-learning-curves", "fig:alphaLC", "EMA observation: alpha (mean over seeds, min-max band)",
            panels=(Panel("EMA", tuple(Series(str(a), ppo_filters("ema", transfer="policy", **{"teacher_params.alpha": a})) for a in (0.1, 0.3, 0.5, 0.7, 0.9))),),
            seeds="mean",
        ),
        CurveFigure(
            "target-reward-signal", "fig:rewardSignal", "Source vs target task reward (best seed)",
            panels=tuple(
                Panel(title, tuple(Series(h, {**ppo_filters(o, transfer="policy"), **flt}) for h, o in OBSERVATION_COLUMNS))
                for title, flt in (("Source reward", {"reward": "source"}), ("Target reward (KeyCorridor-S3R3)", {"reward": "target"}))
            ),
        ),
        CurveFigure(
            "sample-efficiency", "fig:sampleEfficiency", "Curriculum (PPO, PTR) vs the task alone",
            panels=tuple(
                Panel(task, (Series("curriculum (PPO, PTR)", ppo_filters("ptr", transfer="policy")),
                             Series("none (task alone)", {"teacher": "none", "task": task, "student.network": "mlp"})), task=task)
                for task in ("Empty-16x16", "DoorKey-16x16", "FourRooms")
            ),
        ),
    )
}  # fmt: skip


def job_curves(
    results: Path, scale: str, job_ids: Sequence[str]
) -> dict[str, dict[int, tuple[int, dict[str, float]]]]:
    """job -> step -> (total_student_steps, {task: mean_return})."""
    data: dict = defaultdict(dict)
    if not job_ids:
        return data
    for job_id, step, steps, task, value in queries.curves(results, scale, job_ids):
        data[job_id].setdefault(step, (steps, {}))[1][task] = value
    return data


def curve_points(
    points: dict[int, tuple[int, dict[str, float]]],
    task: str | None,
    tasks: Sequence[str] = (),
) -> tuple[np.ndarray, np.ndarray]:
    """(student steps, return) of each evaluated step: on `task`, or (None) the total over
    `tasks`, at the steps where all of them were evaluated."""
    if task is None and not tasks:
        raise ValueError("a total curve needs the tasks it sums")
    xs, ys = [], []
    for step in sorted(points):
        steps, returns = points[step]
        if task is None and set(returns) >= set(tasks):
            returns = {t: returns[t] for t in tasks}
            xs.append(steps), ys.append(sum(returns.values()))
        elif task is not None and task in returns:
            xs.append(steps), ys.append(returns[task])
    return np.array(xs), np.array(ys)


def curve_figure(
    figure: CurveFigure, jobs: Sequence[PlannedJob], results: Path, scale: str
) -> tuple[plt.Figure, Drawn]:
    selected = {
        p.title: {s.label: [j for j in jobs if matches(j, s.filters)] for s in p.series}
        for p in figure.panels
    }
    ids = sorted(
        {j.job_id for panel in selected.values() for group in panel.values() for j in group}
    )
    data = job_curves(results, scale, ids)
    per_row = figure.wrap or len(figure.panels)
    rows = -(-len(figure.panels) // per_row)
    wide = 5.5 if rows == 1 else 4.2
    fig, grid = plt.subplots(
        rows,
        per_row,
        figsize=(max(8.0, wide * per_row), 4.4 if rows == 1 else 3.2 * rows + 1.0),
        squeeze=False,
        sharey=figure.panels[0].task is None,
        layout="constrained",  # keeps the legends beside or under the panels, off the data
    )
    for spare in grid.flat[len(figure.panels) :]:
        spare.set_axis_off()
    axes = [list(grid.flat[: len(figure.panels)])]
    drawn: dict[str, list[str]] = {}
    missing: list[str] = []
    # the look follows the series' place among the figure's declared series, not what was
    # drawn, so a series looks the same in every panel even where another one is missing
    labels = list(dict.fromkeys(s.label for panel in figure.panels for s in panel.series))
    for position, (ax, panel) in enumerate(zip(axes[0], figure.panels, strict=True)):
        drawn[panel.title] = []
        for series in panel.series:
            style = series_style(labels.index(series.label), len(labels))
            curves = [
                curve_points(data[j.job_id], panel.task, figure.tasks)
                for j in selected[panel.title][series.label]
                if j.job_id in data
            ]
            curves = [c for c in curves if len(c[0])]
            if not curves:
                missing.append(f"{panel.title}: {series.label}")
                continue
            if figure.seeds == "best":
                xs, ys = max(curves, key=lambda c: c[1][-1])
                ax.plot(xs, ys, label=series.label, **style)
            else:
                length = min(len(c[0]) for c in curves)
                stacked = np.stack([c[1][:length] for c in curves])
                xs = curves[0][0][:length]
                ax.plot(xs, stacked.mean(axis=0), label=series.label, **style)
                ax.fill_between(xs, stacked.min(axis=0), stacked.max(axis=0), alpha=0.15,
                                color=style["color"], linewidth=0, zorder=REFERENCE_ZORDER)  # fmt: skip
            drawn[panel.title].append(series.label)
        ax.set_title(panel.title)
        ax.set_xlabel("student steps")
        if rows > 1:  # a grid of tasks: their titles name them, the first column the axis
            ax.set_ylabel("mean return" if position % per_row == 0 else "")
        else:
            ax.set_ylabel(
                "total mean return" if panel.task is None else f"mean return on {panel.task}"
            )
    if (
        len(figure.panels) > 1
        and len({tuple(s.label for s in p.series) for p in figure.panels}) == 1
    ):
        shared_legend(fig, list(axes[0]))  # the same series in every panel: one legend
    else:
        for ax in axes[0]:
            legend_beside(ax)
    fig.suptitle(f"{figure.title} ({figure.label}, scale {scale})")
    return fig, Drawn(drawn, missing)


def cnn_vs_mlp(jobs: Sequence[PlannedJob], results: Path, scale: str) -> tuple[plt.Figure, Drawn]:
    groups = {
        net: [j for j in jobs if matches(j, {"teacher": "none", "student.network": net})]
        for net in ("mlp", "cnn")
    }
    data = job_curves(results, scale, sorted(j.job_id for g in groups.values() for j in g))
    fig, ax = plt.subplots(figsize=(12, 4), layout="constrained")
    width, positions = 0.4, np.arange(len(TASKS))
    drawn, missing = {"final return": []}, []
    for k, (net, group) in enumerate(groups.items()):
        best = []
        for task in TASKS:
            finals = [
                curve_points(data[j.job_id], task)[1]
                for j in group
                if j.spec.task == task and j.job_id in data
            ]
            finals = [f[-1] for f in finals if len(f)]
            best.append(max(finals) if finals else np.nan)
            if not finals:
                missing.append(f"{net.upper()}: {task}")
        ax.bar(positions + (k - 0.5) * width, np.nan_to_num(best), width, label=net.upper(),
               color=series_colour(k))  # fmt: skip
        drawn["final return"].append(net.upper())
    ax.set_xticks(positions, TASKS, rotation=60, ha="right", fontsize="small")
    ax.set_ylabel("final mean return\n(best seed)")  # two short lines: a long one was clipped
    legend_beside(ax)
    ax.set_title(f"MLP vs CNN students (fig:cnnvsmlp, scale {scale})")
    return fig, Drawn(drawn, missing)


def teacher_sampling(
    jobs: Sequence[PlannedJob],
    results: Path,
    scale: str,
    candidates: Sequence[PlannedJob] | None = None,
    what: str = "PPO teacher (PTR observation, policy transfer)",
) -> tuple[plt.Figure, Drawn]:
    """The task distribution of the best of `candidates` (default: the PPO teachers with the PTR
    observation and policy transfer) over CMDP steps, and its teacher reward
    (fig:sampleProbability). Best: the highest last teacher reward."""
    if candidates is None:
        candidates = [j for j in jobs if matches(j, ppo_filters("ptr", transfer="policy"))]
    planned = {j.job_id: j for j in candidates}
    candidates = list(planned)
    rows = queries.sampling(results, scale, candidates) if candidates else []
    by_job: dict[str, list] = defaultdict(list)
    for job_id, step, probabilities, reward in rows:
        by_job[job_id].append((step, probabilities, reward))
    fig, (left, right) = plt.subplots(1, 2, figsize=(13, 4.6), layout="constrained")
    if not by_job:
        return fig, Drawn({"probabilities": []}, [what])
    best = max(
        by_job, key=lambda j: next((r for _, _, r in reversed(by_job[j]) if r is not None), -np.inf)
    )
    steps = np.array([s for s, _, _ in by_job[best]])
    probabilities = np.array([p for _, p, _ in by_job[best]]).T
    labels = teacher_tasks(planned[best].spec)
    # one colour per task: tab20's 20, then a line-free hatch for any past 20
    colours = [plt.cm.tab20(i % 20) for i in range(len(labels))]
    areas = left.stackplot(steps, probabilities, labels=labels, colors=colours)
    for i, area in enumerate(areas):
        area.set_hatch(("", "//", "..", "xx")[i // 20 % 4])
    left.set_xlabel("CMDP step")
    left.set_ylabel("sampling probability")
    legend_beside(left, fontsize="xx-small", ncols=2 if len(labels) > 9 else 1)
    rewards = [(s, r) for s, _, r in by_job[best] if r is not None]
    right.plot([s for s, _ in rewards], [r for _, r in rewards], label="teacher reward",
               **series_style(0, 2))  # fmt: skip
    right.set_xlabel("CMDP step")
    right.set_ylabel("teacher reward (total mean return)")
    for axis in (left, right):  # CMDP steps are whole numbers
        axis.xaxis.set_major_locator(MaxNLocator(integer=True))
    spec = planned[best].spec
    entropy = right.twinx()  # how spread the distribution is: log(tasks) uniform, 0 one task
    entropy.plot(steps, [distribution_summary(p)[0] for _, p, _ in by_job[best]],
                 label="entropy (right axis)", **series_style(1, 2))  # fmt: skip
    entropy.set_ylim(0, np.log(len(labels)) * 1.05)
    entropy.set_ylabel("entropy of the distribution (nats)")
    # one legend for both axes of the right panel, above it (the twin's axis is at its right)
    handles = [*right.get_legend_handles_labels()[0], *entropy.get_legend_handles_labels()[0]]
    right.legend(handles, [h.get_label() for h in handles], loc="lower center",
                 bbox_to_anchor=(0.5, 1.01), ncols=2, fontsize="small", borderaxespad=0.0)  # fmt: skip
    shown = f"{len(by_job)} jobs" if len(by_job) > 1 else "1 job"
    fig.suptitle(
        f"{what} ({shown}): task sampling and teacher reward of the best\n"
        f"teacher {spec.teacher}, observation {spec.observation}, transfer {spec.transfer}, "
        f"seed {spec.seed}, job {best}; fig:sampleProbability, scale {scale}"
    )
    return fig, Drawn({"probabilities": list(labels)}, [])


def draw_sampling_map(ax: plt.Axes, probabilities: np.ndarray, labels: Sequence[str]):
    """A teacher's task distribution over CMDP steps as an image (tasks x steps, black: all
    probability on that task); returns the image for a shared colour bar."""
    steps = probabilities.shape[1]
    image = ax.imshow(probabilities, aspect="auto", interpolation="nearest", cmap="Greys",
                      vmin=0, vmax=1, extent=(-0.5, steps - 0.5, len(labels) - 0.5, -0.5))  # fmt: skip
    ax.set_yticks(range(len(labels)), labels, fontsize="xx-small")
    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    return image


def sampling_maps(
    jobs: Sequence[PlannedJob], results: Path, scale: str, title: str, per_row: int = 3
) -> tuple[plt.Figure, Drawn]:
    """A panel per job of `jobs` with a teacher and stored steps: its task distribution over
    CMDP steps (draw_sampling_map), titled by what tells the job apart."""
    rows = queries.sampling(results, scale, [j.job_id for j in jobs]) if jobs else []
    by_job: dict[str, list] = defaultdict(list)
    for job_id, _, probabilities, _ in rows:
        by_job[job_id].append(probabilities)
    shown = [j for j in jobs if by_job.get(j.job_id)]
    if not shown:
        fig, _ = plt.subplots(figsize=(8, 3))
        return fig, Drawn({"sampling": []}, [title])
    keys = labels_telling_apart(shown)
    per_row = min(per_row, len(shown))
    count = -(-len(shown) // per_row)
    fig, grid = plt.subplots(count, per_row, figsize=(4.6 * per_row, 3.2 * count + 0.8),
                             squeeze=False, layout="constrained")  # fmt: skip
    image = None
    for ax, job in zip(grid.flat, shown, strict=False):
        probabilities = np.array(by_job[job.job_id]).T  # tasks x steps
        image = draw_sampling_map(ax, probabilities, teacher_tasks(job.spec))
        values = job_labels(job)
        what = ", ".join(f"{k}={values[k]}" for k in keys if k in values) or job.spec.teacher
        ax.set_title(f"{what}, seed {job.spec.seed}\njob {job.job_id}", fontsize="small")
        ax.set_xlabel("CMDP step", fontsize="small")
    for spare in grid.flat[len(shown) :]:
        spare.set_axis_off()
    fig.colorbar(image, ax=grid, label="sampling probability", fraction=0.02, pad=0.01)
    fig.suptitle(title)
    return fig, Drawn({"sampling": [j.job_id for j in shown]}, [])


# (jobs, results, scale, selected) -> (the figure, what it drew)
Draw = Callable[[Sequence[PlannedJob], Path, str, bool], tuple[plt.Figure, Drawn]]


@dataclass(frozen=True)
class FigureEntry:
    """A figure of `tscl report --figure`: its label in the thesis, its title, its builder of
    the thesis's figure (None: a figure of experiments only), and its builder of one
    experiment's (`--experiment NAME --figure ...`; None: the thesis's only)."""

    label: str
    title: str
    draw: Draw | None
    of_experiment: ExperimentDraw | None = None


# (the experiment's table, its jobs, every job, its name, the store, the scale) -> the figure
ExperimentDraw = Callable[
    [TableSpec, Sequence[PlannedJob], Sequence[PlannedJob], str, Path, str],
    tuple[plt.Figure, Drawn],
]


def _experiment_curves(table, own, jobs, name, results, scale):
    """Total mean return over student steps, mean over seeds with a min-max band, a line per
    column of the experiment's table (a panel per task for single-task jobs)."""
    if table.per_task_columns:  # single-task jobs: a panel per task
        panels = tuple(
            Panel(task, tuple(Series(h, {**f, "task": task}) for h, f in table.columns), task=task)
            for task in table.tasks
        )
    else:
        panels = (Panel("total mean return", tuple(Series(h, f) for h, f in table.columns)),)
    curves = CurveFigure(
        f"experiment-{name}", "mean over seeds, min-max band", f"{name}: learning curves",
        panels, seeds="mean", tasks=table.tasks,
    )  # fmt: skip
    return curve_figure(curves, jobs, results, scale)


def _experiment_sampling(table, own, jobs, name, results, scale):
    """The task distribution of the experiment's best job."""
    chosen = [j for j in own if j.spec.teacher != "none"]
    return teacher_sampling(jobs, results, scale, chosen, f"Experiment {name}")


def _curves(figure: CurveFigure) -> Draw:
    return lambda jobs, results, scale, selected: curve_figure(figure, jobs, results, scale)


def _teacher_sampling(jobs, results, scale, selected):
    if selected:  # the user's jobs (`--only`): the best of them, whatever their teacher
        chosen = [j for j in jobs if j.spec.teacher != "none"]
        return teacher_sampling(jobs, results, scale, chosen, "The selected jobs")
    return teacher_sampling(jobs, results, scale)


def _value_shaping(jobs, results, scale, selected):
    from tscl.reports.value_shaping import value_shaping  # loads models: imported when asked

    return value_shaping(jobs, results, scale)


# Every figure, in one place: adding one is one entry here (tscl/reports/catalog.py lists
# them for `tscl report --list`).
FIGURE_REGISTRY: dict[str, FigureEntry] = {
    **{name: FigureEntry(f.label, f.title, _curves(f)) for name, f in CURVE_FIGURES.items()},
    "cnn-vs-mlp": FigureEntry(
        "fig:cnnvsmlp", "Single-task students: MLP vs CNN (final return, best seed)",
        lambda jobs, results, scale, selected: cnn_vs_mlp(jobs, results, scale),
    ),
    "learning-curves": FigureEntry(
        "beyond the thesis", "An experiment's learning curves, a line per column of its table",
        None, _experiment_curves,
    ),
    "teacher-sampling": FigureEntry(
        "fig:sampleProbability", "Task sampling probabilities of one PPO teacher (PTR)",
        _teacher_sampling, _experiment_sampling,
    ),
    "value-shaping": FigureEntry(
        "fig:valuaFunctionViz", "Reward added by value-function shaping, per cell (reward vs both)",
        _value_shaping,
    ),
}  # fmt: skip
# the thesis's figures (`--figure NAME` without --experiment), and an experiment's
FIGURES = {n: (e.label, e.title) for n, e in FIGURE_REGISTRY.items() if e.draw is not None}
EXPERIMENT_FIGURES = tuple(n for n, e in FIGURE_REGISTRY.items() if e.of_experiment is not None)


def make_figure(
    name: str, jobs: Sequence[PlannedJob], results: Path | str, scale: str, selected: bool = False
) -> tuple[plt.Figure, Drawn]:
    """The figure `name` from the done jobs of `scale`; one with nothing to draw says so on it.
    `selected`: `jobs` are the user's choice (`--only`): teacher-sampling draws the best of
    them, whatever their teacher, instead of the best PPO teacher (PTR, policy transfer)."""
    entry = FIGURE_REGISTRY.get(name)
    if entry is None or entry.draw is None:
        raise ValueError(f"unknown figure {name!r}; figures: {', '.join(FIGURES)}")
    fig, drawn = entry.draw(jobs, Path(results), scale, selected)
    if drawn.empty:
        fig.suptitle(f"{entry.title} ({entry.label})")
        fig.text(0.5, 0.5, f"no data: no done job at scale {scale}", ha="center",
                 va="center", fontsize=14, color="0.4")  # fmt: skip
    return fig, drawn


def save(fig: plt.Figure, out: Path) -> list[Path]:
    """Write `out` as .png and .pdf (whatever suffix it has)."""
    out.parent.mkdir(parents=True, exist_ok=True)
    paths = [out.with_suffix(".png"), out.with_suffix(".pdf")]
    for path in paths:
        fig.savefig(path, dpi=150)
    plt.close(fig)
    return paths
