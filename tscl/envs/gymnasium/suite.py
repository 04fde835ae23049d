"""The `gymnasium` suite: any Gymnasium environments with discrete actions as one suite, the
tasks named in the experiment file (docs/suites.md).

    [experiment.empty-sizes]
    suite = "gymnasium"
    tasks = [
        "MiniGrid-Empty-5x5-v0",                                          # an id alone
        { id = "MiniGrid-Empty-5x5-v0", kwargs = { size = 8 }, name = "Empty-8" },
    ]

Each task is `gymnasium.make(id, **kwargs)` ("module:Env-v0" ids import their module first, as
Gymnasium does; MiniGrid's and BabyAI's ids are registered by importing minigrid, done here).
Its observations reach the student as they come, in one of four documented encodings
(`encoding_of`): a uint8 Box as it is (an image gets the CNN or the MLP), any other Box as
float32 (the MLP), a Discrete observation as a one-hot uint8 vector, and MiniGrid's and
BabyAI's dict observations as their `image` entry, the agent's 7x7x3 egocentric view (the
mission text is not observed). Every task of a suite must give the same encoded shape and the
same number of discrete actions: no padding, a clear error naming the task that differs.

Seeding is MiniGrid's: an environment's first episode is reset with its seed, every later one
continues the environment's own generator, so each episode depends on its seed alone, never on
the batch around it. Environments are kept between batches (`_idle`) and always reset with an
explicit seed before reuse.
"""

from __future__ import annotations

import contextlib
import io
import re
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import gymnasium
import numpy as np
from gymnasium import spaces

from tscl.envs.suite import SuiteDefaults, TaskDefinition, check_task, episode_cutoff

Encode = Callable[[object, np.ndarray], None]  # (observation, its row of the batch buffer)


@dataclass(frozen=True)
class Encoding:
    """How one observation space reaches the student: the row's shape and dtype, the writer."""

    kind: str
    shape: tuple[int, ...]
    dtype: type
    encode: Encode


def _copy(observation, row: np.ndarray) -> None:
    row[...] = observation


def _image(observation, row: np.ndarray) -> None:
    row[...] = observation["image"]


def _one_hot(start: int) -> Encode:
    def encode(observation, row: np.ndarray) -> None:
        row[...] = 0
        row[int(observation) - start] = 1

    return encode


def encoding_of(space: spaces.Space) -> Encoding:
    """The documented encoding of `space`; a ValueError for a space the student cannot read."""
    if isinstance(space, spaces.Box):
        if space.dtype == np.uint8:
            return Encoding("uint8 box", tuple(space.shape), np.uint8, _copy)
        return Encoding("float32 box", tuple(space.shape), np.float32, _copy)
    if isinstance(space, spaces.Discrete):
        return Encoding("one-hot", (int(space.n),), np.uint8, _one_hot(int(space.start)))
    if (
        isinstance(space, spaces.Dict)
        and isinstance(space.spaces.get("image"), spaces.Box)
        and space.spaces["image"].dtype == np.uint8
    ):
        return Encoding("minigrid image", tuple(space.spaces["image"].shape), np.uint8, _image)
    raise ValueError(
        f"observation space {space} is not one tscl encodes (a Box, a Discrete, or MiniGrid's "
        "dict with an 'image' entry; docs/suites.md)"
    )


# Gymnasium's own warnings (CartPole-v0's deprecation, ...) carry terminal colour codes, and an
# environment is made for every job of a grid: each is passed on once per process, plain.
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
_said: set[str] = set()


def _make(definition: TaskDefinition) -> gymnasium.Env:
    import minigrid  # noqa: F401  (registers MiniGrid's and BabyAI's ids)

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        env = gymnasium.make(definition.env_id, **definition.kwargs_dict())
    for warning in caught:
        text = _ANSI.sub("", str(warning.message))
        if text not in _said:
            _said.add(text)
            warnings.warn(f"{definition.env_id}: {text}", warning.category, stacklevel=2)
    return env


def _own_limit(env: gymnasium.Env) -> int | None:
    """The task's own episode limit: Gymnasium's TimeLimit, else MiniGrid's max_steps (which
    BabyAI sets when it builds a level: read after one reset)."""
    if env.spec is not None and env.spec.max_episode_steps:
        return int(env.spec.max_episode_steps)
    if getattr(env.unwrapped, "max_steps", None) == 0:
        _quiet_reset(env, 0)
    limit = getattr(env.unwrapped, "max_steps", None)
    return int(limit) if isinstance(limit, int) and limit > 0 else None


