"""Heuristic teachers (thesis "Baselines", after Matiisen et al., "Teacher-Student Curriculum
Learning", IEEE TNNLS 2019). Each sees the evaluation history: in the thesis's setting every
task is evaluated after every CMDP step, so every task has a fresh score each step (Matiisen et
al. observe only the task just trained). Where the thesis's wording and the paper differ, the
choice made is stated in the class and in docs/teachers.md.
"""

from __future__ import annotations

import numpy as np

from tscl.teachers.base import (
    Choice,
    History,
    StatelessTeacher,
    TeacherParameterError,
    checked_choice,
    checked_count,
    checked_fraction,
)
from tscl.teachers.observations import learning_progress

_NOTHING = np.zeros(0)


def _greedy(scores: np.ndarray, epsilon: float, rng: np.random.Generator) -> Choice:
    """argmax of `scores` with ties broken uniformly, mixed with epsilon-uniform exploration."""
    num_tasks = len(scores)
    best = np.flatnonzero(scores == scores.max())
    probabilities = np.full(num_tasks, epsilon / num_tasks)
    probabilities[best] += (1 - epsilon) / len(best)
    return Choice(int(rng.choice(num_tasks, p=probabilities)), probabilities, scores.astype(float))


class LearningProgressTeacher(StatelessTeacher):
    """`lp`: greedy on learning progress r_t - r_{t-1} (eq:lp), ties broken uniformly (thesis).

    The signed LP, as the thesis defines it; Matiisen et al. use |LP| (see `window`, `thompson`).
    Before two evaluations every LP is 0, so the first choices are uniform.
    """

    def __init__(self, tasks: tuple[str, ...], epsilon: float = 0.0):
        super().__init__(tasks)
        self.epsilon = checked_fraction("epsilon", epsilon)

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        scores = learning_progress(history.chosen, history.evaluated(), self.num_tasks)
        return _greedy(scores, self.epsilon, rng)


class WindowTeacher(StatelessTeacher):
    """`window`: per task, the slope of a least-squares line through its last `window`
    evaluation returns; the steepest wins (Matiisen et al.'s "Window" algorithm).

    "Steepest" is |slope|, as in Matiisen et al. (a task being forgotten is as worth training
    as one being learned); the thesis does not say. Ties (and fewer than two evaluations) are
    broken uniformly; `epsilon` adds Matiisen et al.'s epsilon-greedy exploration (thesis: 0).

    The slope is the closed form sum((x - mean x)(y - mean y)) / sum((x - mean x)^2), summed in
    a fixed order: exactly 0 for a task whose returns did not change, so a tie is a tie on
    every CPU (a general least-squares solver's 1e-17 would break it; docs/teachers.md,
    "Ties").
    """

    # the built-in teachers' versions work as a plugin's (tscl/teachers/registry.py): a change
    # of choices gets a new one, and with it new job ids for this teacher's jobs only. Version 2
    # came with algorithm version 3: the jobs of older algorithm versions ran version 1
    version = "2"
    version_since_algorithm = 3

    def __init__(self, tasks: tuple[str, ...], window: int = 10, epsilon: float = 0.0):
        super().__init__(tasks)
        self.window = checked_count("window", window)
        self.epsilon = checked_fraction("epsilon", epsilon)

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        recent = history.evaluated()[-self.window :]
        if len(recent) < 2:
            return _greedy(np.zeros(self.num_tasks), self.epsilon, rng)
        steps = np.arange(len(recent), dtype=float)
        centred = steps - steps.mean()
        # elementwise products summed down the steps, not a matrix product: BLAS's kernels
        # sum in an order of the CPU's (AVX2 or AVX-512), and a tie of two tasks' slopes
        # held on one CPU and broke by an ulp on another; this order is the same everywhere
        slopes = (centred[:, None] * (recent - recent.mean(axis=0))).sum(axis=0)
        slopes /= (centred * centred).sum()
        return _greedy(np.abs(slopes), self.epsilon, rng)


