"""The `minigrid` backend, the reference: minigrid's own environments, with an incremental
fully observable observation path.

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

import numpy as np

from tscl.envs.minigrid.encoding import (
    AGENT_COLOR,
    AGENT_OBJECT,
    DX,
    DY,
    EMPTY_CELL,
    GRID_SIZE,
    THESIS_PAD_VALUE,
    draw_layout,
    make_minigrid_env,
)
from tscl.envs.suite import episode_cutoff

_GRID_CHANGING_ACTIONS = 3  # actions >= 3 (pickup, drop, toggle) may change the cell in front
_OBS_SIZE = GRID_SIZE * GRID_SIZE * 3
_EMPTY_BYTES = bytes(EMPTY_CELL)
_AGENT_BYTES = tuple(bytes((AGENT_OBJECT, AGENT_COLOR, d)) for d in range(4))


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
        self.changed_cells = np.zeros((0, 2), dtype=np.int64)  # set by every step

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
        self._obs[i, x, y] = (AGENT_OBJECT, AGENT_COLOR, env.agent_dir)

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
                front_x, front_y = old_x + DX[direction], old_y + DY[direction]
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
