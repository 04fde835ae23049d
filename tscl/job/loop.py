"""The CMDP as a fold (thesis "Teacher Curriculum Markov Decision Process"): one job, step by step.

One CMDP step: the teacher picks a task from the evaluation history; the student trains
`student_steps` steps on it with the job's transfer method (thesis "Transfer Method", below);
the student is evaluated on every task of the suite for `eval_episodes` episodes; the teacher
receives its reward ("Reward Signal") and learns.

Transfer methods: `policy` keeps all the student's weights from task to task. `reward` starts a
fresh student (new weights, new optimizer) whenever the task changes, and adds the frozen value
function of the student at the end of the previous CMDP step to the environment reward,
r_i + v_prev(s_i) (none on the first step). `both` keeps the weights and adds the same reward. `step(state, spec)` advances the state
by one CMDP step and returns what happened; the state after a step is the checkpoint.

Every generator of a step is derived from (spec.seed, purpose, step) (tscl/foundation/seeding.py) and the
environments are re-created and re-seeded at every step, so the state holds no random-number
state at all: a job resumed from a checkpoint repeats an uninterrupted run bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import closing
from copy import deepcopy
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from tscl.experiments.spec import JobSpec, resolve, suite_student
from tscl.foundation.seeding import int_seeds, numpy_generator, torch_generator
from tscl.rl.eval_shards import EvalPool
from tscl.rl.evaluate import TaskEval, evaluate
from tscl.rl.networks import ActorCritic
from tscl.rl.student import Student, TrainStats, make_student, train
from tscl.teachers import Teacher, make_teacher
from tscl.teachers.base import Choice, History, Training, teacher_diagnostics
from tscl.teachers.pca import flat_weights
from tscl.teachers.progress import return_gain


@dataclass
class JobState:
    """The fold's state. `step`: the next CMDP step to run (= steps done)."""

    step: int
    student: Student
    teacher: Teacher
    chosen: list[int] = field(default_factory=list)
    # per step: the (num_tasks,) mean evaluation returns, NaN where the step was not evaluated
    returns: list[np.ndarray] = field(default_factory=list)
    # per step: the fraction of evaluation episodes with a positive return, NaN likewise
    success_rates: list[np.ndarray] = field(default_factory=list)
    total_student_steps: int = 0  # student environment steps since the job began
    previous_value: ActorCritic | None = None  # frozen, for the reward-shaping transfers

    def history(self, training: Training | None = None) -> History:
        width = len(self.returns[0]) if self.returns else 0
        returns = np.array(self.returns) if self.returns else np.zeros((0, width))
        successes = np.array(self.success_rates) if self.success_rates else np.zeros((0, width))
        return History(
            tuple(self.chosen),
            returns,
            lambda: flat_weights(self.student.model),
            successes,
            training,
        )


@dataclass(frozen=True)
class StepRecord:
    step: int
    task: str
    task_index: int
    teacher_reward: float  # NaN when the step was not evaluated (or `progress` has no signal)
    teacher_observation: np.ndarray
    action_probabilities: np.ndarray
    total_student_steps: int  # student environment steps since the job began, after this step
    train: TrainStats
    evals: list[TaskEval] | None  # None when the step was not evaluated
    # what the teacher reported of the step (tscl.teachers.base.teacher_diagnostics)
    teacher_diagnostics: Mapping[str, float] = field(default_factory=dict)


def initial_state(spec: JobSpec, folder: Path | None = None) -> JobState:
    """The state before the first CMDP step. `folder`: where the job keeps files it derives
    from its spec (the PCA basis, tscl/teachers/pca.py); None keeps them in memory only."""
    job = resolve(spec)
    student = make_student(job.suite, spec.student, torch_generator(spec.seed, "student-init"))
    teacher = make_teacher(spec, job.teacher_tasks, folder)
    return JobState(0, student, teacher)


def frozen_copy(model: ActorCritic) -> ActorCritic:
    copy = deepcopy(model)
    copy.requires_grad_(False)
    return copy


def teacher_reward(spec: JobSpec, evals: list[TaskEval], history: History | None = None) -> float:
    """Thesis "Reward Signal": `source` = sum over the evaluated tasks (all of the suite's in
    the thesis) of the mean evaluation return;
    `target` = the mean evaluation return on `spec.target`.
    Beyond the thesis, `progress` = the return gain of the task just trained since its previous
    evaluation (`return_gain` of `history`, which includes this step); NaN on the first
    evaluated step, which has nothing to compare with."""
    if spec.reward == "source":
        return float(sum(e.mean_return for e in evals))
    if spec.reward == "progress":
        gain = return_gain(history) if history is not None else None
        return float("nan") if gain is None else gain
    return float(next(e.mean_return for e in evals if e.task == spec.target))


