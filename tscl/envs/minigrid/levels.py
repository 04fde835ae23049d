"""minigrid's level generators written over arrays: the same levels from the same seeds, without
building minigrid's Python objects.

A thesis-scale evaluation builds 1,800 levels (100 per task); minigrid's own `reset` builds each
one as a grid of Python objects, drawing its random numbers one Python call at a time (110 to
140 draws per KeyCorridor level, 245 per MultiRoom-N6 level, measured over 200 seeds): about
0.4 s of a 2 s CMDP step went into level generation, 0.05 s here. Here each generator family of the suite (minigrid 3.x's EmptyEnv, FourRoomsEnv,
DoorKeyEnv, MultiRoomEnv and KeyCorridorEnv with its RoomGrid base) is a numba-compiled
function that writes the level's encoding straight into the (25, 25, 3) layout of the arrays
backend. Each one consumes minigrid's random stream exactly as minigrid does: the same
`Generator.integers(low, high)` calls, with the same bounds, in the same order (numba's
`Generator.integers` is numpy's algorithm on the same bit generator state, so the generator a
level leaves behind is the one minigrid's `reset` leaves behind and the next episode's level
matches as well). tests/test_minigrid_levels.py holds every task to minigrid's own generator
over thousands of seeds: layout, agent position and direction, and the generator's state after.

Only what the suite's environments use is written (walls, doors, keys, balls, goals; minigrid's
`place_obj`, `place_agent`, RoomGrid's rooms, `add_door`, `add_object`, `remove_wall`,
`connect_all`); `level_spec` returns None for anything else and the arrays backend then reads
minigrid's own level instead (tscl/envs/minigrid/arrays.py).
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import numba
import numpy as np
from minigrid.core.constants import COLOR_NAMES, COLOR_TO_IDX

from tscl.envs.minigrid.encoding import DX as _DX
from tscl.envs.minigrid.encoding import DY as _DY
from tscl.envs.minigrid.encoding import make_minigrid_env
from tscl.envs.minigrid.kernel import BALL, CLOSED, DOOR, EMPTY, GOAL, KEY, LOCKED, WALL

# minigrid's colours in the order its `_rand_color` and `_rand_elem(COLOR_NAMES)` index them
# (COLOR_NAMES is sorted by name), as encoding indices
COLOR_OF_NAME = np.array([COLOR_TO_IDX[name] for name in COLOR_NAMES], dtype=np.uint8)
YELLOW, GREEN, GREY = COLOR_TO_IDX["yellow"], COLOR_TO_IDX["green"], COLOR_TO_IDX["grey"]
DX = np.array(_DX, dtype=np.int64)
DY = np.array(_DY, dtype=np.int64)
NO_LIMIT = -1  # place_obj's max_tries=math.inf

EMPTY_ROOM, FOUR_ROOMS, DOOR_KEY, MULTI_ROOM, KEY_CORRIDOR = range(5)


@dataclass(frozen=True)
class LevelSpec:
    """Which generator builds an environment's levels, and its integer parameters."""

    kind: int
    width: int
    height: int
    params: tuple[int, ...] = ()


