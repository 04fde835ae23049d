"""A suite of your own for tscl: corridors of 4, 8 and 16 cells, walked from the left end to
the right one (actions: left, right). Run it with examples/corridor.toml:

    PYTHONPATH=examples tscl run examples/corridor.toml --scale smoke
"""

import numpy as np

LENGTHS = {"corridor-4": 4, "corridor-8": 8, "corridor-16": 16}
WIDTH = max(LENGTHS.values())


class CorridorSuite:
    version = "1"  # change it when the environments change: it is part of the job id
    name, tasks = "corridor", tuple(LENGTHS)
    obs_shape, num_actions = (WIDTH,), 2  # the agent's cell, one-hot (uint8)

    def __init__(self, backend: str = "", episode_limit: int = 0):
        self.backend, self.episode_limit = backend, episode_limit

    def max_steps(self, task: str) -> int:
        own = 4 * LENGTHS[task]
        return min(own, self.episode_limit) if self.episode_limit else own

    def make_vec(self, tasks, seeds, autoreset=True):
        return CorridorVecEnv([LENGTHS[t] for t in tasks], [self.max_steps(t) for t in tasks])


class CorridorVecEnv:
    """No randomness: every episode starts at cell 0, so the seeds are not needed."""

    def __init__(self, lengths, limits):
        self.lengths, self.limits = np.array(lengths), np.array(limits)
        self.num_envs = len(lengths)
        self.cell, self.steps = np.zeros(self.num_envs, int), np.zeros(self.num_envs, int)

    def observe(self, ids):
        obs = np.zeros((len(ids), WIDTH), dtype=np.uint8)
        obs[np.arange(len(ids)), self.cell[ids]] = 1
        return obs

    def reset(self):
        self.cell[:], self.steps[:] = 0, 0
        return self.observe(np.arange(self.num_envs))

    def step(self, actions, env_ids=None):
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids)
        self.cell[ids] = np.clip(self.cell[ids] + 2 * np.asarray(actions) - 1, 0, None)
        self.steps[ids] += 1
        terminated = self.cell[ids] >= self.lengths[ids] - 1
        truncated = ~terminated & (self.steps[ids] >= self.limits[ids])
        rewards = np.where(terminated, 1 - 0.9 * self.steps[ids] / self.limits[ids], 0.0)
        ended = ids[terminated | truncated]
        self.cell[ended], self.steps[ended] = 0, 0  # the next episode starts at once
        return self.observe(ids), rewards.astype(np.float32), terminated, truncated

    def close(self):
        pass
