"""The thesis's 18 MiniGrid tasks, with an incremental fully observable observation path.

Thesis "State & Observations": the student sees minigrid's fully observable grid encoding
(object, color, state) per cell, i.e. exactly what `minigrid.wrappers.FullyObsWrapper` returns,
padded to 25x25x3 so one network fits every task. Thesis "Actions": the 6 actions left, right,
forward, pickup, drop, toggle (minigrid's 7th, "done", is not offered). Thesis "Rewards":
minigrid's own 1 - 0.9 * step_count / max_steps on success, unchanged.

Why not FullyObsWrapper itself: minigrid builds the agent's egocentric partial view on every
step even when nobody reads it, and FullyObsWrapper then encodes the whole grid cell by cell in
Python; together that is over 95% of a step (docs/design.md, "Measured facts"). Here the
partial view is skipped and the padded encoding lives in the batch buffer: it is built once per
episode and afterwards only the cells a step can change are rewritten (the agent's old and new
cell, and the cell in front of the agent after pickup, drop or toggle, the only actions that
modify the grid in these 18 tasks). tests/test_minigrid_suite.py proves the result equals
FullyObsWrapper plus padding element for element on every task.
"""

from __future__ import annotations

from collections.abc import Sequence
from itertools import chain

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid-* environments)
import numpy as np
from minigrid.core.constants import COLOR_TO_IDX, DIR_TO_VEC, OBJECT_TO_IDX

from tscl.envs.suite import SuiteDefaults, episode_cutoff

# Thesis name -> minigrid environment id (tab:miniGridEnvironments).
# MultiRoom-N4-S5 maps to "-v1": in minigrid >= 2 the "-v0" id is kept for backward compatibility
# but builds 6 rooms; "-v1" builds the 4 rooms of size <= 5 that the name (and the thesis's
# gym-minigrid) means. MultiRoom-N6-S10 is minigrid's "MultiRoom-N6-v0" (6 rooms, size <= 10).
# The Empty-NxN tasks are minigrid's fixed-start "Empty-NxN-v0" ids, the ones the thesis names.
MINIGRID_TASKS: dict[str, str] = {
    "Empty-5x5": "MiniGrid-Empty-5x5-v0",
    "Empty-6x6": "MiniGrid-Empty-6x6-v0",
    "Empty-8x8": "MiniGrid-Empty-8x8-v0",
    "Empty-16x16": "MiniGrid-Empty-16x16-v0",
    "FourRooms": "MiniGrid-FourRooms-v0",
    "DoorKey-5x5": "MiniGrid-DoorKey-5x5-v0",
    "DoorKey-6x6": "MiniGrid-DoorKey-6x6-v0",
    "DoorKey-8x8": "MiniGrid-DoorKey-8x8-v0",
    "DoorKey-16x16": "MiniGrid-DoorKey-16x16-v0",
    "MultiRoom-N2-S4": "MiniGrid-MultiRoom-N2-S4-v0",
    "MultiRoom-N4-S5": "MiniGrid-MultiRoom-N4-S5-v1",
    "MultiRoom-N6-S10": "MiniGrid-MultiRoom-N6-v0",
    "KeyCorridor-S3R1": "MiniGrid-KeyCorridorS3R1-v0",
    "KeyCorridor-S3R2": "MiniGrid-KeyCorridorS3R2-v0",
    "KeyCorridor-S3R3": "MiniGrid-KeyCorridorS3R3-v0",
    "KeyCorridor-S4R3": "MiniGrid-KeyCorridorS4R3-v0",
    "KeyCorridor-S5R3": "MiniGrid-KeyCorridorS5R3-v0",
    "KeyCorridor-S6R3": "MiniGrid-KeyCorridorS6R3-v0",
}

GRID_SIZE = 25  # the thesis pads every task to 25x25 (MultiRoom-N6-S10 is 25x25 itself)
# Thesis "State & Observations": padding (1, 0, 0), "equivalent to a wall". Note that in
# minigrid's OBJECT_TO_IDX, 1 is "empty" and a wall encodes as (2, 5, 0); we keep the thesis's
# literal value (it is what its students saw) and make it a parameter of the suite.
THESIS_PAD_VALUE = (1, 0, 0)
BACKENDS = ("arrays", "minigrid")  # the default first
NUM_ACTIONS = 6  # left, right, forward, pickup, drop, toggle; minigrid's "done" (6) is dropped

