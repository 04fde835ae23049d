"""A simulated student: the thesis's CMDP with a closed-form learner in place of PPO, so that a
teacher can be studied in seconds instead of hours (docs/teachers.md, "The simulated
student"). It is not the thesis's student, and no result of it stands for one on MiniGrid; it
keeps what makes a curriculum matter: tasks that differ in how fast they are learnt, transfer
within a family of tasks, prerequisites, forgetting and evaluation noise.

The student has a skill s_i in [0, 1] per task, all 0 at the start. One CMDP step:

1. every skill decays: s_j <- (1 - forgetting) s_j;
2. training on task a moves every task j of a's family towards 1:
   s_j <- s_j + rate_j * readiness_j * share(a, j) * (1 - s_j), with share(a, a) = 1,
   share(a, j) = `transfer` for the other tasks of a's family and 0 outside it;
   readiness_j = min(1, s_p / `prerequisite`) where p is the next easier task of j's family
   (1 for the easiest task of a family);
3. the evaluation of every task returns ceiling * s_i + noise, the noise normal with standard
   deviation `noise` (about 100 evaluation episodes of a return with standard deviation 0.3),
   clipped to [0, ceiling]; its success rate is s_i likewise.

`TASKS` lists the 18 tasks of the thesis's suite (tab:miniGridEnvironments) by family, easiest
first, with their learning rates, which fall from 0.02 (Empty-5x5: half its skill after about
35 steps of training) to 0.0002 (KeyCorridor-S6R3), and a prerequisite of 0.8: a task learns
at its full rate only once the next easier task of its family is 80% learnt. With these, 1,000
steps (the thesis's budget) are too few to learn everything, so which tasks a teacher trains
matters: uniform sampling ends at about 3.3, a greedy oracle that sees the skills at 4.65. The teacher's reward is the thesis's source
reward, the sum of the evaluation returns, unless the spec asks for another (`simulate_spec`);
the best possible total is 18 x ceiling.

`NoiseStudent` is the other synthetic CMDP: a student that learns nothing, whose evaluation
returns are uniform in [0, 0.3] at every step, so that any preference a teacher develops comes
from its own update, not from a signal.

`simulate` runs any tscl teacher (built-in or plugin, through tscl.teachers.make_teacher) on
either, with the same History and generators as a job's CMDP step (tscl/job/loop.py).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from tscl.experiments.spec import JobSpec
from tscl.foundation.seeding import numpy_generator
from tscl.teachers import make_teacher
from tscl.teachers.base import History, Teacher, Training

# (family, task, learning rate), each family easiest first
TASKS: tuple[tuple[str, str, float], ...] = (
    ("Empty", "Empty-5x5", 0.02),
    ("Empty", "Empty-6x6", 0.016),
    ("Empty", "Empty-8x8", 0.01),
    ("Empty", "Empty-16x16", 0.004),
    ("FourRooms", "FourRooms", 0.002),
    ("DoorKey", "DoorKey-5x5", 0.01),
    ("DoorKey", "DoorKey-6x6", 0.006),
    ("DoorKey", "DoorKey-8x8", 0.003),
    ("DoorKey", "DoorKey-16x16", 0.001),
    ("MultiRoom", "MultiRoom-N2-S4", 0.006),
    ("MultiRoom", "MultiRoom-N4-S5", 0.002),
    ("MultiRoom", "MultiRoom-N6-S10", 0.0006),
    ("KeyCorridor", "KeyCorridor-S3R1", 0.006),
    ("KeyCorridor", "KeyCorridor-S3R2", 0.003),
    ("KeyCorridor", "KeyCorridor-S3R3", 0.0016),
    ("KeyCorridor", "KeyCorridor-S4R3", 0.0008),
    ("KeyCorridor", "KeyCorridor-S5R3", 0.0004),
    ("KeyCorridor", "KeyCorridor-S6R3", 0.0002),
)


@dataclass(frozen=True)
class SimulatedStudent:
    """The dynamics above; defaults are the documented simulated student."""

    tasks: tuple[tuple[str, str, float], ...] = TASKS
    transfer: float = 0.3
    prerequisite: float = 0.8
    forgetting: float = 0.0005
    noise: float = 0.03
    ceiling: float = 0.95

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for _, name, _ in self.tasks)

    @property
    def rates(self) -> np.ndarray:
        return np.array([rate for _, _, rate in self.tasks])

    def _previous(self) -> np.ndarray:
        """Per task, the index of the next easier task of its family (-1: the easiest)."""
        previous, last = [], {}
        for i, (family, _, _) in enumerate(self.tasks):
            previous.append(last.get(family, -1))
            last[family] = i
        return np.array(previous)

    def _shares(self) -> np.ndarray:
        """(N, N): the share of training on task a (row) that reaches task j (column)."""
        families = np.array([family for family, _, _ in self.tasks])
        same = families[:, None] == families[None, :]
        return np.where(np.eye(len(families), dtype=bool), 1.0, same * self.transfer)

    def initial(self) -> np.ndarray:
        return np.zeros(len(self.tasks))

    def expected_total(self, skills: np.ndarray) -> float:
        """The total mean return an evaluation without noise would give."""
        return float(self.ceiling * skills.sum())

    def readiness(self, skills: np.ndarray) -> np.ndarray:
        previous = self._previous()
        ready = np.minimum(1.0, skills[np.maximum(previous, 0)] / self.prerequisite)
        return np.where(previous < 0, 1.0, ready)

    def gains(self, skills: np.ndarray, task: int) -> np.ndarray:
        """The skill each task gains from one step of training on `task` (after forgetting)."""
        return self.rates * self.readiness(skills) * self._shares()[task] * (1 - skills)

    def train(self, skills: np.ndarray, task: int) -> np.ndarray:
        decayed = skills * (1 - self.forgetting)
        return decayed + self.gains(decayed, task)

    def evaluate(
        self, skills: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        """(mean returns, success rates) of an evaluation, noisy."""
        noise = rng.normal(0.0, self.noise, (2, len(skills)))
        returns = np.clip(self.ceiling * skills + noise[0], 0.0, self.ceiling)
        return returns, np.clip(skills + noise[1], 0.0, 1.0)


@dataclass(frozen=True)
class NoiseStudent:
    """A student that learns nothing: every task's return uniform in [0, `high`] at every
    evaluation (success rate 1 where the return is positive)."""

    tasks: tuple[tuple[str, str, float], ...] = TASKS
    high: float = 0.3

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(name for _, name, _ in self.tasks)

    def initial(self) -> np.ndarray:
        return np.zeros(len(self.tasks))

    def expected_total(self, skills: np.ndarray) -> float:
        return self.high / 2 * len(skills)

    def gains(self, skills: np.ndarray, task: int) -> np.ndarray:
        return np.zeros_like(skills)

    def train(self, skills: np.ndarray, task: int) -> np.ndarray:
        return skills

    def evaluate(
        self, skills: np.ndarray, rng: np.random.Generator
    ) -> tuple[np.ndarray, np.ndarray]:
        returns = rng.uniform(0.0, self.high, len(skills))
        return returns, (returns > 0).astype(float)


Student = SimulatedStudent | NoiseStudent


@dataclass
class Simulation:
    """What a teacher did on a simulated student, per CMDP step."""

    chosen: list[int] = field(default_factory=list)
    probabilities: list[np.ndarray] = field(default_factory=list)
    totals: list[float] = field(default_factory=list)  # the summed returns (the source reward)
    expected: list[float] = field(default_factory=list)  # the same without evaluation noise
    skills: list[np.ndarray] = field(default_factory=list)  # the true skills after the step

    @property
    def final_total(self) -> float:
        """The score of a simulation: the total mean return after the last step, without the
        evaluation's noise (ceiling x the summed skills)."""
        return self.expected[-1] if self.expected else 0.0

    def first_collapse(self, threshold: float = 0.95) -> int | None:
        """The first step whose distribution put more than `threshold` on one task."""
        for step, p in enumerate(self.probabilities):
            if p.max() > threshold:
                return step
        return None