def is_evaluated(spec: JobSpec, step: int) -> bool:
    return (step + 1) % spec.eval_every == 0 or step + 1 == spec.teacher_steps


def step(
    state: JobState,
    spec: JobSpec,
    eval_tasks: Sequence[str] | None = None,
    pool: EvalPool | None = None,
) -> StepRecord:
    """Run CMDP step `state.step` and advance `state` in place.

    eval_tasks: the tasks to evaluate on; default (and in every job) the spec's evaluation tasks
    (tscl.experiments.spec.evaluation_tasks; a library caller may evaluate fewer, e.g. learning_curve).
    pool: processes to spread the evaluation over (tscl/rl/eval_shards.py); the rows are the
    same with any pool.
    """
    job = resolve(spec)
    suite = job.suite
    t = state.step
    choice = state.teacher.choose(state.history(), numpy_generator(spec.seed, "teacher", t))
    tasks = job.teacher_tasks
    _check_choice(spec, choice, len(tasks))
    task = tasks[choice.task_index]
    if spec.transfer == "reward" and state.chosen and choice.task_index != state.chosen[-1]:
        state.student = make_student(
            suite, spec.student, torch_generator(spec.seed, "student-init", t)
        )
    bonus = None
    if state.previous_value is not None:
        bonus = state.previous_value.value
    actors = spec.student.number_of_actors
    with closing(
        suite.make_vec([task] * actors, int_seeds(spec.seed, "train-env", t, count=actors))
    ) as env:
        stats = train(
            state.student, env, spec.student_steps, torch_generator(spec.seed, "train", t), bonus
        )
    state.total_student_steps += stats.env_steps
    if spec.transfer in ("reward", "both"):
        state.previous_value = frozen_copy(state.student.model)

    evals = None
    returns = np.full(len(tasks), np.nan)  # the History's columns: the teacher's tasks
    successes = np.full(len(tasks), np.nan)
    reward = float("nan")
    if is_evaluated(spec, t):
        evaluated = tuple(eval_tasks) if eval_tasks else job.evaluation_tasks
        evals = evaluate(
            state.student.model, suite, evaluated, spec.eval_episodes, eval_seed(spec, t), pool=pool
        )
        for result in evals:  # tasks left out of the evaluation stay NaN
            if result.task in tasks:
                returns[tasks.index(result.task)] = result.mean_return
                successes[tasks.index(result.task)] = result.success_rate
    state.chosen.append(choice.task_index)
    state.returns.append(returns)
    state.success_rates.append(successes)
    if evals is not None:
        reward = teacher_reward(spec, evals, state.history())
    training = Training(
        choice.task_index, stats.env_steps, stats.mean_positive_advantage,
        stats.mean_absolute_advantage,
    )  # fmt: skip
    state.teacher.update(state.history(training), reward)
    state.step = t + 1
    return StepRecord(
        t, task, choice.task_index, reward, choice.observation, choice.probabilities,
        state.total_student_steps, stats, evals, teacher_diagnostics(state.teacher),
    )  # fmt: skip


def _check_choice(spec: JobSpec, choice: Choice, num_tasks: int) -> None:
    """A teacher's (a plugin's, above all) choice is a task index and a distribution over the
    tasks; anything else fails the job with this message instead of a confusing one later."""
    index = choice.task_index
    if isinstance(index, bool) or not isinstance(index, int | np.integer):
        raise ValueError(f"teacher {spec.teacher!r} chose {index!r}, not a task index")
    if not 0 <= index < num_tasks:
        raise ValueError(
            f"teacher {spec.teacher!r} chose task index {index}; valid: 0 to {num_tasks - 1}"
        )
    if np.shape(choice.probabilities) != (num_tasks,):
        raise ValueError(
            f"teacher {spec.teacher!r} gave probabilities of shape "
            f"{np.shape(choice.probabilities)}; expected ({num_tasks},), one per task"
        )


def eval_seed(spec: JobSpec, step: int) -> int:
    return int_seeds(spec.seed, "eval", step, count=1)[0]


def final_evaluation(
    state: JobState, spec: JobSpec, pool: EvalPool | None = None
) -> list[tuple[int, TaskEval]]:
    """Thesis "Generality of Agents": the final student on every task, `final_eval_seeds`
    evaluation seeds (0, 1, ...) x `eval_episodes` episodes each."""
    job = resolve(spec)
    results = []
    for k in range(spec.final_eval_seeds):
        seed = int_seeds(spec.seed, "final-eval", k, count=1)[0]
        model = state.student.model
        for result in evaluate(
            model, job.suite, job.evaluation_tasks, spec.eval_episodes, seed, pool=pool
        ):
            results.append((k, result))
    return results


