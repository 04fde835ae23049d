"""The `arrays` backend of the minigrid suite against the reference (`minigrid`) backend:
identical observations, rewards, episode ends and changed-cell hints at every step, under
random actions on all 18 tasks and in scripted cases for every pickup, drop and toggle outcome.
(scripts/studies/minigrid_parity.py runs the same random check for 1,000,000 steps per task family.)"""

import numpy as np
import pytest
from minigrid.core.world_object import Ball, Door, Goal, Key, Wall

from tscl.envs import get_suite
from tscl.envs.minigrid.arrays import ArrayMiniGridVecEnv
from tscl.envs.minigrid.encoding import MINIGRID_TASKS
from tscl.envs.minigrid.reference import MiniGridVecEnv
from tscl.envs.minigrid.suite import MiniGridSuite
from tscl.foundation.seeding import int_seeds

TASKS = list(MINIGRID_TASKS)
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE = range(6)


def pair(tasks, seeds, episode_limit=0):
    ids = [MINIGRID_TASKS[t] for t in tasks]
    return (
        MiniGridVecEnv(ids, seeds, episode_limit=episode_limit),
        ArrayMiniGridVecEnv(ids, seeds, episode_limit=episode_limit),
    )


def assert_same_step(reference, arrays, actions, env_ids=None):
    ours = arrays.step(actions, env_ids)
    theirs = reference.step(actions, env_ids)
    done = theirs[2] | theirs[3]
    for name, a, b in zip(("reward", "terminated", "truncated"), ours[1:], theirs[1:], strict=True):
        np.testing.assert_array_equal(a, b, err_msg=name)
    # without autoreset, an ended episode's observation is meaningless
    shown = slice(None) if reference.autoreset else ~done
    np.testing.assert_array_equal(ours[0][shown], theirs[0][shown], err_msg="obs")
    np.testing.assert_array_equal(arrays.changed_cells[~done], reference.changed_cells[~done])
    return theirs


def random_actions(rng, count):
    # more grid-changing actions than uniform, so pickups, drops and toggles happen often
    return rng.choice(6, size=count, p=[0.15, 0.15, 0.3, 0.14, 0.12, 0.14])


@pytest.mark.parametrize("task", TASKS)
def test_random_actions_match_the_reference_step_for_step(task):
    seeds = int_seeds(3, "parity", task, count=6)
    reference, arrays = pair([task] * 6, seeds, episode_limit=400)
    np.testing.assert_array_equal(arrays.reset(), reference.reset())
    rng = np.random.default_rng(seeds[0])
    rewarded = ended = 0
    for _ in range(2500):
        _, rewards, terminated, truncated = assert_same_step(
            reference, arrays, random_actions(rng, 6)
        )
        rewarded += int((rewards > 0).sum())
        ended += int((terminated | truncated).sum())
    assert ended > 0  # episodes ended and the next levels (autoreset) matched too


def test_stepping_a_subset_and_evaluation_without_autoreset():
    tasks = ["DoorKey-5x5", "Empty-5x5", "KeyCorridor-S3R1", "MultiRoom-N2-S4"]
    seeds = int_seeds(1, "subset", count=4)
    ids = [MINIGRID_TASKS[t] for t in tasks]
    reference = MiniGridVecEnv(ids, seeds, autoreset=False)
    arrays = ArrayMiniGridVecEnv(ids, seeds, autoreset=False)
    np.testing.assert_array_equal(arrays.reset(), reference.reset())
    rng = np.random.default_rng(0)
    live = np.arange(4)
    while live.size:
        _, _, term, trunc = assert_same_step(reference, arrays, rng.integers(0, 6, live.size), live)
        live = live[~(term | trunc)]


def scenario_env(task="Empty-8x8", seed=0):
    """Both backends on one level of `task`, to be edited by a scenario before loading."""
    reference, arrays = pair([task], [seed], episode_limit=0)
    reference.reset()
    arrays.reset()
    return reference, arrays


def load(reference, arrays, edit):
    """Apply `edit(env)` to the reference's minigrid environment, then read that level into
    both backends."""
    env = reference.envs[0]
    edit(env)
    reference._draw_episode(0)
    arrays.read_minigrid_level(0, env)
    np.testing.assert_array_equal(arrays._obs, reference._obs)


def run_script(reference, arrays, actions):
    results = []
    for action in actions:
        results.append(assert_same_step(reference, arrays, np.array([action])))
    return results


def place(agent=(2, 2), direction=0, **cells):
    """An edit: the agent at `agent` facing `direction`; cells name (x, y) -> object."""

    def edit(env):
        for (x, y), obj in cells.get("objects", {}).items():
            env.grid.set(x, y, obj)
        env.agent_pos, env.agent_dir = agent, direction

    return edit


def cell(arrays, x, y):
    return tuple(int(v) for v in arrays._obs[0, x, y])


def test_pickup_and_drop_outcomes():
    reference, arrays = scenario_env()
    objects = {(3, 2): Key("yellow"), (2, 3): Ball("blue"), (2, 1): Wall()}
    load(reference, arrays, place(objects=objects))
    run_script(reference, arrays, [PICKUP])  # picks up the key
    assert cell(arrays, 3, 2) == (1, 0, 0) and arrays._carry_type[0] == 5
    run_script(reference, arrays, [RIGHT, PICKUP])  # carrying: the ball stays
    assert cell(arrays, 2, 3)[0] == 6
    run_script(reference, arrays, [RIGHT, RIGHT, DROP])  # facing the wall: no drop
    assert arrays._carry_type[0] == 5
    run_script(reference, arrays, [RIGHT, DROP])  # facing east, empty cell: dropped
    assert cell(arrays, 3, 2) == (5, 4, 0) and arrays._carry_type[0] == 0
    run_script(reference, arrays, [DROP, PICKUP, PICKUP, RIGHT, PICKUP])  # nothing / key / ball
    run_script(reference, arrays, [FORWARD, FORWARD, PICKUP, DROP])  # blocked by the ball