@cache
def level_spec(env_id: str) -> LevelSpec | None:
    """The array generator of minigrid environment `env_id`, or None when it has none here.

    Read from the environment's own constructed instance, so a registered variant (another
    size, another number of rows) gets its own parameters; the classes are matched exactly, so
    a subclass with its own `_gen_grid` (BabyAI's KeyCorridor, for one) is never mistaken.
    """
    from minigrid.envs.doorkey import DoorKeyEnv
    from minigrid.envs.empty import EmptyEnv
    from minigrid.envs.fourrooms import FourRoomsEnv
    from minigrid.envs.keycorridor import KeyCorridorEnv
    from minigrid.envs.multiroom import MultiRoomEnv

    env = make_minigrid_env(env_id)
    kind = type(env)

    def spec(kind: int, *params: int) -> LevelSpec:
        return LevelSpec(kind, env.width, env.height, params)

    if kind is EmptyEnv:
        start = env.agent_start_pos
        if start is None:
            return spec(EMPTY_ROOM, -1, -1, 0)
        return spec(EMPTY_ROOM, int(start[0]), int(start[1]), int(env.agent_start_dir))
    if kind is FourRoomsEnv:
        if env._agent_default_pos is not None or env._goal_default_pos is not None:
            return None
        return spec(FOUR_ROOMS)
    if kind is DoorKeyEnv:
        return spec(DOOR_KEY)
    if kind is MultiRoomEnv:
        return spec(MULTI_ROOM, env.minNumRooms, env.maxNumRooms, env.maxRoomSize)
    if kind is KeyCorridorEnv and env.obj_type == "ball":
        return spec(KEY_CORRIDOR, env.room_size, env.num_rows, env.num_cols)
    return None


def generate(rng: np.random.Generator, spec: LevelSpec, layout: np.ndarray) -> tuple[int, int, int]:
    """Build the next level of `spec` from `rng` into `layout` (its width x height corner; the
    rest is left as it is): the agent's (x, y, direction). `rng` advances as minigrid's
    `np_random` does in `reset`."""
    p = spec.params
    if spec.kind == EMPTY_ROOM:
        return _empty(rng, layout, spec.width, spec.height, p[0], p[1], p[2])
    if spec.kind == FOUR_ROOMS:
        return _four_rooms(rng, layout, spec.width, spec.height)
    if spec.kind == DOOR_KEY:
        return _door_key(rng, layout, spec.width, spec.height)
    if spec.kind == MULTI_ROOM:
        return _multi_room(rng, layout, spec.width, spec.height, p[0], p[1], p[2])
    return _key_corridor(rng, layout, spec.width, spec.height, p[0], p[1], p[2])


# ---------------------------------------------------------------------------- minigrid's grid
@numba.njit(cache=True, nogil=True)
def _clear(layout, width, height):
    for x in range(width):
        for y in range(height):
            layout[x, y, 0], layout[x, y, 1], layout[x, y, 2] = EMPTY, 0, 0


@numba.njit(cache=True, nogil=True)
def _put(layout, x, y, obj, color, state):
    layout[x, y, 0], layout[x, y, 1], layout[x, y, 2] = obj, color, state


@numba.njit(cache=True, nogil=True)
def _wall_rect(layout, x, y, w, h):
    """Grid.wall_rect: its two horizontal walls, then its two vertical ones."""
    for i in range(w):
        _put(layout, x + i, y, WALL, GREY, 0)
    for i in range(w):
        _put(layout, x + i, y + h - 1, WALL, GREY, 0)
    for j in range(h):
        _put(layout, x, y + j, WALL, GREY, 0)
    for j in range(h):
        _put(layout, x + w - 1, y + j, WALL, GREY, 0)


@numba.njit(cache=True, nogil=True)
def _place(rng, layout, width, height, top_x, top_y, size_x, size_y, agent_x, agent_y,
           near_x, near_y, max_tries):  # fmt: skip
    """MiniGridEnv.place_obj: draw x then y until the cell is empty and not the agent's; with
    near_x >= 0, also reject cells closer than 2 (Manhattan) to (near_x, near_y) (RoomGrid's
    reject_next_to). The cell (x, y)."""
    top_x, top_y = max(top_x, 0), max(top_y, 0)
    tries = 0
    while True:
        if max_tries != NO_LIMIT and tries > max_tries:
            raise RecursionError("rejection sampling failed in place_obj")
        tries += 1
        x = rng.integers(top_x, min(top_x + size_x, width))
        y = rng.integers(top_y, min(top_y + size_y, height))
        if layout[x, y, 0] != EMPTY:
            continue
        if x == agent_x and y == agent_y:
            continue
        if near_x >= 0 and abs(near_x - x) + abs(near_y - y) < 2:
            continue
        return x, y


