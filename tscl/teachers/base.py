"""The teacher protocol: choose a task from the history, learn from the step's results.

A teacher never logs or plots; the job loop (tscl/curriculum.py) records what it did. Its
state must be checkpointable: `state_dict` / `load_state_dict`.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from tscl.spec import JobSpec


@dataclass(frozen=True)
class Choice:
    task_index: int
    probabilities: np.ndarray  # (num_tasks,) the distribution the task was drawn from
    observation: np.ndarray  # (obs_dim,) what the teacher saw; empty for teachers that see nothing


@dataclass(frozen=True)
class History:
    """Everything a teacher may look at: per CMDP step so far, the chosen task and the per-task
    mean evaluation returns ((steps, num_tasks); NaN rows where a step was not evaluated)."""

    chosen: tuple[int, ...]
    returns: np.ndarray


class Teacher(Protocol):
    def choose(self, history: History, rng: np.random.Generator) -> Choice: ...

    def update(self, history: History, reward: float) -> None: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


class SingleTaskTeacher:
    """`none`: always the job's `task` (the thesis's "None" column: no curriculum)."""

    def __init__(self, spec: JobSpec, tasks: tuple[str, ...]):
        self.index = tasks.index(spec.task)
        self.num_tasks = len(tasks)

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        probabilities = np.zeros(self.num_tasks)
        probabilities[self.index] = 1.0
        return Choice(self.index, probabilities, np.zeros(0))

    def update(self, history: History, reward: float) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


class UniformTeacher(SingleTaskTeacher):
    """`uniform`: every task with equal probability (thesis "Baselines")."""

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        probabilities = np.full(self.num_tasks, 1.0 / self.num_tasks)
        return Choice(int(rng.integers(self.num_tasks)), probabilities, np.zeros(0))


TEACHERS: dict[str, Callable[[JobSpec, tuple[str, ...]], Teacher]] = {
    "none": SingleTaskTeacher,
    "uniform": UniformTeacher,
}


def make_teacher(spec: JobSpec, tasks: tuple[str, ...]) -> Teacher:
    return TEACHERS[spec.teacher](spec, tasks)
