"""A step that evaluated only some of the teacher's tasks (a library call of `curriculum.step`
with fewer `eval_tasks`; a job always evaluates all of them) is refused with a clear error by
every teacher that reads returns, instead of dividing by zero (lp, window), giving NaN
probabilities (thompson) or NaN observations (PTR, RH); the teachers that read no returns run."""

import dataclasses

import numpy as np
import pytest

from tscl.experiments.spec import JobSpec
from tscl.job import loop as curriculum
from tscl.rl.config import StudentConfig
from tscl.teachers import make_teacher
from tscl.teachers.base import History

TASKS = ("Empty-5x5", "DoorKey-5x5", "Empty-6x6")
# step 0 evaluated every task, step 1 nothing (eval_every), step 2 only task 0
PARTIAL = History((0, 1, 2), np.array([[0.1, 0.2, 0.3], [np.nan] * 3, [0.4, np.nan, np.nan]]))
COMPLETE = History((0, 1, 2), np.array([[0.1, 0.2, 0.3], [np.nan] * 3, [0.4, 0.5, 0.6]]))

READS_RETURNS = [
    ("lp", {}),
    ("window", {}),
    ("thompson", {}),
    ("sequence", {"teacher_params": {"sequence": TASKS, "switch_rule": "threshold"}}),
    ("ppo", {"observation": "ptr"}),
    ("ppo", {"observation": "rh"}),
    ("ppo", {"observation": "fs-ema"}),
]


def teacher(name, **changes):
    spec = dataclasses.replace(JobSpec(teacher=name, tasks=TASKS, task="Empty-6x6"), **changes)
    return make_teacher(spec, TASKS)


@pytest.mark.parametrize(("name", "changes"), READS_RETURNS)
def test_a_teacher_that_reads_returns_refuses_a_partial_row(name, changes):
    t = teacher(name, **changes)
    message = r"CMDP step 2 evaluated only some of the teacher's tasks \(no return for task indices \[1, 2\]\)"
    with pytest.raises(ValueError, match=message):
        t.choose(PARTIAL, np.random.default_rng(0))
        t.update(PARTIAL, 1.0)  # sequence reads the returns when it updates


@pytest.mark.parametrize(("name", "changes"), READS_RETURNS)
def test_the_same_teacher_accepts_complete_rows_and_unevaluated_steps(name, changes):
    t = teacher(name, **changes)
    choice = t.choose(COMPLETE, np.random.default_rng(0))
    t.update(COMPLETE, 1.0)
    assert np.isfinite(choice.probabilities).all() and choice.probabilities.sum() == pytest.approx(
        1
    )
    assert np.isfinite(choice.observation).all()


@pytest.mark.parametrize("name", ["none", "uniform"])
def test_teachers_that_read_no_returns_run_on_a_partial_row(name):
    t = teacher(name)
    choice = t.choose(PARTIAL, np.random.default_rng(0))
    assert choice.probabilities.sum() == pytest.approx(1)


def test_a_cmdp_step_evaluating_fewer_tasks_fails_clearly_for_lp():
    spec = JobSpec(
        teacher="lp", tasks=TASKS, teacher_steps=3, student_steps=16, eval_episodes=1,
        final_eval_seeds=0, scale="test",
        student=StudentConfig(number_of_actors=2, unroll_length=8, hidden_sizes=(8,)),
    )  # fmt: skip
    state = curriculum.initial_state(spec)
    curriculum.step(state, spec, eval_tasks=["Empty-5x5"])  # the first choice reads nothing yet
    with pytest.raises(ValueError, match="evaluated only some of the teacher's tasks"):
        curriculum.step(state, spec, eval_tasks=["Empty-5x5"])
