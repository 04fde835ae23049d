"""The `numpy` backend of the minigrid suite: minigrid's levels, stepped as array code.

Levels come from minigrid itself: each slot keeps a minigrid environment whose `reset` (with the
same seed, and afterwards continuing its own generator, exactly as in the reference backend)
builds the level; the level is then read into arrays and every step of the whole batch runs as
a few numpy operations on them. The grid's own encoding (object, color, state per cell, padded
to 25x25) *is* the state, so the observation is that array with the agent drawn in.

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

Why numpy (not numba or torch): the batches are 40 to 1,800 environments, where the cost of a
step is the number of array operations, not their size; numpy's per-call overhead is the lowest
of the three, it needs no compile step in every worker process (numba's first call costs
seconds), and it is already a dependency. tests/test_minigrid_arrays.py holds it to the
reference backend (tscl/envs/minigrid_suite.py) observation for observation on all 18 tasks,
and scripts/minigrid_parity.py runs the long random-action check.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Sequence

import gymnasium as gym
import numpy as np
from minigrid.core.constants import OBJECT_TO_IDX

from tscl.envs.minigrid_suite import (
    _AGENT_COLOR,
    _AGENT_OBJ,
    _DX,
    _DY,
    _EMPTY,
    GRID_SIZE,
    THESIS_PAD_VALUE,
    make_minigrid_env,
)

EMPTY, WALL, DOOR = OBJECT_TO_IDX["empty"], OBJECT_TO_IDX["wall"], OBJECT_TO_IDX["door"]
KEY, BALL, GOAL = OBJECT_TO_IDX["key"], OBJECT_TO_IDX["ball"], OBJECT_TO_IDX["goal"]
LAVA = OBJECT_TO_IDX["lava"]
OPEN, CLOSED, LOCKED = 0, 1, 2  # minigrid's door states
NOTHING = 0  # carried type when the agent carries nothing
BACKEND_NAME = "numpy"
SUPPORTED_OBJECTS = frozenset((EMPTY, WALL, DOOR, KEY, BALL, GOAL))
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE = range(6)
DX, DY = np.array(_DX), np.array(_DY)
# KeyCorridor tasks end with success when the agent picks up the ball (minigrid's
# KeyCorridorEnv.step compares the carried object with the level's one ball).
_PICKUP_BALL_ENDS = "KeyCorridor"

# Reset-only minigrid environments, kept per environment id between batches: constructing one
# costs about 190 us (a third of a second per thesis-scale evaluation), and `reset(seed=...)`
# re-seeds it completely, so a reused one builds exactly the level a new one would.
_POOL: dict[str, list[gym.Env]] = defaultdict(list)


def _borrow(env_id: str) -> gym.Env:
    return _POOL[env_id].pop() if _POOL[env_id] else make_minigrid_env(env_id)


class ArrayMiniGridVecEnv:
    """A batch of minigrid levels stepped together as arrays (same interface and results as
    tscl.envs.minigrid_suite.MiniGridVecEnv, including `changed_cells`).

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
        self.envs = [_borrow(env_id) for env_id in env_ids]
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
        self._max_steps = np.array([env.max_steps for env in self.envs], dtype=np.int64)
        self._limit = (
            np.minimum(self._max_steps, episode_limit) if episode_limit else self._max_steps
        )
        self._ball_ends = np.array([_PICKUP_BALL_ENDS in e for e in env_ids], dtype=bool)
        self._all = np.arange(n)
        self.changed_cells = np.zeros((0, 2), dtype=np.int64)

    # ------------------------------------------------------------------ levels from minigrid
    def reset(self) -> np.ndarray:
        for i, env in enumerate(self.envs):
            env.reset(seed=self._seeds[i])
            self._load_level(i)
        return self._obs

    def _load_level(self, i: int) -> None:
        """Read env i's freshly generated level into the arrays (the reference backend's
        _draw_episode, into the state arrays)."""
        env, grid = self.envs[i], self.envs[i].grid
        if env.carrying is not None:
            raise ValueError(f"{self.env_ids[i]}: levels that start carrying are not supported")
        layout = self._grid[i]
        layout[:, :] = self._pad
        layout[: grid.width, : grid.height] = _EMPTY
        width = grid.width
        for k, obj in enumerate(grid.grid):
            if obj is not None:
                code = obj.encode()
                if code[0] not in SUPPORTED_OBJECTS:
                    raise ValueError(f"{self.env_ids[i]}: object {obj.type!r} is not supported")
                layout[k % width, k // width] = code
        self._x[i], self._y[i] = env.agent_pos
        self._dir[i] = env.agent_dir
        self._carry_type[i] = NOTHING
        self._steps[i] = 0
        self._obs[i] = layout
        self._obs[i, self._x[i], self._y[i]] = (_AGENT_OBJ, _AGENT_COLOR, self._dir[i])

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
        a = np.asarray(actions, dtype=np.int64)
        grid = self._grid
        x, y, direction = self._x[ids], self._y[ids], self._dir[ids]
        fx, fy = x + DX[direction], y + DY[direction]
        front = grid[ids, fx, fy]  # (m, 3): type, color, state of the cell in front
        ftype, fcolor, fstate = front[:, 0], front[:, 1], front[:, 2]
        steps = self._steps[ids] + 1
        self._steps[ids] = steps
        carry = self._carry_type[ids]

        # turns
        turn = np.where(a == LEFT, -1, np.where(a == RIGHT, 1, 0))
        self._dir[ids] = (direction + turn) % 4
        # forward
        forward = a == FORWARD
        passable = (ftype == EMPTY) | (ftype == GOAL) | ((ftype == DOOR) & (fstate == OPEN))
        move = forward & passable
        new_x, new_y = np.where(move, fx, x), np.where(move, fy, y)
        self._x[ids], self._y[ids] = new_x, new_y
        terminated = forward & ((ftype == GOAL) | (ftype == LAVA))
        success = forward & (ftype == GOAL)
        # pickup
        pickup = (a == PICKUP) & ((ftype == KEY) | (ftype == BALL)) & (carry == NOTHING)
        # drop
        drop = (a == DROP) & (ftype == EMPTY) & (carry != NOTHING)
        # toggle (doors only: the other objects of these tasks ignore it)
        door = (a == TOGGLE) & (ftype == DOOR)
        unlock = door & (fstate == LOCKED) & (carry == KEY) & (self._carry_color[ids] == fcolor)
        flip = door & (fstate != LOCKED)
        new_state = np.where(unlock, OPEN, np.where(flip, OPEN + CLOSED - fstate, fstate))

        edit = pickup | drop | unlock | flip
        if edit.any():
            rows, ex, ey = ids[edit], fx[edit], fy[edit]
            cells = front[edit].copy()
            p, d = pickup[edit], drop[edit]
            self._carry_type[rows[p]] = cells[p, 0]
            self._carry_color[rows[p]] = cells[p, 1]
            cells[p] = _EMPTY
            cells[d, 0] = self._carry_type[rows[d]]
            cells[d, 1] = self._carry_color[rows[d]]
            cells[d, 2] = 0
            self._carry_type[rows[d]] = NOTHING
            cells[~(p | d), 2] = new_state[edit][~(p | d)]
            grid[rows, ex, ey] = cells
        ball_taken = (a == PICKUP) & self._ball_ends[ids] & (self._carry_type[ids] == BALL)
        success |= ball_taken
        terminated |= ball_taken

        max_steps = self._max_steps[ids]
        rewards = np.where(success, 1 - 0.9 * (steps / max_steps), 0.0).astype(np.float32)
        truncated = steps >= self._limit[ids]

        # the observation: restore the old agent cell and the cell in front, draw the agent
        obs = self._obs
        obs[ids, x, y] = grid[ids, x, y]
        obs[ids, fx, fy] = grid[ids, fx, fy]
        agent = np.empty((len(ids), 3), dtype=np.uint8)
        agent[:, 0], agent[:, 1], agent[:, 2] = _AGENT_OBJ, _AGENT_COLOR, self._dir[ids]
        obs[ids, new_x, new_y] = agent
        cell_old = x * GRID_SIZE + y
        cell_new = np.where(a >= PICKUP, fx * GRID_SIZE + fy, new_x * GRID_SIZE + new_y)
        self.changed_cells = np.stack([cell_old, cell_new], axis=1)

        done = terminated | truncated
        if self.autoreset and done.any():
            for i in ids[done].tolist():
                self.envs[i].reset()  # continues the env's own generator, as the reference
                self._load_level(i)
        if env_ids is None:
            return obs, rewards, terminated, truncated
        return (obs[ids] if observe else None), rewards, terminated, truncated

    def close(self) -> None:
        """Return the minigrid environments to the pool for the next batch."""
        for env_id, env in zip(self.env_ids, self.envs, strict=True):
            _POOL[env_id].append(env)
        self.envs = []
