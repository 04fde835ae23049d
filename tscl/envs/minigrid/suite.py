"""The `minigrid` suite: the thesis's 18 MiniGrid tasks (tab:miniGridEnvironments) on two
backends that give identical rows: `arrays` (tscl/envs/minigrid/arrays.py, the default) and
`minigrid` (tscl/envs/minigrid/reference.py, minigrid's own environments).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from tscl.envs.minigrid.arrays import ArrayMiniGridVecEnv
from tscl.envs.minigrid.encoding import (
    AGENT_COLOR,
    AGENT_OBJECT,
    GRID_SIZE,
    MINIGRID_TASKS,
    NUM_ACTIONS,
    THESIS_PAD_VALUE,
    minigrid_max_steps,
)
from tscl.envs.minigrid.reference import MiniGridVecEnv
from tscl.envs.suite import SuiteDefaults, check_task, episode_cutoff


class MiniGridSuite(SuiteDefaults):
    """The `minigrid` suite: the thesis's 18 tasks, 25x25x3 observations, 6 actions.

    backend "arrays" (the default) steps minigrid's levels as arrays (tscl/envs/minigrid/arrays.py);
    "minigrid" steps minigrid's own environments (tscl/envs/minigrid/reference.py), the reference. Both give
    the same observations, rewards and episode ends, so a job's rows do not depend on the
    backend and the backend is not part of a minigrid job's id.
    """

    name = "minigrid"
    backends = ("arrays", "minigrid")  # the default first
    # both backends give the same rows (tests/test_minigrid_arrays.py): not part of a job's id
    same_results = True
    tasks: tuple[str, ...] = tuple(MINIGRID_TASKS)
    obs_shape = (GRID_SIZE, GRID_SIZE, 3)
    num_actions = NUM_ACTIONS

    def __init__(
        self,
        pad_value: tuple[int, int, int] = THESIS_PAD_VALUE,
        episode_limit: int = 0,
        backend: str = "arrays",
    ):
        self.pad_value = pad_value
        self.episode_limit = episode_limit
        self.backend = backend

    def env_id(self, task: str) -> str:
        check_task(self, task)
        return MINIGRID_TASKS[task]

    def make_vec(
        self, tasks: Sequence[str], seeds: Sequence[int], autoreset: bool = True
    ) -> MiniGridVecEnv:
        env_ids = [self.env_id(t) for t in tasks]
        if self.backend == "arrays":
            return ArrayMiniGridVecEnv(
                env_ids, seeds, self.pad_value, self.episode_limit, autoreset
            )  # type: ignore[return-value]
        return MiniGridVecEnv(env_ids, seeds, self.pad_value, self.episode_limit, autoreset)

    def agent_on_every_cell(
        self, task: str, seed: int = 0, direction: int = 0
    ) -> tuple[list[tuple[int, int]], np.ndarray, tuple[int, int]]:
        """Every state of `task`'s level for `seed` that differs only in where the agent stands:
        (the free cells (x, y), the observation with the agent on each of them facing
        `direction` (0 = east), the grid's (width, height)), e.g. to draw a value function."""
        env = MiniGridVecEnv([self.env_id(task)], [seed], self.pad_value)
        env.reset()
        grid = env.envs[0].grid
        cells = [
            (x, y) for x in range(grid.width) for y in range(grid.height) if grid.get(x, y) is None
        ]
        observations = np.repeat(env._background[0][None], len(cells), axis=0)
        for k, (x, y) in enumerate(cells):
            observations[k, x, y] = (AGENT_OBJECT, AGENT_COLOR, direction)
        env.close()
        return cells, observations, (grid.width, grid.height)

    def max_steps(self, task: str) -> int:
        return episode_cutoff(minigrid_max_steps(self.env_id(task)), self.episode_limit)