class ThompsonTeacher(StatelessTeacher):
    """`thompson`: Matiisen et al.'s "Sampling" algorithm (their Thompson-sampling analogue).

    Per task, a buffer of its last `buffer_size` learning-progress values; each step draws one
    value from every buffer and picks the task whose draw has the largest absolute value.
    The thesis's sentence ("sample the task with the highest average reward after the last CMDP
    step") would make it a greedy rule on returns; we follow the paper it cites. Before two
    evaluations every buffer is empty and the choice is uniform. `action_probabilities` are
    estimated from 1,000 draws of a generator derived from the step's own.
    """

    ESTIMATE_DRAWS = 1000

    def __init__(self, tasks: tuple[str, ...], buffer_size: int = 10):
        super().__init__(tasks)
        self.buffer_size = checked_count("buffer_size", buffer_size)

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        returns = history.evaluated()
        progress = np.diff(returns, axis=0)[-self.buffer_size :]  # (K, N)
        if len(progress) == 0:
            return _greedy(np.zeros(self.num_tasks), 0.0, rng)
        estimator = np.random.default_rng(rng.integers(2**63))
        draws = np.abs(
            progress[rng.integers(len(progress), size=self.num_tasks), np.arange(self.num_tasks)]
        )
        choice = _greedy(draws, 0.0, rng)
        samples = np.abs(
            progress[
                estimator.integers(len(progress), size=(self.ESTIMATE_DRAWS, self.num_tasks)),
                np.arange(self.num_tasks),
            ]
        )
        winners = samples == samples.max(axis=1, keepdims=True)
        probabilities = (winners / winners.sum(axis=1, keepdims=True)).mean(axis=0)
        return Choice(choice.task_index, probabilities, draws)


class SequenceTeacher:
    """`sequence`: a fixed list of tasks (the thesis's previous-work curricula, "Previous Work"),
    moving to the next one every `switch_every` CMDP steps (`switch_rule = "every"`) or once the
    latest evaluation return on the current task reaches `switch_threshold`
    (`switch_rule = "threshold"`); it stays on the last task."""

    def __init__(
        self,
        tasks: tuple[str, ...],
        sequence: tuple[str, ...] = (),
        switch_rule: str = "every",
        switch_every: int = 100,
        switch_threshold: float = 0.5,
    ):
        if not sequence:
            raise TeacherParameterError(
                "sequence", "teacher 'sequence' needs a non-empty list of tasks"
            )
        if unknown := [t for t in sequence if t not in tasks]:
            raise TeacherParameterError(
                "sequence",
                f"unknown task {unknown[0]!r}: not one of the teacher's tasks ({', '.join(tasks)})",
            )
        self.switch_rule = checked_choice("switch_rule", switch_rule, ("every", "threshold"))
        self.switch_every = checked_count("switch_every", switch_every)
        self.switch_threshold = float(switch_threshold)
        self.order = [tasks.index(t) for t in sequence]
        self.num_tasks = len(tasks)
        self.position = 0
        self.steps_on_task = 0

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        probabilities = np.zeros(self.num_tasks)
        task = self.order[self.position]
        probabilities[task] = 1.0
        return Choice(task, probabilities, _NOTHING)

    def update(self, history: History, reward: float) -> None:
        self.steps_on_task += 1
        if self.switch_rule == "every":
            switch = self.steps_on_task >= self.switch_every
        else:
            returns = history.evaluated()
            current = self.order[self.position]
            switch = (
                len(returns) > 0
                and history.last_evaluated_step() == len(history.chosen) - 1
                and returns[-1][current] >= self.switch_threshold
            )
        if switch and self.position < len(self.order) - 1:
            self.position += 1
            self.steps_on_task = 0

    def state_dict(self) -> dict:
        return {"position": self.position, "steps_on_task": self.steps_on_task}

    def load_state_dict(self, state: dict) -> None:
        self.position = state["position"]
        self.steps_on_task = state["steps_on_task"]