class GymnasiumSuite(SuiteDefaults):
    """Gymnasium environments as a suite; `tasks`: the experiment's task definitions."""

    name = "gymnasium"
    backends = ("gymnasium",)
    tasks_from_experiment = True

    def __init__(
        self,
        tasks: Sequence[TaskDefinition],
        episode_limit: int = 0,
        backend: str = "gymnasium",
    ):
        self.backend = backend
        self.episode_limit = episode_limit
        self.definitions = {d.name: d for d in tasks}
        self.tasks = tuple(self.definitions)
        self._idle: dict[str, list[gymnasium.Env]] = {name: [] for name in self.tasks}
        self._limits: dict[str, int] = {}
        first: tuple[str, Encoding, int] | None = None
        for definition in tasks:
            try:
                env = _make(definition)
            except Exception as error:  # any failure of a third-party constructor
                raise ValueError(f"task {definition.name!r}: cannot make it: {error}") from None
            self._idle[definition.name].append(env)
            if not isinstance(env.action_space, spaces.Discrete):
                raise ValueError(
                    f"task {definition.name!r}: action space {env.action_space} is not "
                    "Discrete (tscl's students choose among discrete actions)"
                )
            encoding = encoding_of(env.observation_space)
            actions = int(env.action_space.n)
            own = _own_limit(env)
            if own is None and episode_limit <= 0:
                raise ValueError(
                    f"task {definition.name!r} has no episode limit of its own: set episode_limit"
                )
            self._limits[definition.name] = episode_cutoff(own or episode_limit, episode_limit)
            if first is None:
                first = (definition.name, encoding, actions)
            first_name, first_encoding, first_actions = first
            if (encoding.shape, encoding.dtype, actions) != (
                first_encoding.shape, first_encoding.dtype, first_actions,
            ):  # fmt: skip
                raise ValueError(
                    f"task {definition.name!r} gives {_described(encoding, actions)}, task "
                    f"{first_name!r} {_described(first_encoding, first_actions)}: one student "
                    "network needs one observation shape and one action count (no padding; "
                    "docs/suites.md)"
                )
        if first is None:
            raise ValueError("suite 'gymnasium' needs at least one task")
        self.encoding = first[1]
        self.obs_shape = first[1].shape
        self.obs_dtype = first[1].dtype
        self.num_actions = first[2]
        self._action_start = {
            name: int(envs[0].action_space.start) for name, envs in self._idle.items()
        }

    def make_vec(
        self, tasks: Sequence[str], seeds: Sequence[int], autoreset: bool = True
    ) -> GymnasiumVecEnv:
        for task in tasks:
            check_task(self, task)
        envs = [self._idle[t].pop() if self._idle[t] else _make(self.definitions[t]) for t in tasks]
        return GymnasiumVecEnv(
            envs,
            list(tasks),
            seeds,
            self.encoding,
            [self._limits[t] for t in tasks],
            [self._action_start[t] for t in tasks],
            autoreset,
            on_close=self._give_back,
        )

    def _give_back(self, tasks: Sequence[str], envs: Sequence[gymnasium.Env]) -> None:
        for task, env in zip(tasks, envs, strict=True):
            self._idle[task].append(env)

    def max_steps(self, task: str) -> int:
        check_task(self, task)
        return self._limits[task]


def _quiet_reset(env: gymnasium.Env, seed: int | None = None) -> tuple:
    """env.reset, its prints dropped: BabyAI prints every rejected level sample on stdout, which
    carries tscl's data (`tscl query`) and a run's progress."""
    with contextlib.redirect_stdout(io.StringIO()):
        return env.reset(seed=seed)


def _described(encoding: Encoding, actions: int) -> str:
    shape = "x".join(map(str, encoding.shape))
    return f"{shape} {encoding.kind} observations and {actions} actions"


class GymnasiumVecEnv:
    """A batch of Gymnasium environments with tscl's VecEnv contract: observations in one
    buffer, automatic reset (the returned observation is the next episode's first), and the
    job's episode limit on top of each task's own."""

    def __init__(
        self,
        envs: Sequence[gymnasium.Env],
        tasks: Sequence[str],
        seeds: Sequence[int],
        encoding: Encoding,
        limits: Sequence[int],
        action_starts: Sequence[int],
        autoreset: bool = True,
        on_close: Callable[[Sequence[str], Sequence[gymnasium.Env]], None] | None = None,
    ):
        if len(envs) != len(seeds):
            raise ValueError("one seed per environment is required")
        self.envs, self.tasks = list(envs), list(tasks)
        self.num_envs = len(self.envs)
        self._seeds = [int(s) for s in seeds]
        self._encode = encoding.encode
        self._limits = list(limits)
        self._starts = list(action_starts)
        self.autoreset = autoreset
        self._on_close = on_close
        self._obs = np.zeros((self.num_envs, *encoding.shape), dtype=encoding.dtype)
        self._steps = [0] * self.num_envs
        self._rewards = np.zeros(self.num_envs, dtype=np.float32)
        self._terminated = np.zeros(self.num_envs, dtype=bool)
        self._truncated = np.zeros(self.num_envs, dtype=bool)

    def reset(self) -> np.ndarray:
        for i, env in enumerate(self.envs):
            observation, _ = _quiet_reset(env, self._seeds[i])
            self._encode(observation, self._obs[i])
            self._steps[i] = 0
        return self._obs

    def step(
        self, actions: np.ndarray, env_ids: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        ids = range(self.num_envs) if env_ids is None else env_ids.tolist()
        count = self.num_envs if env_ids is None else len(ids)
        for slot, (i, action) in enumerate(zip(ids, actions.tolist(), strict=True)):
            env = self.envs[i]
            observation, reward, terminated, truncated, _ = env.step(action + self._starts[i])
            self._steps[i] += 1
            truncated = bool(truncated) or self._steps[i] >= self._limits[i]
            self._rewards[slot] = reward
            self._terminated[slot] = terminated
            self._truncated[slot] = truncated
            if (terminated or truncated) and self.autoreset:
                observation, _ = _quiet_reset(env)  # continues the env's own generator
                self._steps[i] = 0
            self._encode(observation, self._obs[i])
        if env_ids is None:
            return self._obs, self._rewards, self._terminated, self._truncated
        return (
            self._obs[env_ids],
            self._rewards[:count].copy(),
            self._terminated[:count].copy(),
            self._truncated[:count].copy(),
        )

    def close(self) -> None:
        """Hands the environments back to their suite for the next batch (reset before use)."""
        if self._on_close is not None:
            self._on_close(self.tasks, self.envs)
            self._on_close, self.envs = None, []
