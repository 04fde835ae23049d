"""`eval_every > 1`: steps without an evaluation, for every teacher (thesis default: 1).

An unevaluated step has no evaluation rows, a NaN teacher reward and a NaN row in the history;
the heuristic teachers look at the evaluated rows only, the PPO teacher counts the missing
reward as 0, and the sequence teacher's threshold rule waits for an evaluated step."""

import dataclasses
import math

import numpy as np
import pytest

from tscl.experiments.spec import JobSpec
from tscl.job import loop as curriculum
from tscl.rl.config import StudentConfig
from tscl.teachers import TEACHERS, make_teacher
from tscl.teachers.base import History

TWO_TASKS = ("Empty-5x5", "DoorKey-5x5")


def spec_for(teacher: str, teacher_params=None, **changes) -> JobSpec:
    if teacher_params is None:
        teacher_params = {"sequence": TWO_TASKS, "switch_every": 1} if teacher == "sequence" else {}
    spec = JobSpec(
        teacher=teacher, tasks=TWO_TASKS, task="Empty-5x5", teacher_params=teacher_params,
        eval_every=2, teacher_steps=5, student_steps=16, eval_episodes=1, final_eval_seeds=0,
        scale="test", student=StudentConfig(number_of_actors=2, unroll_length=8, hidden_sizes=(8,)),
    )  # fmt: skip
    return dataclasses.replace(spec, **changes)


@pytest.mark.parametrize("teacher", TEACHERS)
def test_every_teacher_runs_with_steps_left_unevaluated(teacher):
    spec = spec_for(teacher)
    records = [record for _, record in curriculum.run(spec)]
    # evaluated after steps 1 and 3 (every second) and after the last step (4)
    evaluated = [r.step for r in records if r.evals is not None]
    assert evaluated == [1, 3, 4]
    for r in records:
        assert math.isnan(r.teacher_reward) == (r.step not in evaluated)
        assert r.action_probabilities.sum() == pytest.approx(1.0)


def test_the_history_has_a_nan_row_for_each_unevaluated_step():
    spec = spec_for("uniform")
    states = [(state.history(), record) for state, record in curriculum.run(spec)]
    history, _ = states[-1]
    assert np.isnan(history.returns[[0, 2]]).all()
    assert not np.isnan(history.returns[[1, 3, 4]]).any()
    np.testing.assert_array_equal(history.evaluated(), history.returns[[1, 3, 4]])
    assert history.last_evaluated_step() == 4
    assert states[2][0].last_evaluated_step() == 1  # after step 2: the last evaluation was 1


NAN = [math.nan, math.nan]


@pytest.mark.parametrize(
    ("teacher", "changes", "expected"),
    [
        # LP between the last two evaluated rows (0.1, 0.2) -> (0.4, 0.1): +0.3, -0.1
        ("lp", {}, [0.3, -0.1]),
        # window slope over the evaluated rows only: (0.1, 0.4) -> 0.3; (0.2, 0.1) -> |-0.1|
        ("window", {"window": 10}, [0.3, 0.1]),
    ],
)
def test_heuristics_skip_the_unevaluated_rows(teacher, changes, expected):
    t = make_teacher(spec_for(teacher, changes), TWO_TASKS)
    history = History((0, 1, 0), np.array([[0.1, 0.2], NAN, [0.4, 0.1]]))
    choice = t.choose(history, np.random.default_rng(0))
    np.testing.assert_allclose(choice.observation, expected, atol=1e-12)
    assert choice.task_index == 0


def test_thompson_draws_only_progress_between_evaluated_rows():
    t = make_teacher(spec_for("thompson", {"buffer_size": 10}), TWO_TASKS)
    # one progress value per task (+0.3, -0.1) whatever NaN rows lie between
    history = History((0, 1, 0, 1), np.array([[0.1, 0.2], NAN, NAN, [0.4, 0.1]]))
    for seed in range(20):
        choice = t.choose(history, np.random.default_rng(seed))
        np.testing.assert_allclose(choice.observation, [0.3, 0.1], atol=1e-12)
        assert choice.task_index == 0


def test_the_ppo_teacher_counts_a_missing_reward_as_zero():
    t = make_teacher(spec_for("ppo", observation="ptr"), TWO_TASKS)
    history = History((), np.zeros((0, 2)))
    t.choose(history, np.random.default_rng(0))
    t.update(History((0,), np.array([NAN])), math.nan)
    t.choose(History((0,), np.array([NAN])), np.random.default_rng(1))
    t.update(History((0, 0), np.array([NAN, [0.5, 0.25]])), 0.75)
    assert [transition[-1] for transition in t.transitions] == [0.0, 0.75]


def test_last_evaluated_step_is_minus_one_before_any_evaluation():
    assert History((), np.zeros((0, 2))).last_evaluated_step() == -1
    assert History((0, 1), np.array([NAN, NAN])).last_evaluated_step() == -1
    assert History((0, 1), np.array([[0.0, 0.0], NAN])).last_evaluated_step() == 0
    assert len(History((0,), np.array([NAN])).evaluated()) == 0


@pytest.mark.parametrize(
    ("eval_every", "steps", "evaluated"),
    [(1, 3, [0, 1, 2]), (2, 5, [1, 3, 4]), (3, 8, [2, 5, 7]), (4, 4, [3]), (10, 3, [2])],
)
def test_a_step_is_evaluated_every_eval_every_steps_and_at_the_end(eval_every, steps, evaluated):
    """Steps t with (t + 1) divisible by eval_every, and always the last (listed by hand)."""
    spec = dataclasses.replace(JobSpec(), eval_every=eval_every, teacher_steps=steps)
    assert [t for t in range(steps) if curriculum.is_evaluated(spec, t)] == evaluated
