"""The thesis's MiniGrid tasks and their observation (thesis "State & Observations",
"Actions"): minigrid's fully observable grid encoding (object, color, state) per cell, padded to
25x25x3 so one network fits every task; the 6 actions left, right, forward, pickup, drop,
toggle. The reference backend's levels come from the minigrid package itself
(`make_minigrid_env`); the arrays backend builds the same ones (tscl/envs/minigrid/levels.py).
"""

from __future__ import annotations

from functools import cache
from itertools import chain

import gymnasium as gym
import minigrid  # noqa: F401  (registers the MiniGrid-* environments)
import numpy as np
from minigrid.core.constants import COLOR_TO_IDX, DIR_TO_VEC, OBJECT_TO_IDX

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
NUM_ACTIONS = 6  # left, right, forward, pickup, drop, toggle; minigrid's "done" (6) is dropped

EMPTY_CELL = (OBJECT_TO_IDX["empty"], 0, 0)
# the agent's encoding (object, color; its state is its direction)
AGENT_OBJECT, AGENT_COLOR = OBJECT_TO_IDX["agent"], COLOR_TO_IDX["red"]
# minigrid's DIR_TO_VEC as plain ints: direction 0 east, 1 south, 2 west, 3 north
DX = tuple(int(v[0]) for v in DIR_TO_VEC)
DY = tuple(int(v[1]) for v in DIR_TO_VEC)


def _skip_partial_view() -> None:
    return None


def draw_layout(grid, pad: np.ndarray, layout: np.ndarray) -> None:
    """Write minigrid `grid`'s encoding (FullyObsWrapper's image without the agent) into the
    (25, 25, 3) `layout`, padded with `pad` beyond the grid."""
    width, height = grid.width, grid.height
    # one list of codes and one array write: half the cost of a numpy write per object
    codes = [EMPTY_CELL if obj is None else obj.encode() for obj in grid.grid]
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


@cache
def minigrid_max_steps(env_id: str) -> int:
    """Environment `env_id`'s own episode limit (minigrid's `max_steps`), read once from a
    constructed instance: the one definition both backends and the suite use."""
    return int(make_minigrid_env(env_id).max_steps)