def simulate(
    teacher: Teacher,
    student: Student,
    steps: int,
    seed: int,
    stop: Callable[[Simulation], bool] | None = None,
    spec: JobSpec | None = None,
) -> Simulation:
    """`steps` CMDP steps of `teacher` on `student`, the teacher's generators, History and
    reward as in a job (tscl.job.loop.step; the reward is `spec`'s, by default the thesis's
    source reward); the evaluation noise from its own stream (seed, "sim-eval", step), so that
    two teachers that choose alike see the same evaluations. As in a job, a step that
    `spec.eval_every` leaves unevaluated gives the teacher a NaN row and a NaN reward (the
    simulation's totals still record the student's returns). `stop(simulation)` after a step
    ends the run early (e.g. at the first collapse)."""
    from tscl.job.loop import is_evaluated, teacher_reward  # the job's rules, one definition
    from tscl.rl.evaluate import TaskEval

    spec = spec or JobSpec()
    skills = student.initial()
    result = Simulation()
    # every step's evaluation row, NaN where a step was not evaluated (what a job's History
    # holds); a History sees the rows so far as a view, not a copy of all of them at each step
    # (which made a 1,000-step run quadratic)
    returns_rows = np.full((steps, len(skills)), np.nan)
    success_rows = np.full((steps, len(skills)), np.nan)
    for t in range(steps):
        history = History(
            tuple(result.chosen), _seen(returns_rows, t), None, _seen(success_rows, t)
        )
        choice = teacher.choose(history, numpy_generator(seed, "teacher", t))
        progress = student.gains(skills, choice.task_index)[choice.task_index]
        skills = student.train(skills, choice.task_index)
        returns, successes = student.evaluate(skills, numpy_generator(seed, "sim-eval", t))
        result.chosen.append(choice.task_index)
        result.probabilities.append(np.asarray(choice.probabilities, dtype=float))
        reward = float("nan")
        if is_evaluated(spec, t):
            returns_rows[t], success_rows[t] = returns, successes
            evals = [TaskEval(name, float(r), 0.0, 1, float(q))
                     for name, r, q in zip(student.names, returns, successes, strict=True)]  # fmt: skip
            history = History(tuple(result.chosen), _seen(returns_rows, t + 1))
            reward = teacher_reward(spec, evals, history)
        result.totals.append(float(returns.sum()))
        result.expected.append(student.expected_total(skills))
        result.skills.append(skills)
        # PLR's scores read the training's advantages; here the skill the step gained, exactly:
        # a privileged signal no real student gives, so PLR's result here is its upper bound
        training = Training(choice.task_index, 1, float(progress), float(progress))
        teacher.update(
            History(tuple(result.chosen), _seen(returns_rows, t + 1), None,
                    _seen(success_rows, t + 1), training),
            reward,
        )  # fmt: skip
        if stop is not None and stop(result):
            break
    return result