_EMPTY = (OBJECT_TO_IDX["empty"], 0, 0)
_AGENT_OBJ, _AGENT_COLOR = OBJECT_TO_IDX["agent"], COLOR_TO_IDX["red"]
_GRID_CHANGING_ACTIONS = 3  # actions >= 3 (pickup, drop, toggle) may change the cell in front
# minigrid's DIR_TO_VEC as plain ints: direction 0 east, 1 south, 2 west, 3 north
_OBS_SIZE = GRID_SIZE * GRID_SIZE * 3
_EMPTY_BYTES = bytes(_EMPTY)
_AGENT_BYTES = tuple(bytes((_AGENT_OBJ, _AGENT_COLOR, d)) for d in range(4))
_DX = tuple(int(v[0]) for v in DIR_TO_VEC)
_DY = tuple(int(v[1]) for v in DIR_TO_VEC)


def _skip_partial_view() -> None:
    return None


def draw_layout(grid, pad: np.ndarray, layout: np.ndarray) -> None:
    """Write minigrid `grid`'s encoding (FullyObsWrapper's image without the agent) into the
    (25, 25, 3) `layout`, padded with `pad` beyond the grid."""
    width, height = grid.width, grid.height
    # one list of codes and one array write: half the cost of a numpy write per object
    codes = [_EMPTY if obj is None else obj.encode() for obj in grid.grid]
    cells = np.fromiter(chain.from_iterable(codes), np.uint8, 3 * width * height)
    layout[:, :] = pad
    layout[:width, :height] = cells.reshape(height, width, 3).transpose(1, 0, 2)


def make_minigrid_env(env_id: str) -> gym.Env:
    """The bare minigrid environment (no gymnasium checker wrappers), partial view disabled.

    MiniGridEnv.step/reset call `self.gen_obs()` to build the egocentric view; shadowing it on the
    instance skips that work without touching the dynamics or the random number stream.
    """
    env = gym.make(env_id).unwrapped
    env.gen_obs = _skip_partial_view
    return env