@numba.njit(cache=True, nogil=True)
def _place_agent(rng, layout, width, height, top_x, top_y, size_x, size_y, max_tries):
    """MiniGridEnv.place_agent with a random direction: (x, y, direction)."""
    x, y = _place(rng, layout, width, height, top_x, top_y, size_x, size_y, -1, -1, -1, -1,
                  max_tries)  # fmt: skip
    return x, y, rng.integers(0, 4)


# ---------------------------------------------------------------------------- the generators
@numba.njit(cache=True, nogil=True)
def _empty(rng, layout, width, height, start_x, start_y, start_dir):
    """EmptyEnv: a walled room, the goal in the far corner, the agent at its start or placed."""
    _clear(layout, width, height)
    _wall_rect(layout, 0, 0, width, height)
    _put(layout, width - 2, height - 2, GOAL, GREEN, 0)
    if start_x >= 0:
        return start_x, start_y, start_dir
    return _place_agent(rng, layout, width, height, 0, 0, width, height, NO_LIMIT)


@numba.njit(cache=True, nogil=True)
def _four_rooms(rng, layout, width, height):
    """FourRoomsEnv: four rooms with one gap in each inner wall; agent, then goal, anywhere."""
    _clear(layout, width, height)
    for x in range(width):
        _put(layout, x, 0, WALL, GREY, 0)
    for x in range(width):
        _put(layout, x, height - 1, WALL, GREY, 0)
    for y in range(height):
        _put(layout, 0, y, WALL, GREY, 0)
    for y in range(height):
        _put(layout, width - 1, y, WALL, GREY, 0)
    room_w, room_h = width // 2, height // 2
    for j in range(2):
        for i in range(2):
            x_left, y_top = i * room_w, j * room_h
            x_right, y_bottom = x_left + room_w, y_top + room_h
            if i + 1 < 2:
                for k in range(room_h):
                    _put(layout, x_right, y_top + k, WALL, GREY, 0)
                _put(layout, x_right, rng.integers(y_top + 1, y_bottom), EMPTY, 0, 0)
            if j + 1 < 2:
                for k in range(room_w):
                    _put(layout, x_left + k, y_bottom, WALL, GREY, 0)
                _put(layout, rng.integers(x_left + 1, x_right), y_bottom, EMPTY, 0, 0)
    x, y, direction = _place_agent(rng, layout, width, height, 0, 0, width, height, NO_LIMIT)
    goal_x, goal_y = _place(rng, layout, width, height, 0, 0, width, height, x, y, -1, -1,
                            NO_LIMIT)  # fmt: skip
    _put(layout, goal_x, goal_y, GOAL, GREEN, 0)
    return x, y, direction


@numba.njit(cache=True, nogil=True)
def _door_key(rng, layout, width, height):
    """DoorKeyEnv: a wall splits the room; a locked yellow door in it, its key on the agent's side."""
    _clear(layout, width, height)
    _wall_rect(layout, 0, 0, width, height)
    _put(layout, width - 2, height - 2, GOAL, GREEN, 0)
    split = rng.integers(2, width - 2)
    for y in range(height):
        _put(layout, split, y, WALL, GREY, 0)
    x, y, direction = _place_agent(rng, layout, width, height, 0, 0, split, height, NO_LIMIT)
    door = rng.integers(1, height - 2)
    _put(layout, split, door, DOOR, YELLOW, LOCKED)
    key_x, key_y = _place(rng, layout, width, height, 0, 0, split, height, x, y, -1, -1,
                          NO_LIMIT)  # fmt: skip
    _put(layout, key_x, key_y, KEY, YELLOW, 0)
    return x, y, direction


