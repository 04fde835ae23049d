"""The teacher's reward (thesis "Reward Signal") on hand-made evaluations, and through a real
CMDP step: `source` is the sum over the evaluated tasks, `target` the return on `spec.target`,
`progress` (beyond the thesis) the gain of the task just trained."""

import itertools

import pytest

from tscl.experiments.spec import JobSpec
from tscl.job import loop as curriculum
from tscl.rl.config import StudentConfig
from tscl.rl.evaluate import TaskEval

EVALS = [
    TaskEval("Empty-5x5", 0.75, 0.0, 4),
    TaskEval("DoorKey-5x5", 0.125, 0.0, 4),
    TaskEval("FourRooms", 0.5, 0.0, 4),
]


def test_source_is_the_sum_of_the_mean_returns():
    spec = JobSpec(reward="source")
    assert curriculum.teacher_reward(spec, EVALS) == 0.75 + 0.125 + 0.5


@pytest.mark.parametrize(("target", "expected"), [("DoorKey-5x5", 0.125), ("FourRooms", 0.5)])
def test_target_is_the_mean_return_on_the_target_task_alone(target, expected):
    spec = JobSpec(reward="target", target=target)
    assert curriculum.teacher_reward(spec, EVALS) == expected


@pytest.mark.parametrize("reward", ["source", "target"])
def test_a_cmdp_step_gives_the_teacher_the_reward_of_its_evaluation(reward):
    spec = JobSpec(
        teacher="uniform", reward=reward, target="Empty-6x6", teacher_steps=1, student_steps=16,
        eval_episodes=2, final_eval_seeds=0, scale="test",
        student=StudentConfig(number_of_actors=2, unroll_length=8, hidden_sizes=(8,)),
    )  # fmt: skip
    state = curriculum.initial_state(spec)
    rewards = []
    state.teacher.update = lambda history, value: rewards.append(value)
    record = curriculum.step(state, spec)
    by_task = {e.task: e.mean_return for e in record.evals}
    # an untrained student scores on other tasks too, so the two rewards differ here
    assert sum(by_task.values()) != by_task["Empty-6x6"]
    expected = sum(by_task.values()) if reward == "source" else by_task["Empty-6x6"]
    assert record.teacher_reward == expected and rewards == [expected]


def test_progress_is_the_gain_of_the_task_just_trained_since_its_previous_evaluation():
    """Beyond the thesis: step 0 chose task 2, step 1 task 0; task 0 went from 0.25 to 0.75
    between the two evaluations, so step 1's reward is +0.5. The first evaluated step has
    nothing to compare with (NaN), and neither has a step after an unevaluated one."""
    import math

    import numpy as np

    from tscl.teachers.base import History

    spec = JobSpec(reward="progress")
    rows = np.array([[0.25, 0.0, 0.5], [0.75, 0.125, 0.5]])
    assert curriculum.teacher_reward(spec, EVALS, History((2, 0), rows)) == 0.5
    assert math.isnan(curriculum.teacher_reward(spec, EVALS, History((2,), rows[:1])))
    skipped = np.array([[0.25, 0.0, 0.5], [np.nan] * 3])  # step 1 not evaluated
    assert math.isnan(curriculum.teacher_reward(spec, EVALS, History((2, 0), skipped)))


def test_a_cmdp_step_gives_the_progress_reward_of_the_chosen_task():
    spec = JobSpec(
        teacher="sequence", teacher_params={"sequence": ("Empty-6x6", "Empty-5x5"), "switch_every": 1}, reward="progress",
        teacher_steps=3, student_steps=16, eval_episodes=2, final_eval_seeds=0, scale="test",
        student=StudentConfig(number_of_actors=2, unroll_length=8, hidden_sizes=(8,)),
    )  # fmt: skip
    state = curriculum.initial_state(spec)
    records = [curriculum.step(state, spec) for _ in range(3)]
    import math

    assert math.isnan(records[0].teacher_reward)  # nothing to compare with yet
    for before, after in itertools.pairwise(records):
        task = after.task
        gain = next(e.mean_return for e in after.evals if e.task == task) - next(
            e.mean_return for e in before.evals if e.task == task
        )
        assert after.teacher_reward == pytest.approx(gain)
    assert [r.task for r in records] == ["Empty-6x6", "Empty-5x5", "Empty-5x5"]  # stays on the last