class MiniGridVecEnv:
    """A batch of minigrid environments writing observations straight into one buffer.

    `_background[i]` is env i's padded grid encoding without the agent; `_obs[i]` is the same
    with the agent drawn in, i.e. FullyObsWrapper's observation plus padding.

    After a step, `changed_cells` (one row per stepped environment, two flat cell indices
    x * 25 + y) names every cell whose observation may differ from the previous one, for the
    environments whose episode did not end (tscl/rl/eval_policy.py updates the MLP's first layer
    from them).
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
        self.num_envs = len(env_ids)
        # False (evaluation): an ended episode is not followed by a new level
        self.autoreset = autoreset
        # > 0: truncate an episode after that many steps (minigrid's reward, which counts
        # steps against the task's own max_steps, is unchanged)
        self.episode_limit = episode_limit
        self.envs = [make_minigrid_env(env_id) for env_id in env_ids]
        self._seeds = [int(s) for s in seeds]
        self._pad = np.array(pad_value, dtype=np.uint8)
        # The batch buffer and each env's background are bytearrays with numpy views on them:
        # the per-step writes of 3 bytes go through bytearray slices, several times cheaper
        # than numpy item assignment in this loop; readers see the numpy views.
        self._obs_bytes = bytearray(self.num_envs * _OBS_SIZE)
        self._background_bytes = bytearray(self.num_envs * _OBS_SIZE)
        shape = (self.num_envs, GRID_SIZE, GRID_SIZE, 3)
        self._obs = np.frombuffer(self._obs_bytes, dtype=np.uint8).reshape(shape)
        self._background = np.frombuffer(self._background_bytes, dtype=np.uint8).reshape(shape)
        self._rewards = np.zeros(self.num_envs, dtype=np.float32)
        self._terminated = np.zeros(self.num_envs, dtype=bool)
        self._truncated = np.zeros(self.num_envs, dtype=bool)

    def reset(self) -> np.ndarray:
        for i, env in enumerate(self.envs):
            env.reset(seed=self._seeds[i])
            self._draw_episode(i)
        return self._obs

    def _draw_episode(self, i: int) -> None:
        env, background = self.envs[i], self._background[i]
        draw_layout(env.grid, self._pad, background)
        self._obs[i] = background
        x, y = env.agent_pos
        self._obs[i, x, y] = (_AGENT_OBJ, _AGENT_COLOR, env.agent_dir)

    @property
    def observations(self) -> np.ndarray:
        """Every environment's current observation, (num_envs, 25, 25, 3), updated in place."""
        return self._obs

    def step(
        self, actions: np.ndarray, env_ids: np.ndarray | None = None, observe: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step every environment, or only `env_ids` (then the returned arrays follow their order).
        observe=False: the returned obs is None (the caller reads `observations`)."""
        ids = range(self.num_envs) if env_ids is None else env_ids.tolist()
        count = self.num_envs if env_ids is None else len(ids)
        rewards, terminated, truncated = [0.0] * count, [False] * count, [False] * count
        changed = [0] * (2 * count)
        obs, background = self._obs_bytes, self._background_bytes
        for slot, (i, action) in enumerate(zip(ids, actions.tolist(), strict=True)):
            env = self.envs[i]
            old_x, old_y = env.agent_pos
            direction = env.agent_dir
            _, reward, term, trunc, _ = env.step(action)
            if env.step_count >= episode_cutoff(env.max_steps, self.episode_limit):
                trunc = True  # minigrid truncates at its own limit itself; this adds the job's
            if term or trunc:
                rewards[slot], terminated[slot], truncated[slot] = reward, term, trunc
                if self.autoreset:
                    env.reset()  # continues the env's own generator: deterministic per env
                    self._draw_episode(i)
                continue
            base = i * _OBS_SIZE
            x, y = env.agent_pos
            changed[2 * slot] = old_x * GRID_SIZE + old_y
            changed[2 * slot + 1] = x * GRID_SIZE + y
            if action >= _GRID_CHANGING_ACTIONS:
                # the cell in front of the agent before the action (env.front_pos, without numpy)
                front_x, front_y = old_x + _DX[direction], old_y + _DY[direction]
                cell = env.grid.get(front_x, front_y)
                at = base + (front_x * GRID_SIZE + front_y) * 3
                obs[at : at + 3] = background[at : at + 3] = (
                    _EMPTY_BYTES if cell is None else bytes(cell.encode())
                )
                changed[2 * slot + 1] = front_x * GRID_SIZE + front_y  # the agent did not move
            at = base + (old_x * GRID_SIZE + old_y) * 3
            obs[at : at + 3] = background[at : at + 3]
            at = base + (x * GRID_SIZE + y) * 3
            obs[at : at + 3] = _AGENT_BYTES[env.agent_dir]
        self._rewards[:count] = rewards
        self._terminated[:count] = terminated
        self._truncated[:count] = truncated
        self.changed_cells = np.array(changed, dtype=np.int64).reshape(count, 2)
        if env_ids is None:
            return self._obs, self._rewards, self._terminated, self._truncated
        return (
            self._obs[env_ids] if observe else None,
            self._rewards[:count].copy(),
            self._terminated[:count].copy(),
            self._truncated[:count].copy(),
        )

    def close(self) -> None:
        """Nothing to release: minigrid environments are plain Python objects."""


class MiniGridSuite(SuiteDefaults):
    """The `minigrid` suite: the thesis's 18 tasks, 25x25x3 observations, 6 actions.

    backend "arrays" (the default) steps minigrid's levels as arrays (tscl/envs/minigrid_arrays.py);
    "minigrid" steps minigrid's own environments (MiniGridVecEnv above), the reference. Both give
    the same observations, rewards and episode ends, so a job's rows do not depend on the
    backend and the backend is not part of a minigrid job's id.
    """

    name = "minigrid"
    tasks: tuple[str, ...] = tuple(MINIGRID_TASKS)
    obs_shape = (GRID_SIZE, GRID_SIZE, 3)
    num_actions = NUM_ACTIONS

    def __init__(
        self,
        pad_value: tuple[int, int, int] = THESIS_PAD_VALUE,
        episode_limit: int = 0,
        backend: str = "arrays",
    ):
        if backend not in BACKENDS:
            raise ValueError(f"unknown minigrid backend {backend!r}; valid: {', '.join(BACKENDS)}")
        self.pad_value = pad_value
        self.episode_limit = episode_limit
        self.backend = backend
        self._max_steps: dict[str, int] = {}

    def env_id(self, task: str) -> str:
        from tscl.envs.suite import check_task

        check_task(self, task)
        return MINIGRID_TASKS[task]

    def make_vec(
        self, tasks: Sequence[str], seeds: Sequence[int], autoreset: bool = True
    ) -> MiniGridVecEnv:
        env_ids = [self.env_id(t) for t in tasks]
        if self.backend == "arrays":
            from tscl.envs.minigrid_arrays import ArrayMiniGridVecEnv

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
            observations[k, x, y] = (_AGENT_OBJ, _AGENT_COLOR, direction)
        env.close()
        return cells, observations, (grid.width, grid.height)

    def max_steps(self, task: str) -> int:
        if task not in self._max_steps:
            self._max_steps[task] = int(make_minigrid_env(self.env_id(task)).max_steps)
        limit = self._max_steps[task]
        return episode_cutoff(limit, self.episode_limit)
