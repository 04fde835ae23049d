"""Reports over a table's runs x tasks (tscl/reports/statistics.py): the probability that one column
improves on another (`tscl report --table NAME --compare-columns A,B`) and performance profiles
(`tscl report --table NAME --profile --out FILE`), Agarwal et al. 2021's tools for telling
teachers apart.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import textwrap
from collections.abc import Sequence
from itertools import combinations
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from tscl.experiments.spec import PlannedJob
from tscl.foundation.errors import UsageError
from tscl.reports.build import column_run_scores
from tscl.reports.statistics import (
    REPS,
    performance_profile,
    probability_interval,
    probability_of_improvement,
    resamples_both,
)
from tscl.reports.style import REFERENCE_ZORDER, legend_beside, series_style, shared_legend
from tscl.reports.tables import TableSpec

THRESHOLDS = np.linspace(0.0, 1.0, 101)


def split_columns(spec: TableSpec, text: str) -> list[str]:
    """`--compare-columns`'s comma-separated column names, read against the table's own names
    without regard to case (an experiment's columns contain commas: "teacher=lp,
    transfer=policy"); each unknown name is named in the error, beside the valid ones."""
    known = {c.casefold(): c for c, _ in spec.columns}
    names, unknown, current = [], [], ""
    for part in text.split(","):
        current = f"{current},{part}" if current else part
        key = current.strip().casefold()
        if key in known:
            names.append(known[key])
            current = ""
        elif not any(k.startswith(key + ",") for k in known):  # no name goes on from here
            unknown.append(current.strip())
            current = ""
    if current.strip():
        unknown.append(current.strip())
    if unknown or len(names) < 2:
        what = f"unknown: {', '.join(repr(u) for u in unknown)}; " if unknown else ""
        raise UsageError(
            f"--compare-columns needs two or more of {spec.name}'s columns, comma-separated; "
            f"{what}its columns: {'; '.join(known.values())}"
        )
    return names


def _interval(found) -> tuple[float | str, float | str]:
    return ("", "") if math.isnan(found.low) else (found.low, found.high)


def improvement_table(
    spec: TableSpec,
    jobs: Sequence[PlannedJob],
    results: Path | str,
    scale: str,
    columns: str,
    fmt: str = "md",
) -> str:
    """P(X > Y) with its 95% stratified-bootstrap interval for every pair of `columns` (in
    the order given), per block; a pair without a task both have runs for says so."""
    names = split_columns(spec, columns)
    scores = column_run_scores(spec, jobs, results, scale)
    rows = []
    for block, _ in spec.blocks:
        for x, y in combinations(names, 2):
            sx = {t: v for t, v in scores[(block, x)].items() if v}
            sy = {t: v for t, v in scores[(block, y)].items() if v}
            shared = [t for t in sx if t in sy]
            runs_x = sum(len(sx[t]) for t in shared)
            runs_y = sum(len(sy[t]) for t in shared)
            if not shared:
                rows.append((block, x, y, None, len(shared), runs_x, runs_y))
                continue
            found = probability_of_improvement(sx, sy)
            if not resamples_both(sx, sy):
                # the bootstrap resamples runs within each task: a column with one run on a
                # task adds nothing to resample, and the interval would claim too much
                found = dataclasses.replace(found, low=float("nan"), high=float("nan"))
            rows.append((block, x, y, found, len(shared), runs_x, runs_y))
    if fmt == "csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(["table", "scale", "block", "x", "y", "p_x_better", "ci_low", "ci_high",
                         "tasks", "run_task_pairs_x", "run_task_pairs_y"])  # fmt: skip
        for block, x, y, found, tasks, rx, ry in rows:
            values = ("", "", "") if found is None else (found.value, *_interval(found))
            writer.writerow([spec.name, scale, block, x, y, *values, tasks, rx, ry])
        return buffer.getvalue()
    from tscl.reports.render import plain_table

    blocks = spec.blocks[0][0] != ""
    intro = (
        f"P(X > Y): the chance that a run of X scores higher than a run of Y on a task drawn "
        f"uniformly (ties count half), with a 95% stratified-bootstrap interval ({REPS} "
        "resamples). An interval above 0.5 says X is better; one containing 0.5 says the runs "
        "cannot tell them apart."
    )
    header = [*(["block"] if blocks else []), "X", "Y", "P(X > Y)", "95% CI", "tasks",
              "runs x tasks X", "runs x tasks Y"]  # fmt: skip
    lines = []
    for block, x, y, found, tasks, rx, ry in rows:
        if found is None:
            shown = ("no shared task", "")
        elif math.isnan(found.low):
            shown = (f"{found.value:.2f}", "none: 1 run per task")
        else:
            shown = (f"{found.value:.2f}", probability_interval(found))
        lines.append([*([block] if blocks else []), x, y, *shown, tasks, rx, ry])
    title = f"Probability of improvement: {spec.title} ({spec.label}, scale {scale})"
    return plain_table(title, intro, header, lines, fmt)


def profile_figure(
    spec: TableSpec, jobs: Sequence[PlannedJob], results: Path | str, scale: str
) -> tuple[plt.Figure, list[str]]:
    """Performance profiles: per block, a line per column with runs for every task, the fraction
    of runs x tasks whose score exceeds each threshold in [0, 1], with its 95% band. Returns the
    figure and the columns left out (a task without runs)."""
    scores = column_run_scores(spec, jobs, results, scale)
    blocks = [b for b, _ in spec.blocks]
    width = max(7.0, 5.5 * len(blocks))
    # constrained layout keeps the (wrapped) title inside the figure
    fig, axes = plt.subplots(
        1, len(blocks), figsize=(width, 4.5), squeeze=False, layout="constrained"
    )
    left_out = []
    for ax, block in zip(axes[0], blocks, strict=True):
        for index, (column, _) in enumerate(spec.columns):
            column_scores = scores[(block, column)]
            if not column_scores or any(not v for v in column_scores.values()):
                left_out.append(f"{block + ' / ' if block else ''}{column}")
                continue
            value, low, high = performance_profile(column_scores, THRESHOLDS)
            style = series_style(index, len(spec.columns))  # by column: alike in every block
            ax.plot(THRESHOLDS, value, label=column, **style)
            ax.fill_between(THRESHOLDS, low, high, color=style["color"], alpha=0.12,
                            linewidth=0, zorder=REFERENCE_ZORDER)  # fmt: skip
        ax.set_xlabel("score threshold (mean evaluation return)")
        ax.set_ylabel("fraction of runs x tasks above")
        if block:
            ax.set_title(block)
        ax.set_ylim(0, 1)
    if len(blocks) > 1:
        shared_legend(fig, list(axes[0]))
    else:
        legend_beside(axes[0][0])
    fig.suptitle(profile_title(spec, scale, int(width * 11)))
    return fig, left_out


def profile_title(spec: TableSpec, scale: str, width: int) -> str:
    """The profile figure's title, wrapped to `width` characters: the table's title, with the
    thesis's label where it has one (an experiment's table is named by its title alone)."""
    label = f"{spec.label}, " if spec.label.startswith("tab:") else ""
    return textwrap.fill(f"Performance profiles: {spec.title} ({label}scale {scale})", width)
