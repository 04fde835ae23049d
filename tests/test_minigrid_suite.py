import gymnasium as gym
import numpy as np
import pytest
from minigrid.wrappers import FullyObsWrapper

from tscl.envs import get_suite, suite_names
from tscl.envs.minigrid.encoding import GRID_SIZE, MINIGRID_TASKS, THESIS_PAD_VALUE
from tscl.envs.minigrid.levels import level_spec
from tscl.envs.suite import check_task

THESIS_TASKS = [
    "Empty-5x5", "Empty-6x6", "Empty-8x8", "Empty-16x16", "FourRooms",
    "DoorKey-5x5", "DoorKey-6x6", "DoorKey-8x8", "DoorKey-16x16",
    "MultiRoom-N2-S4", "MultiRoom-N4-S5", "MultiRoom-N6-S10",
    "KeyCorridor-S3R1", "KeyCorridor-S3R2", "KeyCorridor-S3R3",
    "KeyCorridor-S4R3", "KeyCorridor-S5R3", "KeyCorridor-S6R3",
]  # fmt: skip


def padded(image: np.ndarray) -> np.ndarray:
    out = np.empty((GRID_SIZE, GRID_SIZE, 3), dtype=np.uint8)
    out[:] = THESIS_PAD_VALUE
    out[: image.shape[0], : image.shape[1]] = image
    return out


def test_suite_has_the_thesis_tasks_in_order():
    suite = get_suite("minigrid")
    assert "minigrid" in suite_names()
    assert list(suite.tasks) == THESIS_TASKS
    assert suite.obs_shape == (25, 25, 3)
    assert suite.num_actions == 6


def test_unknown_names_list_the_valid_ones():
    suite = get_suite("minigrid")
    with pytest.raises(
        ValueError, match=r"unknown task 'Empty-4x4'.*valid tasks: Empty-5x5, Empty-6x6"
    ):
        check_task(suite, "Empty-4x4")
    with pytest.raises(
        ValueError, match="unknown suite 'atari'; valid suites: football, gymnasium, minigrid"
    ):
        get_suite("atari")


def test_multiroom_n4_has_four_rooms():
    env = get_suite("minigrid", "minigrid").make_vec(["MultiRoom-N4-S5"], [0]).envs[0]
    env.reset(seed=0)
    assert len(env.rooms) == 4
    # the arrays backend's generator reads the same environment: 4 to 4 rooms of size <= 5
    spec = level_spec(get_suite("minigrid").env_id("MultiRoom-N4-S5"))
    assert spec is not None and spec.params == (4, 4, 5)


@pytest.mark.parametrize("task", THESIS_TASKS)
def test_observation_equals_fully_obs_wrapper_plus_padding(task):
    """Element for element, over random rollouts with resets, and the same rewards and ends."""
    reference = FullyObsWrapper(gym.make(MINIGRID_TASKS[task]))
    env = get_suite("minigrid").make_vec([task], [7])
    rng = np.random.default_rng(7)
    ref_obs, _ = reference.reset(seed=7)
    obs = env.reset()
    episodes = 0
    for _ in range(1500):
        np.testing.assert_array_equal(obs[0], padded(ref_obs["image"]))
        action = int(rng.integers(6))
        ref_obs, ref_reward, ref_term, ref_trunc, _ = reference.step(action)
        obs, reward, term, trunc = env.step(np.array([action]))
        assert (reward[0], term[0], trunc[0]) == (np.float32(ref_reward), ref_term, ref_trunc)
        if ref_term or ref_trunc:
            ref_obs, _ = reference.reset()
            episodes += 1
    assert episodes >= 1 or task in ("DoorKey-16x16", "KeyCorridor-S5R3", "KeyCorridor-S6R3")


def test_success_reward_is_one_minus_point_nine_steps_over_max_steps():
    # Empty-5x5: agent at (1, 1) facing east, goal at (3, 3): forward, forward, right,
    # forward, forward reaches it in 5 steps.
    env = get_suite("minigrid").make_vec(["Empty-5x5"], [0])
    env.reset()
    rewards = [env.step(np.array([a]))[1][0] for a in (2, 2, 1, 2, 2)]
    assert rewards[:4] == [0, 0, 0, 0]
    assert rewards[4] == pytest.approx(1 - 0.9 * 5 / 100)


def test_vec_env_seeds_each_env_and_resets_automatically():
    suite = get_suite("minigrid")
    first = suite.make_vec(["DoorKey-8x8"] * 3, [1, 2, 1]).reset().copy()
    assert np.array_equal(first[0], first[2]) and not np.array_equal(first[0], first[1])
    again = suite.make_vec(["DoorKey-8x8"] * 3, [1, 2, 1]).reset()
    np.testing.assert_array_equal(first, again)

    env = suite.make_vec(["MultiRoom-N2-S4"] * 2, [3, 4])
    env.reset()
    ended = 0
    for _ in range(200):  # max_steps is 40: every env ends at least 4 times
        _obs, _, term, trunc = env.step(np.zeros(2, dtype=np.int64))  # keep turning left
        ended += int((term | trunc).sum())
        assert (env._steps < env._max_steps).all()
    assert ended == 10


@pytest.mark.parametrize("backend", ["arrays", "minigrid"])
def test_stepping_a_subset_only_moves_those_envs(backend):
    env = get_suite("minigrid", backend).make_vec(["Empty-8x8"] * 3, [0, 1, 2])
    before = env.reset().copy()
    obs, rewards, _term, _trunc = env.step(np.array([1]), np.array([1]))  # turn right
    assert obs.shape == (1, 25, 25, 3) and rewards.shape == (1,)
    steps = env._steps if backend == "arrays" else [e.step_count for e in env.envs]
    assert steps[1] == 1 and steps[0] == 0
    np.testing.assert_array_equal(env._obs[0], before[0])
    assert not np.array_equal(obs[0], before[1])