@numba.njit(cache=True, nogil=True)
def _try_room(rng, rooms, count, min_size, max_size, entry_wall, entry_x, entry_y, width,
              height):  # fmt: skip
    """The first half of MultiRoomEnv._placeRoom: draw a room entered through (entry_x,
    entry_y) on its wall `entry_wall` and append it to rooms[:count] (rows: top x, top y, size
    x, size y, entry x, entry y) unless it leaves the grid or meets an earlier room; (placed?,
    the new count)."""
    size_x = rng.integers(min_size, max_size + 1)
    size_y = rng.integers(min_size, max_size + 1)
    if count == 0:
        top_x, top_y = entry_x, entry_y
    elif entry_wall == 0:
        top_x = entry_x - size_x + 1
        top_y = rng.integers(entry_y - size_y + 2, entry_y)
    elif entry_wall == 1:
        top_x = rng.integers(entry_x - size_x + 2, entry_x)
        top_y = entry_y - size_y + 1
    elif entry_wall == 2:
        top_x = entry_x
        top_y = rng.integers(entry_y - size_y + 2, entry_y)
    else:
        top_x = rng.integers(entry_x - size_x + 2, entry_x)
        top_y = entry_y
    if top_x < 0 or top_y < 0:
        return False, count
    if top_x + size_x > width or top_y + size_y >= height:
        return False, count
    for k in range(count - 1):  # every room but the one this room's door leads from
        other_x, other_y, other_w, other_h = rooms[k, 0], rooms[k, 1], rooms[k, 2], rooms[k, 3]
        apart = (
            top_x + size_x < other_x
            or other_x + other_w <= top_x
            or top_y + size_y < other_y
            or other_y + other_h <= top_y
        )
        if not apart:
            return False, count
    rooms[count, 0], rooms[count, 1], rooms[count, 2], rooms[count, 3] = (
        top_x,
        top_y,
        size_x,
        size_y,
    )
    rooms[count, 4], rooms[count, 5] = entry_x, entry_y
    return True, count + 1


@numba.njit(cache=True, nogil=True)
def _place_rooms(rng, rooms, num_rooms, min_size, max_size, entry_x, entry_y, width, height):
    """MultiRoomEnv._placeRoom(num_rooms, [], ..., entryDoorWall=2, entry) as a loop: the
    number of rooms placed in rooms[:count].

    minigrid's recursion never backtracks: a room, once placed, returns True to its parent
    whether or not a room could follow it, and the parent then stops trying exits. So the chain
    grows one room at a time, each room trying up to 8 exits, and ends at the first room none
    of whose 8 exits leads to a room that fits (or when all are placed).
    """
    placed, count = _try_room(rng, rooms, 0, min_size, max_size, 2, entry_x, entry_y, width,
                              height)  # fmt: skip
    if not placed:
        return 0
    entry_wall, left = 2, num_rooms
    while left > 1:
        room = count - 1
        top_x, top_y, size_x, size_y = (
            rooms[room, 0],
            rooms[room, 1],
            rooms[room, 2],
            rooms[room, 3],
        )
        for _ in range(8):
            # the exit wall: one of the three others, in sorted order ({0, 1, 2, 3} - {entry})
            pick = rng.integers(0, 3)
            exit_wall = pick if pick < entry_wall else pick + 1
            if exit_wall == 0:
                exit_x, exit_y = top_x + size_x - 1, top_y + rng.integers(1, size_y - 1)
            elif exit_wall == 1:
                exit_x, exit_y = top_x + rng.integers(1, size_x - 1), top_y + size_y - 1
            elif exit_wall == 2:
                exit_x, exit_y = top_x, top_y + rng.integers(1, size_y - 1)
            else:
                exit_x, exit_y = top_x + rng.integers(1, size_x - 1), top_y
            next_wall = (exit_wall + 2) % 4
            placed, count = _try_room(rng, rooms, count, min_size, max_size, next_wall, exit_x,
                                      exit_y, width, height)  # fmt: skip
            if placed:
                break
        if not placed:
            break
        entry_wall, left = next_wall, left - 1
    return count