def _seen(rows: np.ndarray, end: int) -> np.ndarray:
    """The first `end` rows as a read-only view: a teacher that wrote into its History would
    otherwise change the rows every later step sees."""
    view = rows[:end]
    view.flags.writeable = False
    return view


def simulate_spec(spec: JobSpec, student: Student, stop=None) -> Simulation:
    """The teacher of `spec` (its teacher, observation, reward, teacher_ppo, teacher_params,
    seed and teacher_steps) on `student`, for `spec.teacher_steps` steps."""
    teacher = make_teacher(spec, student.names)
    return simulate(teacher, student, spec.teacher_steps, spec.seed, stop, spec)


def greedy_oracle(student: SimulatedStudent, steps: int) -> Simulation:
    """A teacher that sees the true skills: at every step the task whose training raises the
    expected total return the most (ties: the first). A reference for what a teacher could
    reach in `steps` steps, not a teacher tscl offers (no real student shows its skills)."""
    skills = student.initial()
    result = Simulation()
    for _ in range(steps):
        decayed = skills * (1 - student.forgetting)
        gains = [student.gains(decayed, a).sum() for a in range(len(skills))]
        task = int(np.argmax(gains))
        skills = student.train(skills, task)
        result.chosen.append(task)
        result.probabilities.append(np.eye(len(skills))[task])
        result.totals.append(student.expected_total(skills))
        result.expected.append(student.expected_total(skills))
        result.skills.append(skills)
    return result