def state_dict(state: JobState) -> dict:
    return {
        "step": state.step,
        "student": state.student.state_dict(),
        "teacher": state.teacher.state_dict(),
        "chosen": list(state.chosen),
        "returns": [r.tolist() for r in state.returns],
        "success_rates": [r.tolist() for r in state.success_rates],
        "total_student_steps": state.total_student_steps,
        "previous_value": None
        if state.previous_value is None
        else state.previous_value.state_dict(),
    }


def load_state(spec: JobSpec, saved: dict, folder: Path | None = None) -> JobState:
    """The state a checkpoint (`state_dict`) holds; one written by an older tscl goes through
    tscl.job.migrations.migrate_checkpoint first (tscl.job.store.JobStore.load_checkpoint does)."""
    state = initial_state(spec, folder)
    state.step = saved["step"]
    state.student.load_state_dict(saved["student"])
    state.teacher.load_state_dict(saved["teacher"])
    state.chosen = list(saved["chosen"])
    state.returns = [np.array(r, dtype=np.float64) for r in saved["returns"]]
    state.success_rates = [np.array(r, dtype=np.float64) for r in saved["success_rates"]]
    state.total_student_steps = saved["total_student_steps"]
    if saved["previous_value"] is not None:
        state.previous_value = frozen_copy(state.student.model)
        state.previous_value.load_state_dict(saved["previous_value"])
    return state


def run(
    spec: JobSpec,
    state: JobState | None = None,
    eval_tasks: Sequence[str] | None = None,
    pool: EvalPool | None = None,
) -> Iterator[tuple[JobState, StepRecord]]:
    """The fold as a generator: yields (state, record) after every CMDP step."""
    state = state or initial_state(spec)
    while state.step < spec.teacher_steps:
        record = step(state, spec, eval_tasks, pool)
        yield state, record


@dataclass(frozen=True)
class CurvePoint:
    total_student_steps: int
    evals: list[TaskEval]


def learning_curve(
    task: str,
    steps: int,
    eval_interval: int,
    *,
    suite: str = "minigrid",
    eval_episodes: int = 100,
    seed: int = 0,
    student: JobSpec | None = None,
    tasks: Sequence[str] | None = None,
    progress: Callable[[int, int], None] | None = None,
) -> Iterator[CurvePoint]:
    """Single-task training (the thesis's "None" column) as a library call: train on `task` for
    `steps` environment steps, evaluating on every task of the suite every `eval_interval` steps.

    The same fold as a `teacher = "none"` job with teacher_steps = steps / eval_interval.
    `student`: a JobSpec whose `student` config is used (default: the suite's student, e.g.
    tab:studentGWPPO for minigrid, tab:FixedHyperparameters for football).
    `tasks`: evaluate on these tasks only (default: every task of the suite).
    `progress(points done, points in all)`: called before the first point and after each, e.g.
    `progress=lambda done, total: print(f"{done}/{total}", file=sys.stderr)`.

    Cost: each point trains `eval_interval` steps and evaluates `eval_episodes` episodes on each
    evaluated task; with every minigrid task (18) and 100 episodes that evaluation is a few
    seconds per point on one core (docs/evaluation.md), so pass `tasks=[...]` for a quick curve.
    """
    config = student.student if student is not None else suite_student(suite)
    spec = JobSpec(
        suite=suite, teacher="none", task=task, seed=seed, eval_episodes=eval_episodes,
        teacher_steps=max(1, steps // eval_interval), student_steps=eval_interval,
        student=config, final_eval_seeds=0,
    )  # fmt: skip
    if progress:
        progress(0, spec.teacher_steps)
    for _, record in run(spec, eval_tasks=tasks):
        assert record.evals is not None
        if progress:
            progress(record.step + 1, spec.teacher_steps)
        yield CurvePoint(record.total_student_steps, record.evals)


def final_models(state: JobState) -> dict:
    """What a finished job keeps (tscl/job/store.py, `final_student.pt`): the final student's
    weights, and the frozen value function of reward shaping if the job has one, without the
    optimizer, teacher or history a resume would need (a third of a checkpoint's size)."""
    return {
        "student": state.student.model.state_dict(),
        "previous_value": None
        if state.previous_value is None
        else state.previous_value.state_dict(),
    }


def load_final_models(spec: JobSpec, saved: dict) -> tuple[ActorCritic, ActorCritic | None]:
    """(final student, v_prev or None) from `final_models` output (tscl.job.store.JobStore.load_final
    gives it for stores of any version)."""
    suite = resolve(spec).suite
    student = make_student(suite, spec.student, torch_generator(spec.seed, "student-init")).model
    student.load_state_dict(saved["student"])
    previous = None
    if saved.get("previous_value") is not None:
        previous = frozen_copy(student)
        previous.load_state_dict(saved["previous_value"])
    return student, previous
