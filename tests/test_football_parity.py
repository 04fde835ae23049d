"""Parity between the football backends: EnvPool's engine against Google's original gfootball.

Skipped where gfootball is not installed (scripts/maintenance/install_gfootball.sh builds it). Both
backends run the same engine, so given the same engine seed an episode under the same actions
must give the same Super Mini Map, rewards and episode end at every frame.
"""

from __future__ import annotations

import numpy as np
import pytest

from tscl.envs.football.suite import FOOTBALL_SCENARIOS, FootballSuite, GFootballVecEnv

envpool = pytest.importorskip("envpool", reason="needs the envpool backend: tscl[football]")
pytest.importorskip(
    "gfootball.env.football_env",
    reason="Google's gfootball is not installed (build it with scripts/maintenance/install_gfootball.sh)",
)

TASKS = list(FOOTBALL_SCENARIOS)


@pytest.mark.parametrize("task", TASKS)
def test_initial_observation_is_identical(task):
    first = {
        backend: FootballSuite(backend).make_vec([task], [3]).reset().copy()
        for backend in ("envpool", "gfootball")
    }
    np.testing.assert_array_equal(first["envpool"], first["gfootball"])


@pytest.mark.parametrize("task", TASKS)
def test_same_engine_seed_same_episode(task):
    """Random actions for up to 300 frames (or the episode's end): the SMM, the SCORING reward
    and the end agree frame by frame, and the reward is the change of the score difference."""
    from gfootball.env import observation_preprocessing

    name = FOOTBALL_SCENARIOS[task]
    pool = envpool.make_gymnasium(f"gfootball/{name}-v1", num_envs=1, env_seed=[11])
    smm, info = pool.reset()
    reference = GFootballVecEnv([name], [0])
    engine = reference._envs[0]
    np.testing.assert_array_equal(
        smm[0], reference.engine_reset(0, engine_seed=int(info["engine_seed"][0]))
    )
    rng = np.random.default_rng(5)
    score_difference = 0
    for frame in range(300):
        action = int(rng.integers(0, 19))
        smm, reward, terminated, truncated, info = pool.step(np.array([action]))
        observation, reference_reward, done, _ = engine.step(action)
        np.testing.assert_array_equal(
            smm[0], observation_preprocessing.generate_smm(observation)[0], err_msg=f"frame {frame}"
        )
        assert float(reward[0]) == float(np.sum(reference_reward)), f"frame {frame}"
        assert bool(terminated[0] or truncated[0]) == bool(done), f"frame {frame}"
        left, right = observation[0]["score"]
        assert float(reward[0]) == (left - right) - score_difference
        score_difference = left - right
        if done:
            break
    reference.close()


def test_backends_agree_on_the_scoring_reward_of_a_scripted_goal():
    for backend in ("envpool", "gfootball"):
        env = FootballSuite(backend).make_vec(["Empty Goal Close"], [0])
        env.reset()
        rewards = []
        for t in range(60):
            _, reward, terminated, truncated = env.step(np.array([5 if t < 4 else 12]))
            rewards.append(float(reward[0]))
            if terminated[0] or truncated[0]:
                break
        assert terminated[0] and rewards[-1] == 1.0 and sum(rewards) == 1.0, backend