def test_doors_open_close_and_unlock_only_with_the_right_key():
    reference, arrays = scenario_env()
    objects = {
        (3, 2): Door("yellow", is_locked=True), (2, 3): Key("red"), (2, 1): Key("yellow"),
        (1, 2): Door("green"),
    }  # fmt: skip
    load(reference, arrays, place(objects=objects))
    run_script(reference, arrays, [TOGGLE, FORWARD])  # locked, no key: stays, blocks
    assert cell(arrays, 3, 2) == (4, 4, 2) and arrays._x[0] == 2
    run_script(reference, arrays, [RIGHT, PICKUP, LEFT, TOGGLE])  # the red key: still locked
    assert cell(arrays, 3, 2) == (4, 4, 2)
    run_script(reference, arrays, [RIGHT, DROP, LEFT, LEFT, PICKUP, RIGHT, TOGGLE])  # yellow key
    assert cell(arrays, 3, 2) == (4, 4, 0)  # unlocked and open
    run_script(reference, arrays, [TOGGLE, FORWARD, TOGGLE, FORWARD])  # closed: blocks; opened
    assert arrays._x[0] == 3  # standing in the open doorway
    run_script(reference, arrays, [LEFT, LEFT, FORWARD, FORWARD, TOGGLE, FORWARD, TOGGLE])
    run_script(reference, arrays, [LEFT, TOGGLE, TOGGLE, RIGHT, RIGHT, TOGGLE])  # wall, key


def test_goal_ends_the_episode_with_the_step_discounted_reward():
    reference, arrays = scenario_env()
    load(reference, arrays, place(objects={(3, 2): Goal(), (2, 3): Goal()}))
    results = run_script(reference, arrays, [LEFT, RIGHT, PICKUP, DROP, FORWARD])
    reward, terminated = results[-1][1][0], results[-1][2][0]
    assert terminated and reward == np.float32(1 - 0.9 * 5 / 256)


def test_keycorridor_ends_when_the_ball_is_picked_up():
    reference, arrays = scenario_env("KeyCorridor-S3R1", seed=4)

    def bring_the_ball(env):
        ball = env.obj
        env.grid.set(*ball.cur_pos, None)
        x, y = env.agent_pos
        front = (x + 1, y)
        env.agent_dir = 0
        env.grid.set(*front, ball)

    load(reference, arrays, bring_the_ball)
    results = run_script(reference, arrays, [PICKUP])
    assert results[0][2][0] and results[0][1][0] > 0


def test_time_out_truncates_at_the_episode_limit_and_at_max_steps():
    reference, arrays = pair(["Empty-5x5", "Empty-6x6"], [0, 1], episode_limit=7)
    reference.reset()
    arrays.reset()
    for t in range(1, 8):
        _, _, _, truncated = assert_same_step(reference, arrays, np.array([LEFT, LEFT]))
        assert truncated.tolist() == [t == 7, t == 7]
    reference, arrays = pair(["Empty-5x5"], [0])
    reference.reset()
    arrays.reset()
    for _ in range(100):
        _, _, _, truncated = assert_same_step(reference, arrays, np.array([RIGHT]))
    assert truncated[0]  # Empty-5x5: max_steps 100


def test_unsupported_objects_are_refused():
    from minigrid.core.world_object import Lava

    reference, arrays = scenario_env()
    reference.envs[0].grid.set(3, 3, Lava())
    with pytest.raises(ValueError, match="not supported"):
        arrays.read_minigrid_level(0, reference.envs[0])


def test_numpy_is_the_default_backend_and_minigrid_the_reference():
    assert MiniGridSuite().backend == MiniGridSuite.backends[0] == "arrays"
    assert isinstance(
        MiniGridSuite(backend="minigrid").make_vec(["Empty-5x5"], [0]), MiniGridVecEnv
    )
    with pytest.raises(ValueError, match="valid backends: arrays, minigrid"):
        get_suite("minigrid", "jax")  # the backend is checked once, by the registry


def test_a_job_gives_the_same_records_and_weights_on_both_backends():
    """Training and evaluation, a curriculum job end to end: the backend is not the experiment."""
    import dataclasses

    import torch

    from tscl.experiments.spec import JobSpec
    from tscl.job import loop as curriculum
    from tscl.rl.config import StudentConfig

    spec = JobSpec(
        teacher="uniform", teacher_steps=3, student_steps=256, eval_episodes=2, final_eval_seeds=1,
        student=StudentConfig(number_of_actors=4, unroll_length=64, hidden_sizes=(64,)), seed=5,
    )  # fmt: skip
    runs = {}
    for backend in ("arrays", "minigrid"):
        steps = list(curriculum.run(dataclasses.replace(spec, backend=backend)))
        runs[backend] = ([record for _, record in steps], steps[-1][0])
    (ours, our_state), (theirs, their_state) = runs["arrays"], runs["minigrid"]
    for a, b in zip(ours, theirs, strict=True):
        # repr: NaN (no finished episode, no evaluation) compares equal to itself
        assert repr((a.task, a.teacher_reward, a.train, a.evals)) == repr(
            (b.task, b.teacher_reward, b.train, b.evals)
        )
    theirs_weights = their_state.student.model.state_dict()
    for key, value in our_state.student.model.state_dict().items():
        assert torch.equal(value, theirs_weights[key]), key