@numba.njit(cache=True, nogil=True)
def _multi_room(rng, layout, width, height, min_rooms, max_rooms, max_room_size):
    """MultiRoomEnv: a chain of rooms joined by closed doors of changing colours; the agent in
    the first room, the goal in the last."""
    num_rooms = rng.integers(min_rooms, max_rooms + 1)
    best = np.zeros((max_rooms, 6), dtype=np.int64)
    best_count = 0
    trial = np.zeros((max_rooms, 6), dtype=np.int64)
    while best_count < num_rooms:
        entry_x = rng.integers(0, width - 2)
        entry_y = rng.integers(0, width - 2)  # minigrid draws both within the width
        count = _place_rooms(rng, trial, num_rooms, 4, max_room_size, entry_x, entry_y, width,
                             height)  # fmt: skip
        if count > best_count:
            best[:count] = trial[:count]
            best_count = count
    _clear(layout, width, height)
    previous = -1  # the previous door's colour, as an index into COLOR_NAMES
    for k in range(best_count):
        top_x, top_y, size_x, size_y = best[k, 0], best[k, 1], best[k, 2], best[k, 3]
        for i in range(size_x):
            _put(layout, top_x + i, top_y, WALL, GREY, 0)
            _put(layout, top_x + i, top_y + size_y - 1, WALL, GREY, 0)
        for j in range(size_y):
            _put(layout, top_x, top_y + j, WALL, GREY, 0)
            _put(layout, top_x + size_x - 1, top_y + j, WALL, GREY, 0)
        if k > 0:
            # a colour other than the previous door's, drawn from the sorted remaining names
            if previous < 0:
                name = rng.integers(0, 6)
            else:
                pick = rng.integers(0, 5)
                name = pick if pick < previous else pick + 1
            _put(layout, best[k, 4], best[k, 5], DOOR, COLOR_OF_NAME[name], CLOSED)
            previous = name
    x, y, direction = _place_agent(rng, layout, width, height, best[0, 0], best[0, 1],
                                   best[0, 2], best[0, 3], NO_LIMIT)  # fmt: skip
    last = best_count - 1
    goal_x, goal_y = _place(rng, layout, width, height, best[last, 0], best[last, 1],
                            best[last, 2], best[last, 3], x, y, -1, -1, NO_LIMIT)  # fmt: skip
    _put(layout, goal_x, goal_y, GOAL, GREEN, 0)
    return x, y, direction


@numba.njit(cache=True, nogil=True)
def _add_door(layout, door_x, door_y, doors, locked, room_j, room_i, k, color, is_locked):
    """RoomGrid.add_door with its index, colour and lock given (no draws)."""
    locked[room_j, room_i] = is_locked
    _put(layout, door_x[room_j, room_i, k], door_y[room_j, room_i, k], DOOR, color,
         LOCKED if is_locked else CLOSED)  # fmt: skip
    doors[room_j, room_i, k] = True
    neighbor_j, neighbor_i = room_j + DY[k], room_i + DX[k]
    doors[neighbor_j, neighbor_i, (k + 2) % 4] = True


