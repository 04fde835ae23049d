"""Where a teacher's task distribution stayed on one task: the longest run of consecutive CMDP
steps whose distribution put more than COLLAPSE_PROBABILITY on the same task, from the steps
table. A PPO teacher that collapses (docs/teachers.md, "Why the PPO teacher collapses") shows
as a run of hundreds of steps; a greedy heuristic (LP, Window, Thompson) as shorter runs on its
current best task. Named in a job's done line (tscl/progress.py) and in `tscl report --explain`
when the run lasts COLLAPSE_STEPS steps or more."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tscl.spec import PlannedJob, teacher_tasks
from tscl.store import JobStore

COLLAPSE_PROBABILITY = 0.95
COLLAPSE_STEPS = 50


@dataclass(frozen=True)
class Collapse:
    task: str
    first_step: int
    steps: int  # consecutive CMDP steps above COLLAPSE_PROBABILITY on `task`

    def describe(self) -> str:
        return (
            f"its teacher put more than {COLLAPSE_PROBABILITY:.0%} on {self.task} for "
            f"{self.steps} consecutive CMDP steps from step {self.first_step}"
        )


def longest_run(
    steps: np.ndarray, probabilities: np.ndarray, tasks: tuple[str, ...]
) -> Collapse | None:
    """The longest run of consecutive steps (`steps` sorted) with more than
    COLLAPSE_PROBABILITY on one task; ties: the earliest. None when no step is above."""
    above = probabilities.max(axis=1) > COLLAPSE_PROBABILITY
    task = probabilities.argmax(axis=1)
    best: Collapse | None = None
    start = None
    for i in range(len(steps) + 1):
        same = (
            i < len(steps)
            and above[i]
            and start is not None
            and task[i] == task[start]
            and steps[i] == steps[i - 1] + 1
        )
        if same:
            continue
        if start is not None:
            run = Collapse(tasks[task[start]], int(steps[start]), i - start)
            if best is None or run.steps > best.steps:
                best = run
        start = i if i < len(steps) and above[i] else None
    return best


def job_collapse(results: Path | str, job: PlannedJob) -> Collapse | None:
    """The job's longest run on one task if it lasted COLLAPSE_STEPS steps or more; None for
    single-task jobs (`none`), whose distribution is one task by definition."""
    if job.spec.teacher == "none":
        return None
    rows = JobStore(results, job.job_id).rows("steps")
    if rows.num_rows == 0:
        return None
    order = np.argsort(rows.column("step").to_numpy())
    steps = rows.column("step").to_numpy()[order]
    probabilities = np.array(rows.column("action_probabilities").to_pylist(), dtype=float)[order]
    run = longest_run(steps, probabilities, teacher_tasks(job.spec))
    return run if run is not None and run.steps >= COLLAPSE_STEPS else None


def median_step(steps: list[int | None]) -> float | None:
    """The median of first-collapse steps, a run that never collapsed (None) counting as later
    than every step; None when the median itself is such a run."""
    ordered = sorted(steps, key=lambda s: (s is None, s))
    middle = ordered[(len(ordered) - 1) // 2 : len(ordered) // 2 + 1]
    if not middle or any(m is None for m in middle):
        return None
    return float(np.mean(middle))
