"""A suite of your own for tscl (docs/suites.md): corridors of 4, 8 and 16 cells, walked from
the left end to the right one (actions: left, right). Run it with examples/corridor.toml:

    PYTHONPATH=examples tscl run examples/corridor.toml --scale smoke
"""

import numpy as np

LENGTHS = {"corridor-4": 4, "corridor-8": 8, "corridor-16": 16}


class CorridorSuite:
    version = "1"  # change it when the environments change: it is part of the job id
    name, tasks, obs_shape, num_actions = "corridor", tuple(LENGTHS), (16,), 2

    def __init__(self, backend: str = "", episode_limit: int = 0):
        self.backend, self.episode_limit = backend, episode_limit

    def max_steps(self, task: str) -> int:
        return min(4 * LENGTHS[task], self.episode_limit or 4 * LENGTHS[task])

    def make_vec(self, tasks, seeds, autoreset=True):  # no randomness: seeds are not needed
        return Corridors([LENGTHS[t] for t in tasks], [self.max_steps(t) for t in tasks])


class Corridors:
    def __init__(self, lengths, limits):
        self.lengths, self.limits, self.num_envs = np.array(lengths), np.array(limits), len(lengths)
        self.cell, self.steps = np.zeros(self.num_envs, int), np.zeros(self.num_envs, int)

    def reset(self):  # the agent's cell, one-hot
        self.cell[:], self.steps[:] = 0, 0
        return np.eye(16, dtype=np.uint8)[self.cell]

    def step(self, actions, env_ids=None):
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids)
        self.cell[ids] = np.maximum(self.cell[ids] + 2 * np.asarray(actions) - 1, 0)
        self.steps[ids] += 1
        terminated = self.cell[ids] == self.lengths[ids] - 1
        truncated = ~terminated & (self.steps[ids] >= self.limits[ids])
        rewards = np.where(terminated, 1 - 0.9 * self.steps[ids] / self.limits[ids], 0.0)
        ended = ids[terminated | truncated]
        self.cell[ended], self.steps[ended] = 0, 0  # the next episode starts at once
        obs = np.eye(16, dtype=np.uint8)[self.cell[ids]]
        return obs, rewards.astype(np.float32), terminated, truncated

    def close(self):
        pass
