"""Where a teacher's task distribution stayed on one task: the longest run of consecutive CMDP
steps whose distribution put more than COLLAPSE_PROBABILITY on the same task, from the steps
table. A PPO teacher that collapses (docs/teachers.md, "Why the PPO teacher collapses") shows
as a run of hundreds of steps; a greedy heuristic (LP, Window, Thompson) as shorter runs on its
current best task. Named in a job's done line (tscl/planning/display.py) and in `tscl report --explain`
when the run lasts COLLAPSE_STEPS steps or more.

The opposite failure too: a learned teacher (one whose steps rows report PPO updates) whose
distribution stayed uniform, every task within STALL_SPREAD of the others, for STALL_STEPS
steps or more while it went on updating. Its task scores no longer differ: with the per-task
network that happens when the torso's ReLUs have all switched off, and then no update can
bring them back (docs/teachers.md, "A learned teacher that stopped learning")."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tscl.experiments.spec import PlannedJob, teacher_tasks
from tscl.job.store import JobStore

COLLAPSE_PROBABILITY = 0.95
COLLAPSE_STEPS = 50
STALL_SPREAD = 1e-4  # the largest minus the smallest probability
STALL_STEPS = 100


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


@dataclass(frozen=True)
class Stall:
    first_step: int
    steps: int  # consecutive CMDP steps with every task within STALL_SPREAD of the others

    def describe(self) -> str:
        return (
            f"its learned teacher stayed uniform (every task within {STALL_SPREAD:g} of the "
            f"others) for {self.steps} consecutive CMDP steps from step {self.first_step}: it "
            f"stopped learning"
        )


def _longest(steps: np.ndarray, marked: np.ndarray, key: np.ndarray) -> tuple[int, int] | None:
    """(index of its first step, length) of the longest run of consecutive steps (`steps`
    sorted) that are all `marked` with the same `key`; ties: the earliest. None when no step
    is marked."""
    best: tuple[int, int] | None = None
    start = None
    for i in range(len(steps) + 1):
        same = (
            i < len(steps)
            and marked[i]
            and start is not None
            and key[i] == key[start]
            and steps[i] == steps[i - 1] + 1
        )
        if same:
            continue
        if start is not None and (best is None or i - start > best[1]):
            best = (start, i - start)
        start = i if i < len(steps) and marked[i] else None
    return best


def longest_run(
    steps: np.ndarray, probabilities: np.ndarray, tasks: tuple[str, ...]
) -> Collapse | None:
    """The longest run of consecutive steps (`steps` sorted) with more than
    COLLAPSE_PROBABILITY on one task; ties: the earliest. None when no step is above."""
    task = probabilities.argmax(axis=1)
    found = _longest(steps, probabilities.max(axis=1) > COLLAPSE_PROBABILITY, task)
    if found is None:
        return None
    start, length = found
    return Collapse(tasks[task[start]], int(steps[start]), length)


def longest_stall(steps: np.ndarray, probabilities: np.ndarray) -> Stall | None:
    """The longest run of consecutive steps (`steps` sorted) whose distribution is uniform
    within STALL_SPREAD; ties: the earliest. None when no step is."""
    flat = probabilities.max(axis=1) - probabilities.min(axis=1) < STALL_SPREAD
    found = _longest(steps, flat, np.zeros(len(steps)))
    return None if found is None else Stall(int(steps[found[0]]), found[1])


def _distributions(results: Path | str, job: PlannedJob):
    """(steps, probabilities, whether the teacher reported PPO updates) of a curriculum job's
    steps rows in step order; None for single-task jobs (`none`, one task by definition) and
    jobs without rows."""
    if job.spec.teacher == "none":
        return None
    rows = JobStore(results, job.job_id).rows("steps")
    if rows.num_rows == 0:
        return None
    order = np.argsort(rows.column("step").to_numpy())
    steps = rows.column("step").to_numpy()[order]
    probabilities = np.array(rows.column("action_probabilities").to_pylist(), dtype=float)[order]
    learns = rows.column("teacher_approx_kl").null_count < rows.num_rows
    return steps, probabilities, learns


def _collapse_in(found, job: PlannedJob) -> Collapse | None:
    run = longest_run(found[0], found[1], teacher_tasks(job.spec))
    return run if run is not None and run.steps >= COLLAPSE_STEPS else None


def _stall_in(found) -> Stall | None:
    if not found[2]:  # a teacher that does not learn (uniform sampling) is uniform by design
        return None
    run = longest_stall(found[0], found[1])
    return run if run is not None and run.steps >= STALL_STEPS else None


def job_collapse(results: Path | str, job: PlannedJob) -> Collapse | None:
    """The job's longest run on one task if it lasted COLLAPSE_STEPS steps or more."""
    found = _distributions(results, job)
    return None if found is None else _collapse_in(found, job)


def job_stall(results: Path | str, job: PlannedJob) -> Stall | None:
    """The job's longest uniform run if its teacher learns (PPO updates) and the run lasted
    STALL_STEPS steps or more."""
    found = _distributions(results, job)
    return None if found is None else _stall_in(found)


def teacher_notes(results: Path | str, job: PlannedJob) -> list[str]:
    """What a done job's teacher did that a researcher should know: a collapse, a stall (the
    steps rows read once for both)."""
    found = _distributions(results, job)
    if found is None:
        return []
    return [note.describe() for note in (_collapse_in(found, job), _stall_in(found)) if note]


def median_step(steps: list[int | None]) -> float | None:
    """The median of first-collapse steps, a run that never collapsed (None) counting as later
    than every step; None when the median itself is such a run."""
    ordered = sorted(steps, key=lambda s: (s is None, s))
    middle = ordered[(len(ordered) - 1) // 2 : len(ordered) // 2 + 1]
    if not middle or any(m is None for m in middle):
        return None
    return float(np.mean(middle))
