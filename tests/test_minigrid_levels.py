"""The arrays backend's level generators (tscl/envs/minigrid/levels.py) against minigrid's own:
for every task of the suite, over thousands of seeds, the same layout (every cell's object,
colour and state), the same agent position and direction, the same mission object, and the
same random generator state afterwards, so the next episode's level (autoreset continues the
generator) is the same too."""

import numpy as np
import pytest
from gymnasium.utils import seeding
from minigrid.core.constants import COLOR_TO_IDX

from tscl.envs.minigrid.encoding import (
    MINIGRID_TASKS,
    THESIS_PAD_VALUE,
    draw_layout,
    make_minigrid_env,
)
from tscl.envs.minigrid.kernel import BALL
from tscl.envs.minigrid.levels import generate, level_spec
from tscl.foundation.seeding import int_seeds

PAD = np.array(THESIS_PAD_VALUE, dtype=np.uint8)


def mismatches(task: str, seeds, episodes: int) -> list[str]:
    """Where the two generators differ, over `episodes` levels per seed (the first seeded, the
    others continuing the generator); empty when they never do."""
    env_id = MINIGRID_TASKS[task]
    env, spec = make_minigrid_env(env_id), level_spec(env_id)
    assert spec is not None, f"{task} has no array generator"
    theirs, ours = np.empty((25, 25, 3), np.uint8), np.empty((25, 25, 3), np.uint8)
    found = []
    for seed in seeds:
        rng = seeding.np_random(int(seed))[0]
        for episode in range(episodes):
            env.reset(seed=int(seed)) if episode == 0 else env.reset()
            draw_layout(env.grid, PAD, theirs)
            ours[:] = PAD
            agent = tuple(int(v) for v in generate(rng, spec, ours))
            expected = (int(env.agent_pos[0]), int(env.agent_pos[1]), int(env.agent_dir))
            where = f"{task} seed {seed} episode {episode}"
            if not np.array_equal(ours, theirs):
                cells = np.argwhere((ours != theirs).any(axis=2)).tolist()
                found.append(f"{where}: cells {cells[:5]} differ")
            if agent != expected:
                found.append(f"{where}: agent {agent}, minigrid {expected}")
            if rng.bit_generator.state != env.np_random.bit_generator.state:
                found.append(f"{where}: the generators' states differ")
                break  # later levels of this seed differ as a consequence
            if "KeyCorridor" in task:  # the mission's object is the level's one ball
                balls = np.argwhere(ours[:, :, 0] == BALL)
                assert len(balls) == 1, where
                assert ours[balls[0][0], balls[0][1], 1] == COLOR_TO_IDX[env.obj.color], where
    return found


@pytest.mark.parametrize("task", list(MINIGRID_TASKS))
def test_levels_equal_minigrids_for_job_seeds(task):
    """200 seeds as jobs draw them (32-bit, from named streams), 3 levels each."""
    assert mismatches(task, int_seeds(0, "levels", task, count=200), episodes=3) == []


@pytest.mark.slow
@pytest.mark.parametrize("task", list(MINIGRID_TASKS))
def test_levels_equal_minigrids_over_thousands_of_seeds(task):
    """Seeds 0 to 1,999, 2 levels each: 4,000 levels per task."""
    assert mismatches(task, range(2000), episodes=2) == []


def test_every_task_of_the_suite_has_an_array_generator_and_others_fall_back():
    assert all(level_spec(env_id) is not None for env_id in MINIGRID_TASKS.values())
    # a subclass with its own _gen_grid is not mistaken for its base (BabyAI's KeyCorridor)
    assert level_spec("BabyAI-KeyCorridorS3R1-v0") is None
    assert level_spec("MiniGrid-LavaGapS5-v0") is None


def test_a_slot_without_an_array_generator_reads_minigrids_level():
    """The arrays backend falls back to minigrid's environment where there is no generator
    (Unlock), uses one where there is (Empty-Random: EmptyEnv placing its agent), and gives
    the reference's observations through episode ends (autoreset) for both."""
    from tscl.envs.minigrid.arrays import ArrayMiniGridVecEnv
    from tscl.envs.minigrid.reference import MiniGridVecEnv

    ids, seeds = ["MiniGrid-Empty-Random-5x5-v0", "MiniGrid-Unlock-v0"], [3, 4]
    arrays = ArrayMiniGridVecEnv(ids, seeds, episode_limit=30)
    reference = MiniGridVecEnv(ids, seeds, episode_limit=30)
    assert arrays.envs[0] is None and arrays.envs[1] is not None
    np.testing.assert_array_equal(arrays.reset(), reference.reset())
    rng, ended = np.random.default_rng(0), 0
    for _ in range(100):
        actions = rng.integers(0, 6, 2)
        ours, theirs = arrays.step(actions), reference.step(actions)
        for a, b in zip(ours, theirs, strict=True):
            np.testing.assert_array_equal(a, b)
        ended += int((theirs[2] | theirs[3]).sum())
    assert ended >= 4
