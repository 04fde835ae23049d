"""The `arrays` backend of the minigrid suite: minigrid's levels, built and stepped as array code.

Levels: each slot keeps its own random generator, seeded as minigrid's `reset(seed=...)` seeds
its `np_random` and afterwards continued exactly as minigrid continues it (the next episode's
level comes from the same generator), and builds each level with minigrid's generator written
over arrays (tscl/envs/minigrid/levels.py: the same level, agent and generator state as
minigrid's own, for every environment class of the suite). An environment without an array
generator there falls back to a minigrid environment per slot, whose level is read into the
arrays after its `reset`. The grid's own encoding (object, color, state per cell, padded to
25x25) *is* the state, so the observation is that array with the agent drawn in.

The dynamics are minigrid 3's `MiniGridEnv.step` for what these 18 tasks contain (walls, empty
cells, goals, doors, keys, balls) plus KeyCorridor's rule (picking up the ball ends the episode
with the success reward):

- left / right turn the agent; forward moves it onto an empty cell, a goal or an open door,
  and a goal ends the episode with reward 1 - 0.9 * step_count / max_steps;
- pickup takes a key or ball in front of the agent when it carries nothing;
- drop puts the carried object on the empty cell in front;
- toggle opens a closed door, closes an open one, and opens a locked door when the agent
  carries a key of the door's color;
- the episode is truncated when step_count reaches max_steps (or the suite's episode_limit).

Why arrays and a compiled loop: the state is a handful of numpy arrays, and one step of the
whole batch is one call of a numba-compiled loop over the stepped environments
(tscl/envs/minigrid/kernel.py). A numpy formulation (some fifty array operations per step) cost
about 130 us per batch step even with one live episode, and evaluation is a sequence of up to
2,560 batch steps (DoorKey-16x16); the compiled loop costs a few microseconds. torch would have
the per-call overhead of numpy. numba compiles once and caches the machine code on disk.
tests/test_minigrid_arrays.py holds this backend to the reference backend
(tscl/envs/minigrid/reference.py) observation for observation on all 18 tasks,
tests/test_minigrid_levels.py its levels to minigrid's over thousands of seeds, and
scripts/studies/minigrid_parity.py runs the long random-action check.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from minigrid.core.constants import IDX_TO_OBJECT

from tscl.envs.minigrid.encoding import (
    AGENT_COLOR,
    AGENT_OBJECT,
    GRID_SIZE,
    THESIS_PAD_VALUE,
    draw_layout,
    make_minigrid_env,
    minigrid_max_steps,
)
from tscl.envs.minigrid.kernel import BALL, DOOR, EMPTY, GOAL, KEY, NOTHING, WALL, step_batch
from tscl.envs.minigrid.levels import LevelSpec, generate, level_spec
from tscl.envs.suite import episode_cutoff

SUPPORTED_OBJECTS = frozenset((EMPTY, WALL, DOOR, KEY, BALL, GOAL))
_SUPPORTED = np.isin(np.arange(256), list(SUPPORTED_OBJECTS))  # by object index
# KeyCorridor tasks end with success when the agent picks up the ball (minigrid's
# KeyCorridorEnv.step compares the carried object with the level's one ball).
_PICKUP_BALL_ENDS = "KeyCorridor"

# Reset-only minigrid environments for the environments without an array generator, kept per
# environment id between batches: constructing one costs about 190 us, and `reset(seed=...)`
# re-seeds it completely, so a reused one builds exactly the level a new one would.
_POOL: dict[str, list[gym.Env]] = defaultdict(list)


def _borrow(env_id: str) -> gym.Env:
    return _POOL[env_id].pop() if _POOL[env_id] else make_minigrid_env(env_id)


class ArrayMiniGridVecEnv:
    """A batch of minigrid levels stepped together as arrays (same interface and results as
    tscl.envs.minigrid.reference.MiniGridVecEnv, including `changed_cells`).

    autoreset=False (evaluation): an episode that ends is not followed by a new level; the
    environment must not be stepped again and its returned observation is meaningless.
    """

    def __init__(
        self,
        env_ids: Sequence[str],
        seeds: Sequence[int],
        pad_value=THESIS_PAD_VALUE,
        episode_limit: int = 0,
        autoreset: bool = True,
    ):
        if len(env_ids) != len(seeds):
            raise ValueError("one seed per environment is required")
        n = self.num_envs = len(env_ids)
        self.env_ids = list(env_ids)
        self.episode_limit = episode_limit
        self.autoreset = autoreset
        self._specs: list[LevelSpec | None] = [level_spec(env_id) for env_id in env_ids]
        # the minigrid environments of the slots without an array generator (None elsewhere)
        self.envs: list[gym.Env | None] = [
            _borrow(env_id) if spec is None else None
            for env_id, spec in zip(env_ids, self._specs, strict=True)
        ]
        self._rngs: list[np.random.Generator | None] = [None] * n
        self._seeds = [int(s) for s in seeds]
        self._pad = np.array(pad_value, dtype=np.uint8)
        self._grid = np.zeros((n, GRID_SIZE, GRID_SIZE, 3), dtype=np.uint8)  # without agent
        self._obs = np.zeros_like(self._grid)
        self._x = np.zeros(n, dtype=np.int64)
        self._y = np.zeros(n, dtype=np.int64)
        self._dir = np.zeros(n, dtype=np.int64)
        self._carry_type = np.zeros(n, dtype=np.uint8)
        self._carry_color = np.zeros(n, dtype=np.uint8)
        self._steps = np.zeros(n, dtype=np.int64)
        self._max_steps = np.array([minigrid_max_steps(e) for e in env_ids], dtype=np.int64)
        self._limit = np.array(
            [episode_cutoff(int(m), episode_limit) for m in self._max_steps], dtype=np.int64
        )
        self._ball_ends = np.array([_PICKUP_BALL_ENDS in e for e in env_ids], dtype=bool)
        self._all = np.arange(n)
        self.changed_cells = np.zeros((0, 2), dtype=np.int64)

    # ------------------------------------------------------------------ levels
    def reset(self) -> np.ndarray:
        for i in range(self.num_envs):
            env = self.envs[i]
            if env is None:
                # seeded as minigrid's reset(seed=...) seeds its np_random (gymnasium.utils.seeding)
                self._rngs[i] = seeding.np_random(self._seeds[i])[0]
                self._next_level(i)
            else:
                env.reset(seed=self._seeds[i])
                self.read_minigrid_level(i, env)
        return self._obs

    def _next_level(self, i: int) -> None:
        """Slot i's next level: from its array generator, continuing its random generator (as
        minigrid's reset() without a seed), or from its minigrid environment's reset()."""
        env = self.envs[i]
        if env is not None:
            env.reset()
            self.read_minigrid_level(i, env)
            return
        layout = self._grid[i]
        layout[:, :] = self._pad
        self._x[i], self._y[i], self._dir[i] = generate(self._rngs[i], self._specs[i], layout)
        self._start_episode(i)

    def read_minigrid_level(self, i: int, env: gym.Env) -> None:
        """Put minigrid environment `env`'s current level (grid, agent) into slot i (the
        reference backend's _draw_episode, into the state arrays)."""
        grid = env.grid
        if env.carrying is not None:
            raise ValueError(f"{self.env_ids[i]}: levels that start carrying are not supported")
        layout = self._grid[i]
        draw_layout(grid, self._pad, layout)
        objects = layout[: grid.width, : grid.height, 0]
        if not _SUPPORTED[objects].all():
            found = set(np.unique(objects).tolist())
            names = sorted(IDX_TO_OBJECT[t] for t in found - SUPPORTED_OBJECTS)
            raise ValueError(f"{self.env_ids[i]}: objects {names} are not supported")
        self._x[i], self._y[i] = env.agent_pos
        self._dir[i] = env.agent_dir
        self._start_episode(i)

    def _start_episode(self, i: int) -> None:
        self._carry_type[i] = NOTHING
        self._steps[i] = 0
        self._obs[i] = self._grid[i]
        self._obs[i, self._x[i], self._y[i]] = (AGENT_OBJECT, AGENT_COLOR, self._dir[i])

    # ------------------------------------------------------------------ the dynamics
    @property
    def observations(self) -> np.ndarray:
        """Every environment's current observation, (num_envs, 25, 25, 3), updated in place."""
        return self._obs

    def step(
        self, actions: np.ndarray, env_ids: np.ndarray | None = None, observe: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step every environment, or only `env_ids` (then the returned arrays follow their order).
        observe=False skips copying the stepped rows out (the returned obs is None; the caller
        reads `observations`)."""
        ids = self._all if env_ids is None else np.asarray(env_ids, dtype=np.int64)
        count = len(ids)
        rewards = np.empty(count, dtype=np.float32)
        terminated = np.empty(count, dtype=bool)
        truncated = np.empty(count, dtype=bool)
        self.changed_cells = np.empty((count, 2), dtype=np.int64)
        step_batch(
            ids, np.asarray(actions, dtype=np.int64), self._grid, self._obs, self._x, self._y,
            self._dir, self._carry_type, self._carry_color, self._steps, self._limit,
            self._max_steps, self._ball_ends, rewards, terminated, truncated, self.changed_cells,
            GRID_SIZE,
        )  # fmt: skip
        obs = self._obs
        done = terminated | truncated
        if self.autoreset and done.any():
            for i in ids[done].tolist():
                self._next_level(i)  # continues the slot's own generator, as the reference
        if env_ids is None:
            return obs, rewards, terminated, truncated
        return (obs[ids] if observe else None), rewards, terminated, truncated

    def close(self) -> None:
        """Return the minigrid environments to the pool for the next batch."""
        for env_id, env in zip(self.env_ids, self.envs, strict=True):
            if env is not None:
                _POOL[env_id].append(env)
        self.envs = []
