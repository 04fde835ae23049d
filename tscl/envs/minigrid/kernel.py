"""One step of a batch of minigrid levels held as arrays, compiled with numba.

The dynamics of tscl/envs/minigrid/arrays.py (its docstring lists them), written as a loop over
the stepped environments: a step of the batch is then one call instead of some fifty numpy
operations, which is what bounded the evaluation's speed (one batch step cost about 130 us of
numpy calls even with a single live episode, and DoorKey-16x16 episodes last 2,560 steps).
Integer logic and the float64 reward 1 - 0.9 * step / max_steps only: the results are the
numpy formulation's bit for bit (tests/test_minigrid_arrays.py compares both with minigrid).
Lava is not handled: no task of the suite has any, and the arrays backend refuses a level with
an object it does not know.
"""

from __future__ import annotations

import numba
import numpy as np
from minigrid.core.constants import OBJECT_TO_IDX, STATE_TO_IDX

from tscl.envs.minigrid import encoding

# minigrid's encodings (numba reads these module globals as compile-time constants)
EMPTY, WALL, DOOR = OBJECT_TO_IDX["empty"], OBJECT_TO_IDX["wall"], OBJECT_TO_IDX["door"]
KEY, BALL, GOAL = OBJECT_TO_IDX["key"], OBJECT_TO_IDX["ball"], OBJECT_TO_IDX["goal"]
AGENT, AGENT_COLOR = encoding.AGENT_OBJECT, encoding.AGENT_COLOR
OPEN, CLOSED, LOCKED = STATE_TO_IDX["open"], STATE_TO_IDX["closed"], STATE_TO_IDX["locked"]
NOTHING = 0  # carried type when the agent carries nothing
LEFT, RIGHT, FORWARD, PICKUP, DROP, TOGGLE = range(6)  # minigrid's Actions, without "done"
DX = np.array(encoding.DX, dtype=np.int64)  # east, south, west, north
DY = np.array(encoding.DY, dtype=np.int64)


@numba.njit(cache=True, nogil=True)
def step_batch(
    ids, actions, grid, obs, x, y, direction, carry_type, carry_color, steps, limit, max_steps,
    ball_ends, rewards, terminated, truncated, changed, grid_size,
):  # fmt: skip
    """Step environments `ids` (actions[k] for ids[k]); write rewards, terminated, truncated and
    changed cells (old agent cell, and the new agent cell or the cell in front) at k."""
    for k in range(ids.shape[0]):
        i = ids[k]
        a = actions[k]
        ox, oy, d = x[i], y[i], direction[i]
        fx, fy = ox + DX[d], oy + DY[d]
        ftype, fcolor, fstate = grid[i, fx, fy, 0], grid[i, fx, fy, 1], grid[i, fx, fy, 2]
        steps[i] += 1
        success = False
        ended = False
        nx, ny = ox, oy
        if a == LEFT:
            direction[i] = (d + 3) % 4
        elif a == RIGHT:
            direction[i] = (d + 1) % 4
        elif a == FORWARD:
            if ftype == EMPTY or ftype == GOAL or (ftype == DOOR and fstate == OPEN):  # noqa: SIM109
                nx, ny = fx, fy
                x[i], y[i] = fx, fy
            if ftype == GOAL:
                success = ended = True
        elif a == PICKUP:
            if (ftype == KEY or ftype == BALL) and carry_type[i] == NOTHING:  # noqa: SIM109
                carry_type[i], carry_color[i] = ftype, fcolor
                grid[i, fx, fy, 0], grid[i, fx, fy, 1], grid[i, fx, fy, 2] = EMPTY, 0, 0
            if ball_ends[i] and carry_type[i] == BALL:
                success = ended = True
        elif a == DROP:
            if ftype == EMPTY and carry_type[i] != NOTHING:
                grid[i, fx, fy, 0], grid[i, fx, fy, 1], grid[i, fx, fy, 2] = (
                    carry_type[i], carry_color[i], 0,
                )  # fmt: skip
                carry_type[i] = NOTHING
        elif a == TOGGLE and ftype == DOOR:
            if fstate == LOCKED:
                if carry_type[i] == KEY and carry_color[i] == fcolor:
                    grid[i, fx, fy, 2] = OPEN
            else:
                grid[i, fx, fy, 2] = OPEN + CLOSED - fstate
        rewards[k] = 1.0 - 0.9 * (steps[i] / max_steps[i]) if success else 0.0
        terminated[k] = ended
        truncated[k] = steps[i] >= limit[i]
        for c in range(3):  # restore the old agent cell and the cell in front, draw the agent
            obs[i, ox, oy, c] = grid[i, ox, oy, c]
            obs[i, fx, fy, c] = grid[i, fx, fy, c]
        obs[i, nx, ny, 0], obs[i, nx, ny, 1], obs[i, nx, ny, 2] = AGENT, AGENT_COLOR, direction[i]
        changed[k, 0] = ox * grid_size + oy
        if a >= PICKUP:
            changed[k, 1] = fx * grid_size + fy
        else:
            changed[k, 1] = nx * grid_size + ny
