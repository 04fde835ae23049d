"""The suite abstraction and its registry.

A suite is a fixed, ordered set of tasks that share one observation space and one action space,
so a single student network can move between them (thesis "Transfer Method"). The student only
sees `obs_shape`, `num_actions` and batched `VecEnv`s; nothing grid-specific leaks into it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Protocol

import numpy as np


class VecEnv(Protocol):
    """A batch of environments stepped together, with automatic reset.

    Observations are a uint8 array of shape (num_envs, *obs_shape); the array returned by
    `reset`/`step` is owned by the environment and overwritten by the next call, so callers
    copy what they keep. When an episode ends (terminated or truncated), the environment is
    reset at once and the returned observation is the first one of the next episode.
    """

    num_envs: int

    def reset(self) -> np.ndarray: ...

    def step(
        self, actions: np.ndarray, env_ids: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Returns (obs, rewards float32 (n,), terminated bool (n,), truncated bool (n,)); with
        `env_ids`, only those environments step and the arrays follow their order."""
        ...


class Suite(Protocol):
    name: str
    tasks: tuple[str, ...]
    obs_shape: tuple[int, ...]
    num_actions: int

    def make_vec(self, tasks: Sequence[str], seeds: Sequence[int]) -> VecEnv:
        """One environment per entry of `tasks`, the i-th seeded with `seeds[i]` at its first reset."""
        ...

    def max_steps(self, task: str) -> int:
        """The episode length limit of `task` (evaluation cost is bounded by it)."""
        ...


_REGISTRY: dict[str, Callable[[], Suite]] = {}
_CACHE: dict[str, Suite] = {}


def register_suite(name: str, factory: Callable[[], Suite]) -> None:
    _REGISTRY[name] = factory


def suite_names() -> tuple[str, ...]:
    _load_builtin()
    return tuple(sorted(_REGISTRY))


def get_suite(name: str) -> Suite:
    """The suite called `name`; an unknown name raises ValueError listing the valid ones."""
    _load_builtin()
    if name not in _REGISTRY:
        raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(sorted(_REGISTRY))}")
    if name not in _CACHE:
        _CACHE[name] = _REGISTRY[name]()
    return _CACHE[name]


def check_task(suite: Suite, task: str) -> int:
    """The index of `task` in `suite`; an unknown name raises ValueError listing the valid ones."""
    try:
        return suite.tasks.index(task)
    except ValueError:
        raise ValueError(
            f"unknown task {task!r} in suite {suite.name!r}; valid tasks: {', '.join(suite.tasks)}"
        ) from None


def _load_builtin() -> None:
    if "minigrid" not in _REGISTRY:
        from tscl.envs.minigrid_suite import MiniGridSuite

        register_suite("minigrid", MiniGridSuite)
