"""Teacher observations on a hand-computed history: 3 tasks, 3 evaluated CMDP steps."""

import numpy as np
import pytest

from tscl.teachers.observations import (
    absolute_learning_progress,
    ema,
    fast_slow_ema,
    learning_progress,
    observation_size,
    previous_task_reward,
    reward_history,
)

CHOSEN = (2, 0, 2)  # tasks chosen at CMDP steps 1, 2, 3
RETURNS = np.array(
    [
        [0.0, 0.0, 0.2],  # after step 1
        [0.4, 0.0, 0.3],  # after step 2
        [0.5, 0.0, 0.1],  # after step 3
    ]
)
# the PPO teacher's parameters the observations read (alpha for EMA, fast and slow for FS-EMA)
PARAMETERS = {"alpha": 0.5, "fast_alpha": 0.9, "slow_alpha": 0.1}


def test_reward_history_pairs_each_return_with_the_step_it_was_last_chosen():
    # task 0: return 0.5, last chosen at step 2; task 1: never (0); task 2: step 3
    np.testing.assert_allclose(reward_history(CHOSEN, RETURNS, 3), [0.5, 2, 0.0, 0, 0.1, 3])


def test_previous_task_reward_is_a_one_hot_and_its_return():
    np.testing.assert_allclose(previous_task_reward(CHOSEN, RETURNS, 3), [0, 0, 1, 0.1])
    np.testing.assert_allclose(previous_task_reward((), RETURNS[:0], 3), [0, 0, 0, 0])


def test_learning_progress_and_its_absolute_value():
    np.testing.assert_allclose(learning_progress(CHOSEN, RETURNS, 3), [0.1, 0.0, -0.2])
    np.testing.assert_allclose(absolute_learning_progress(CHOSEN, RETURNS, 3), [0.1, 0.0, 0.2])
    np.testing.assert_allclose(learning_progress(CHOSEN[:1], RETURNS[:1], 3), [0, 0, 0])


def test_ema_follows_the_thesis_recursion():
    # alpha 0.5: ema1 = x1; ema2 = .5 x2 + .5 ema1; ema3 = .5 x3 + .5 ema2
    # task 0: 0 -> 0.2 -> 0.35; task 2: 0.2 -> 0.25 -> 0.175
    np.testing.assert_allclose(ema(RETURNS, 0.5, 3), [0.35, 0.0, 0.175])
    np.testing.assert_allclose(ema(RETURNS, 1.0, 3), RETURNS[-1])
    np.testing.assert_allclose(ema(RETURNS[:0], 0.5, 3), [0, 0, 0])


def test_fast_slow_ema_is_the_difference_of_two_emas():
    # alpha 0.9: task 0: 0 -> 0.36 -> 0.486; task 2: 0.2 -> 0.29 -> 0.119
    # alpha 0.1: task 0: 0 -> 0.04 -> 0.086; task 2: 0.2 -> 0.21 -> 0.199
    np.testing.assert_allclose(fast_slow_ema(RETURNS, 0.9, 0.1, 3), [0.4, 0.0, -0.08], atol=1e-12)


@pytest.mark.parametrize(
    ("name", "size"),
    [("rh", 6), ("ptr", 4), ("lp", 3), ("alp", 3), ("ema", 3), ("fs-ema", 3), ("pca", 7)],
)
def test_observation_sizes(name, size):
    assert observation_size(name, 3, pca_components=7) == size


@pytest.mark.parametrize("name", ["rh", "ptr", "lp", "alp", "ema", "fs-ema"])
def test_observe_by_name_before_any_evaluation_is_zeros_of_the_registered_size(name):
    from tscl.teachers.observations import observe

    value = observe(name, (), RETURNS[:0], 3, PARAMETERS)
    np.testing.assert_array_equal(value, np.zeros(observation_size(name, 3, pca_components=7)))


def test_before_any_evaluation_every_observation_is_zeros_of_its_size():
    # no evaluation yet, task 1 chosen once at step 1: RH still records when it was chosen
    empty = RETURNS[:0]
    np.testing.assert_array_equal(reward_history((1,), empty, 3), [0, 0, 0, 1, 0, 0])
    np.testing.assert_array_equal(reward_history((), empty, 3), np.zeros(6))
    np.testing.assert_array_equal(previous_task_reward((1,), empty, 3), [0, 1, 0, 0])
    for observe in (learning_progress, absolute_learning_progress):
        np.testing.assert_array_equal(observe((), empty, 3), np.zeros(3))
    np.testing.assert_array_equal(ema(empty, 0.5, 3), np.zeros(3))
    np.testing.assert_array_equal(fast_slow_ema(empty, 0.9, 0.1, 3), np.zeros(3))


@pytest.mark.parametrize(
    ("name", "expected"),
    [
        ("rh", [0.5, 2, 0.0, 0, 0.1, 3]),
        ("ptr", [0, 0, 1, 0.1]),
        ("lp", [0.1, 0.0, -0.2]),
        ("alp", [0.1, 0.0, 0.2]),
        ("ema", [0.35, 0.0, 0.175]),  # alpha 0.5, as above
        ("fs-ema", [0.4, 0.0, -0.08]),  # fast 0.9, slow 0.1, as above
    ],
)
def test_observe_dispatches_each_name_with_its_own_parameters(name, expected):
    from tscl.teachers.observations import observe

    value = observe(name, CHOSEN, RETURNS, 3, PARAMETERS)
    np.testing.assert_allclose(value, expected, atol=1e-12)


def test_an_observation_takes_only_the_parameters_it_reads():
    """An observation is computed from the parameters its `reads` names and no others: EMA
    given only alpha computes; FS-EMA without its slow alpha names the one it lacks."""
    from tscl.teachers.observations import observe

    np.testing.assert_allclose(
        observe("ema", CHOSEN, RETURNS, 3, {"alpha": 0.5}), [0.35, 0.0, 0.175]
    )
    np.testing.assert_allclose(observe("ptr", CHOSEN, RETURNS, 3), [0, 0, 1, 0.1])
    with pytest.raises(KeyError, match="slow_alpha"):
        observe("fs-ema", CHOSEN, RETURNS, 3, {"fast_alpha": 0.9})


def test_observe_refuses_an_unknown_name():
    from tscl.teachers.observations import observe

    with pytest.raises(ValueError, match="unknown observation 'pca'"):
        observe("pca", CHOSEN, RETURNS, 3, PARAMETERS)
