"""The teacher protocol: choose a task from the history, learn from the step's results.

A teacher never logs or plots; the job loop (tscl/job/loop.py) records what it did. Its
state must be checkpointable: `state_dict` / `load_state_dict`. A teacher is constructed as
`Class(tasks, **parameters)` (tscl/teachers/registry.py): `tasks` is the tuple of task names it
chooses among (its action i is the i-th), each parameter a key of the job's spec by that name.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np


@dataclass(frozen=True)
class Choice:
    task_index: int
    probabilities: np.ndarray  # (num_tasks,) the distribution the task was drawn from
    observation: np.ndarray  # (obs_dim,) what the teacher saw; empty for teachers that see nothing


@dataclass(frozen=True)
class Training:
    """What the student's training in the latest CMDP step measured, over all of its rollout
    steps: the GAE advantages' mean of max(A, 0) (Robust PLR's "positive value loss") and of
    |A| (PLR's "L1 value loss"). Given to `update` only: it describes the step just run."""

    task_index: int
    env_steps: int
    mean_positive_advantage: float
    mean_absolute_advantage: float


@dataclass(frozen=True)
class History:
    """Everything a teacher may look at.

    chosen: the task index chosen at each CMDP step so far. returns: (steps, num_tasks) mean
    evaluation returns after each step, a row of NaN where a step was not evaluated
    (eval_every > 1). success_rates: the same shape, the fraction of evaluation episodes with a
    positive return (None where the caller has none). student_weights: the student's flattened
    weights now (for the PCA observation), computed only when called. training: in `update`,
    what the step's training measured (None in `choose`).
    """

    chosen: tuple[int, ...]
    returns: np.ndarray
    student_weights: Callable[[], np.ndarray] | None = None
    success_rates: np.ndarray | None = None
    training: Training | None = None

    def evaluated(self) -> np.ndarray:
        """(E, num_tasks): the rows of the evaluated steps, oldest first.

        Every teacher that reads returns reads them here, and each of them (lp, window,
        thompson, sequence's threshold, the history observations) needs every task's return at
        every evaluated step: a step that evaluated only some of the teacher's tasks (possible
        through `curriculum.step(..., eval_tasks=...)`, never in a job, whose evaluation tasks
        include the teacher's) is refused with a ValueError instead of spreading NaN."""
        if len(self.returns) == 0:
            return self.returns
        rows = ~np.isnan(self.returns).all(axis=1)
        evaluated = self.returns[rows]
        partial = np.isnan(evaluated).any(axis=1)
        if partial.any():
            step = int(np.flatnonzero(rows)[partial][0])
            missing = np.flatnonzero(np.isnan(evaluated[partial][0])).tolist()
            raise ValueError(
                f"CMDP step {step} evaluated only some of the teacher's tasks (no return for "
                f"task indices {missing}); this teacher reads every task's return after each "
                "evaluated step: evaluate all of the teacher's tasks (the default), or use a "
                "teacher that reads no returns ('none', 'uniform')"
            )
        return evaluated

    def evaluated_success_rates(self) -> np.ndarray:
        """(E, num_tasks): `success_rates` at the evaluated steps (those of `evaluated`)."""
        if self.success_rates is None:
            raise ValueError("this history has no success rates (History.success_rates)")
        self.evaluated()  # the same refusal of partly evaluated steps
        if len(self.returns) == 0:
            return self.success_rates
        return self.success_rates[~np.isnan(self.returns).all(axis=1)]

    def last_evaluated_step(self) -> int:
        """The index of the last evaluated step, -1 if none."""
        evaluated = np.flatnonzero(~np.isnan(self.returns).all(axis=1)) if len(self.returns) else []
        return int(evaluated[-1]) if len(evaluated) else -1


class TeacherParameterError(ValueError):
    """A teacher's constructor parameter out of its range. `key` names it, so that an experiment
    file's error points at `teacher_params.KEY` (tscl/experiments/parser.py)."""

    def __init__(self, key: str, message: str):
        super().__init__(message)
        self.key = key


def checked_fraction(key: str, value: float, *, zero_allowed: bool = True) -> float:
    """`value` as a float if it lies in [0, 1] ((0, 1] without `zero_allowed`), else a
    TeacherParameterError naming `key`: the range check of a mixing share or a rate."""
    if not ((value >= 0 if zero_allowed else value > 0) and value <= 1):
        bound = "[0, 1]" if zero_allowed else "(0, 1]"
        raise TeacherParameterError(key, f"expected a number in {bound}, found {value}")
    return float(value)


def checked_positive(key: str, value: float) -> float:
    """`value` as a float if it is > 0, else a TeacherParameterError naming `key`."""
    if not value > 0:
        raise TeacherParameterError(key, f"expected a positive number, found {value}")
    return float(value)


def checked_count(key: str, value: int) -> int:
    """`value` if it is a positive integer, else a TeacherParameterError naming `key`."""
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise TeacherParameterError(key, f"expected a positive integer, found {value}")
    return value


def checked_choice(key: str, value: str, allowed: tuple[str, ...]) -> str:
    """`value` if it is one of `allowed`, else a TeacherParameterError naming `key`."""
    if value not in allowed:
        raise TeacherParameterError(key, f"unknown value {value!r}; allowed: {', '.join(allowed)}")
    return value


class JobParameters(Protocol):
    """What a teacher is built from: a job's spec (tscl.experiments.spec.JobSpec, a layer above
    the teachers), by the fields the teachers read; the registry passes the ones a teacher's
    constructor names (registry.JOB_PARAMETERS)."""

    teacher: str
    teacher_params: tuple[tuple[str, Any], ...]
    task: str
    observation: str
    seed: int
    teacher_steps: int
    teacher_ppo: Any  # tscl.rl.config.TeacherPPOConfig
    student: Any  # tscl.rl.config.StudentConfig

    def teacher_parameter(self, name: str) -> Any: ...

    def resolved(self) -> Any: ...  # the suite and tasks (tscl.experiments.spec.ResolvedJob)


class Teacher(Protocol):
    def choose(self, history: History, rng: np.random.Generator) -> Choice: ...

    def update(self, history: History, reward: float) -> None: ...

    def state_dict(self) -> dict: ...

    def load_state_dict(self, state: dict) -> None: ...


def teacher_diagnostics(teacher: Teacher) -> dict[str, float]:
    """What a teacher reports of the step just done through its optional `diagnostics()`
    method, after `update`: the PPO teacher's `value`, `approx_kl` and `clip_fraction` (NaN
    where it has none), stored in the steps table. {} for a teacher without the method."""
    report = getattr(teacher, "diagnostics", None)
    return {key: float(value) for key, value in report().items()} if callable(report) else {}


class StatelessTeacher:
    """Base of the teachers whose choice is a function of the history alone: nothing to learn,
    nothing to checkpoint."""

    def __init__(self, tasks: tuple[str, ...]):
        self.num_tasks = len(tasks)

    def update(self, history: History, reward: float) -> None:
        pass

    def state_dict(self) -> dict:
        return {}

    def load_state_dict(self, state: dict) -> None:
        pass


class SingleTaskTeacher(StatelessTeacher):
    """`none`: always the job's `task` (the thesis's "None" column: no curriculum)."""

    def __init__(self, tasks: tuple[str, ...], task: str):
        super().__init__(tasks)
        self.index = tasks.index(task)

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        probabilities = np.zeros(self.num_tasks)
        probabilities[self.index] = 1.0
        return Choice(self.index, probabilities, np.zeros(0))


class UniformTeacher(StatelessTeacher):
    """`uniform`: every task with equal probability (thesis "Baselines")."""

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        probabilities = np.full(self.num_tasks, 1.0 / self.num_tasks)
        return Choice(int(rng.integers(self.num_tasks)), probabilities, np.zeros(0))
