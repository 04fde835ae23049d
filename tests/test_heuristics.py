"""Heuristic teachers on hand-made histories."""

import numpy as np
import pytest

from tscl.experiments.spec import JobSpec
from tscl.teachers import make_teacher
from tscl.teachers.base import History

TASKS = ("Empty-5x5", "Empty-6x6", "DoorKey-5x5", "FourRooms")


def teacher(name, **params):
    return make_teacher(JobSpec(teacher=name, teacher_params=params), TASKS)


def history(rows, chosen=None):
    rows = np.array(rows, dtype=float).reshape(-1, len(TASKS))
    return History(tuple(chosen if chosen is not None else [0] * len(rows)), rows)


def choices(t, h, n=400):
    return np.bincount(
        [t.choose(h, np.random.default_rng(i)).task_index for i in range(n)], minlength=len(TASKS)
    )


def test_uniform_draws_every_task_with_equal_probability():
    choice = teacher("uniform").choose(history([]), np.random.default_rng(0))
    np.testing.assert_allclose(choice.probabilities, 0.25)
    assert (choices(teacher("uniform"), history([])) > 60).all()


def test_lp_is_greedy_on_signed_progress_with_uniform_ties():
    h = history([[0.0, 0.0, 0.0, 0.0], [0.2, 0.5, 0.5, -0.9]])
    choice = teacher("lp").choose(h, np.random.default_rng(0))
    np.testing.assert_allclose(choice.probabilities, [0, 0.5, 0.5, 0])
    counts = choices(teacher("lp"), h)
    assert counts[0] == counts[3] == 0 and counts[1] > 150 and counts[2] > 150
    # before two evaluations every LP is 0: uniform
    np.testing.assert_allclose(
        teacher("lp").choose(history([[0.1, 0, 0, 0]]), np.random.default_rng(0)).probabilities,
        0.25,
    )
    # epsilon mixes in uniform exploration
    explored = teacher("lp", epsilon=0.4).choose(h, np.random.default_rng(0)).probabilities
    np.testing.assert_allclose(explored, [0.1, 0.4, 0.4, 0.1])


def test_window_picks_the_steepest_absolute_slope_over_the_window():
    rows = [[0.0, 0.5, 0.1, 0.9], [0.1, 0.5, 0.4, 0.6], [0.2, 0.5, 0.1, 0.3], [0.3, 0.5, 0.4, 0.0]]
    # slopes: 0.1, 0, 0.06, -0.3 -> task 3 (falling fastest) is the steepest
    choice = teacher("window", window=4).choose(history(rows), np.random.default_rng(0))
    assert choice.task_index == 3
    np.testing.assert_allclose(choice.observation, [0.1, 0.0, 0.06, 0.3], atol=1e-12)
    # a window of 2 only sees the last two rows: slopes 0.125, 0, 0.375, -0.375 -> a tie
    # between 2 and 3 (ties are equal floats: these returns are exact in binary, 0.1 and 0.4
    # would not be)
    rows = [[0.0, 0.5, 0.25, 0.5], [0.0, 0.5, 0.125, 0.375], [0.125, 0.5, 0.5, 0.0]]
    np.testing.assert_allclose(
        teacher("window", window=2).choose(history(rows), np.random.default_rng(0)).probabilities,
        [0, 0, 0.5, 0.5],
    )
    # a task whose returns did not change has a slope of exactly 0, whatever their value
    flat = [[0.3, 0.7, 0.0, 0.1], [0.3, 0.7, 0.0, 0.1]]
    choice = teacher("window", window=2).choose(history(flat), np.random.default_rng(0))
    assert choice.observation.tolist() == [0.0] * 4 and choice.probabilities.tolist() == [0.25] * 4


def test_thompson_draws_progress_from_each_buffer_and_takes_the_largest():
    # LP buffers: task 0 always 0.5 or 0.5; task 1 always 0; task 2 0.0/0.9; task 3 0.1/0.1
    rows = [[0.0, 0.2, 0.0, 0.0], [0.5, 0.2, 0.0, 0.1], [1.0, 0.2, 0.9, 0.2]]
    t = teacher("thompson", buffer_size=10)
    counts = choices(t, history(rows), n=1000)
    # task 2 wins when it draws 0.9 (half the time), else task 0: about 50/50, tasks 1 and 3 never
    assert counts[1] == counts[3] == 0
    assert 400 < counts[0] < 600 and 400 < counts[2] < 600
    probabilities = t.choose(history(rows), np.random.default_rng(0)).probabilities
    np.testing.assert_allclose(probabilities, [0.5, 0, 0.5, 0], atol=0.05)
    # a buffer of 1 keeps only the last progress: task 2 (0.9) always
    assert choices(teacher("thompson", buffer_size=1), history(rows), n=50)[2] == 50


