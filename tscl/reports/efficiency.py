"""Sample-efficiency metrics (thesis "Evaluation Metrics for Transfer Learning", "Sample
Efficiency"): a curriculum's learning curve on a task against the single-task ("none") run of
the same task and seed, weak transfer (the curriculum's steps on other tasks are not charged).

Per seed, with both curves as (student steps, mean evaluation return on the task):
- jumpstart: first evaluated return of the curriculum minus that of the task alone;
- asymptotic performance: last return minus last return;
- time to threshold: the student steps at which each curve first reaches `threshold`;
- area between the curves: the difference of the areas under the two curves (trapezoid rule),
  divided by the steps they cover: the mean return advantage over training ("area under the
  curve with transfer minus the area under the curve without").
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tscl.experiments.spec import PlannedJob
from tscl.planning.selection import matches
from tscl.reports.figures import curve_points, job_curves
from tscl.reports.tables import PPO

TASKS = ("Empty-16x16", "DoorKey-16x16", "FourRooms")  # the thesis's fig:sampleEfficiency
CURRICULUM = {**PPO, "observation": "ptr", "transfer": "policy"}


@dataclass(frozen=True)
class Efficiency:
    task: str
    seed: int
    jumpstart: float
    asymptotic: float
    area: float
    curriculum_threshold_steps: int | None
    alone_threshold_steps: int | None


def _time_to(xs: np.ndarray, ys: np.ndarray, threshold: float) -> int | None:
    reached = np.flatnonzero(ys >= threshold)
    return int(xs[reached[0]]) if len(reached) else None


def _area(xs: np.ndarray, ys: np.ndarray) -> float:
    return float(np.trapezoid(ys, xs) / (xs[-1] - xs[0])) if len(xs) > 1 else float(ys[0])


def sample_efficiency(
    jobs: Sequence[PlannedJob],
    results: Path | str,
    scale: str,
    threshold: float = 0.5,
    tasks: Sequence[str] = TASKS,
) -> tuple[list[Efficiency], list[str]]:
    """Metrics per (task, seed) with both runs done, and what is missing."""
    curricula = {j.spec.seed: j for j in jobs if matches(j, CURRICULUM)}
    alone = {
        (j.spec.task, j.spec.seed): j
        for j in jobs
        if matches(j, {"teacher": "none", "student.network": "mlp"})
    }
    data = job_curves(
        Path(results), scale, sorted({j.job_id for j in (*curricula.values(), *alone.values())})
    )
    found, missing = [], []
    for task in tasks:
        for seed, curriculum in sorted(curricula.items()):
            single = alone.get((task, seed))
            if single is None or curriculum.job_id not in data or single.job_id not in data:
                missing.append(f"{task} seed {seed}: " + ", ".join(
                    j.job_id for j in (curriculum, single) if j is not None and j.job_id not in data
                ) or "no single-task job declared")  # fmt: skip
                continue
            (cx, cy), (ax, ay) = (
                curve_points(data[curriculum.job_id], task),
                curve_points(data[single.job_id], task),
            )
            found.append(
                Efficiency(
                    task, seed, float(cy[0] - ay[0]), float(cy[-1] - ay[-1]), _area(cx, cy) - _area(ax, ay),
                    _time_to(cx, cy, threshold), _time_to(ax, ay, threshold),
                )
            )  # fmt: skip
    return found, missing


def markdown(
    rows: Sequence[Efficiency],
    missing: Sequence[str],
    scale: str,
    threshold: float,
    fmt: str = "md",
) -> str:
    """The sample-efficiency table (md, latex or csv: tscl.reports.render.plain_table)."""
    from tscl.reports.render import plain_table

    def steps(value: int | None) -> str:
        return "never" if value is None else f"{value:,}"

    header = ["task", "seed", "jumpstart", "asymptotic", "area between curves",
              f"steps to {threshold} (curriculum)", f"steps to {threshold} (alone)"]  # fmt: skip
    lines = [
        [r.task, r.seed, f"{r.jumpstart:+.3f}", f"{r.asymptotic:+.3f}", f"{r.area:+.3f}",
         steps(r.curriculum_threshold_steps), steps(r.alone_threshold_steps)]
        for r in rows
    ]  # fmt: skip
    title = f"Sample efficiency: PPO teacher (PTR) vs the task alone (fig:sampleEfficiency, scale {scale})"
    footer = ("Missing: " + "; ".join(missing)) if missing else ""
    return plain_table(title, "", header, lines, fmt, footer)