@numba.njit(cache=True, nogil=True)
def _key_corridor(rng, layout, width, height, room_size, num_rows, num_cols):
    """KeyCorridorEnv over RoomGrid: a corridor of rooms down the middle column, a locked door
    to a room of the right column holding the ball, its key in the left column, and doors
    added at random until every room is reachable (connect_all)."""
    _clear(layout, width, height)
    step = room_size - 1
    for j in range(num_rows):
        for i in range(num_cols):
            _wall_rect(layout, i * step, j * step, room_size, room_size)
    # each room's door positions, by wall (0 east, 1 south, 2 west, 3 north); -1: no neighbour
    door_x = np.full((num_rows, num_cols, 4), -1, dtype=np.int64)
    door_y = np.full((num_rows, num_cols, 4), -1, dtype=np.int64)
    for j in range(num_rows):
        for i in range(num_cols):
            x_low, y_low = i * step + 1, j * step + 1
            x_high, y_high = i * step + room_size - 1, j * step + room_size - 1
            if i < num_cols - 1:
                door_x[j, i, 0], door_y[j, i, 0] = x_high, rng.integers(y_low, y_high)
            if j < num_rows - 1:
                door_x[j, i, 1], door_y[j, i, 1] = rng.integers(x_low, x_high), y_high
            if i > 0:
                door_x[j, i, 2], door_y[j, i, 2] = door_x[j, i - 1, 0], door_y[j, i - 1, 0]
            if j > 0:
                door_x[j, i, 3], door_y[j, i, 3] = door_x[j - 1, i, 1], door_y[j - 1, i, 1]
    # RoomGrid's agent until place_agent: the middle room's centre (reject_next_to reads it)
    centre_x = (num_cols // 2) * step + room_size // 2
    centre_y = (num_rows // 2) * step + room_size // 2
    doors = np.zeros((num_rows, num_cols, 4), dtype=np.bool_)  # a door or an opening
    locked = np.zeros((num_rows, num_cols), dtype=np.bool_)
    for j in range(1, num_rows):  # remove_wall(1, j, 3): the corridor
        for k in range(1, room_size - 1):
            _put(layout, step + k, j * step, EMPTY, 0, 0)
        doors[j, 1, 3] = True
        doors[j - 1, 1, 1] = True
    room = rng.integers(0, num_rows)
    door_color = COLOR_OF_NAME[rng.integers(0, 6)]
    _add_door(layout, door_x, door_y, doors, locked, room, 2, 2, door_color, True)
    ball_color = COLOR_OF_NAME[rng.integers(0, 6)]
    ball_x, ball_y = _place(rng, layout, width, height, 2 * step, room * step, room_size,
                            room_size, centre_x, centre_y, centre_x, centre_y, 1000)  # fmt: skip
    _put(layout, ball_x, ball_y, BALL, ball_color, 0)
    key_room = rng.integers(0, num_rows)
    key_x, key_y = _place(rng, layout, width, height, 0, key_room * step, room_size, room_size,
                          centre_x, centre_y, centre_x, centre_y, 1000)  # fmt: skip
    _put(layout, key_x, key_y, KEY, door_color, 0)
    # RoomGrid.place_agent(1, num_rows // 2): again until the agent faces nothing or a wall
    agent_j = num_rows // 2
    while True:
        x, y, direction = _place_agent(rng, layout, width, height, step, agent_j * step,
                                       room_size, room_size, 1000)  # fmt: skip
        front = layout[x + DX[direction], y + DY[direction], 0]
        if front in (EMPTY, WALL):
            break
    # connect_all: random doors until every room is reachable from the agent's
    start_i, start_j = x // step, y // step
    stack = np.empty(num_rows * num_cols * 4 + 1, dtype=np.int64)
    reached = np.zeros((num_rows, num_cols), dtype=np.bool_)
    iterations = 0
    while True:
        if iterations > 5000:
            raise RecursionError("connect_all failed")
        iterations += 1
        reached[:, :] = False
        count, top = 0, 0
        stack[0] = start_j * num_cols + start_i
        top = 1
        while top > 0:
            top -= 1
            j, i = stack[top] // num_cols, stack[top] % num_cols
            if reached[j, i]:
                continue
            reached[j, i] = True
            count += 1
            for k in range(4):
                if doors[j, i, k]:
                    stack[top] = (j + DY[k]) * num_cols + i + DX[k]
                    top += 1
        if count == num_rows * num_cols:
            break
        i = rng.integers(0, num_cols)
        j = rng.integers(0, num_rows)
        k = rng.integers(0, 4)
        if door_x[j, i, k] < 0 or doors[j, i, k]:
            continue
        if locked[j, i] or locked[j + DY[k], i + DX[k]]:
            continue
        color = COLOR_OF_NAME[rng.integers(0, 6)]
        _add_door(layout, door_x, door_y, doors, locked, j, i, k, color, False)
    return x, y, direction