# Returns on the task being trained, step by step: the threshold (0.5) is first reached after
# step 1, so the threshold rule moves on after one step where the step rule waits for two.
# Each case's expected picks follow from the rule by hand.
@pytest.mark.parametrize(
    ("rule", "expected"),
    [
        ("every", ["DoorKey-5x5", "DoorKey-5x5", "Empty-5x5", "Empty-5x5", "Empty-5x5"]),
        ("threshold", ["DoorKey-5x5", "Empty-5x5", "Empty-5x5", "Empty-5x5", "Empty-5x5"]),
    ],
)
def test_sequence_switches_by_steps_or_by_threshold_and_stays_on_the_last(rule, expected):
    t = teacher(
        "sequence",
        sequence=("DoorKey-5x5", "Empty-5x5"),
        switch_rule=rule,
        switch_every=2,
        switch_threshold=0.5,
    )
    picked, chosen, rows = [], [], []
    returns_on_current = [0.6, 0.1, 0.7, 0.8, 0.9]
    for step in range(5):
        choice = t.choose(history(rows, chosen), np.random.default_rng(step))
        picked.append(TASKS[choice.task_index])
        np.testing.assert_array_equal(choice.probabilities, np.eye(4)[choice.task_index])
        chosen.append(choice.task_index)
        row = [0.0] * 4
        row[choice.task_index] = returns_on_current[step]
        rows.append(row)
        t.update(history(rows, chosen), 0.0)
    assert picked == expected
    state = t.state_dict()
    fresh = teacher("sequence", sequence=("DoorKey-5x5", "Empty-5x5"), switch_rule=rule)
    fresh.load_state_dict(state)
    assert fresh.position == 1 and fresh.steps_on_task == t.steps_on_task


def test_a_sequence_teacher_without_a_sequence_says_what_it_needs():
    with pytest.raises(ValueError, match="teacher 'sequence' needs a non-empty list of tasks"):
        teacher("sequence", sequence=())


def test_sequence_threshold_looks_at_the_current_task_after_an_evaluated_step_only():
    t = teacher(
        "sequence",
        sequence=("DoorKey-5x5", "Empty-5x5", "FourRooms"),
        switch_rule="threshold",
        switch_threshold=0.5,
    )
    nan = float("nan")
    # another task (Empty-6x6) is above the threshold: no switch
    t.update(history([[0.0, 0.9, 0.1, 0.0]], [2]), 0.0)
    assert t.position == 0
    # the current task was above it at an earlier evaluation, but this step was not evaluated
    t.update(history([[0.0, 0.0, 0.9, 0.0], [nan] * 4], [2, 2]), nan)
    assert t.position == 0
    # the current task reaches it exactly at the latest evaluated step: switch
    t.update(history([[0.0, 0.0, 0.1, 0.0], [0.0, 0.0, 0.5, 0.0]], [2, 2]), 0.0)
    assert t.position == 1


def test_teachers_that_see_nothing_store_an_empty_observation():
    for name in ("uniform", "none", "sequence"):
        params = {"sequence": ("Empty-5x5",)} if name == "sequence" else {}
        choice = teacher(name, **params).choose(history([]), np.random.default_rng(0))
        assert choice.observation.shape == (0,), name


def test_thompson_draws_each_tasks_buffer_independently_and_reproducibly():
    # task 0's LP buffer is (+1, 0), task 1's is (0, +1): drawing one row for every task would
    # never tie them (1 vs 0 or 0 vs 1); independent draws tie them half the time (both 1 or
    # both 0, a quarter each)
    rows = [[0.0, 0.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0], [1.0, 1.0, 0.0, 0.0]]
    t = teacher("thompson", buffer_size=10)
    ties = 0
    for seed in range(400):
        observation = t.choose(history(rows), np.random.default_rng(seed)).observation
        ties += observation[0] == observation[1]
    assert 150 < ties < 250  # half the draws, by independence
    a = t.choose(history(rows), np.random.default_rng(5))
    b = t.choose(history(rows), np.random.default_rng(5))
    np.testing.assert_array_equal(a.probabilities, b.probabilities)  # estimated reproducibly


def test_thompson_splits_the_probability_of_a_tie():
    # tasks 0 and 1 have the same single LP (0.5): every draw ties them, each wins half
    rows = [[0.0, 0.0, 0.0, 0.0], [0.5, 0.5, 0.1, 0.0]]
    probabilities = (
        teacher("thompson").choose(history(rows), np.random.default_rng(0)).probabilities
    )
    np.testing.assert_allclose(probabilities, [0.5, 0.5, 0, 0])


def test_sequence_walks_a_longer_list_giving_each_task_its_full_turn():
    # three tasks, two steps each: a counter not reset on a switch, or a position that jumps,
    # shows as a task given one step or skipped
    t = teacher(
        "sequence", sequence=("Empty-6x6", "DoorKey-5x5", "FourRooms"), switch_rule="every",
        switch_every=2,
    )  # fmt: skip
    picked, chosen, rows = [], [], []
    for step in range(7):
        choice = t.choose(history(rows, chosen), np.random.default_rng(step))
        picked.append(TASKS[choice.task_index])
        chosen.append(choice.task_index)
        rows.append([0.0] * 4)
        t.update(history(rows, chosen), 0.0)
    assert picked == ["Empty-6x6"] * 2 + ["DoorKey-5x5"] * 2 + ["FourRooms"] * 3


def test_sequence_without_tasks_is_refused():
    with pytest.raises(ValueError, match="needs a non-empty list of tasks"):
        teacher("sequence", sequence=())
