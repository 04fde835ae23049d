"""The suite abstraction and its registry.

A suite is a fixed, ordered set of tasks that share one observation space and one action space,
so a single student network can move between them (thesis "Transfer Method"). The student only
sees `obs_shape`, `num_actions` and batched `VecEnv`s; nothing grid-specific leaks into it.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable, Sequence
from typing import Protocol, runtime_checkable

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

    def close(self) -> None:
        """Release the environments (a football batch ends its engine process)."""
        ...


@runtime_checkable
class IncrementalVecEnv(VecEnv, Protocol):
    """A VecEnv that also says what a step changed, for the evaluation's fast path
    (tscl/rl/evaluate.py, tscl/rl/eval_policy.py): both MiniGrid backends are one.

    `observations` is every environment's current observation, one buffer updated in place;
    after a step, `changed_cells` (one row per stepped environment) names the two flat cells
    (x * width + y) whose observation may differ from the step before, or is None where any
    input may have changed (`BufferedVecEnv`); `step(..., observe=False)` skips copying the
    stepped rows out (the returned obs is None).
    """

    changed_cells: np.ndarray | None

    @property
    def observations(self) -> np.ndarray: ...

    def step(
        self, actions: np.ndarray, env_ids: np.ndarray | None = None, observe: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]: ...


class BufferedVecEnv:
    """Any VecEnv as an IncrementalVecEnv, so that the evaluation has one loop: it keeps every
    environment's current observation in one buffer and names no changed cells (None: any
    input may have changed). The football engines are read this way."""

    changed_cells: np.ndarray | None = None

    def __init__(self, env: VecEnv):
        self.env = env
        self.num_envs = env.num_envs
        self._observations: np.ndarray | None = None

    @property
    def observations(self) -> np.ndarray:
        if self._observations is None:
            raise RuntimeError("reset the environments first")
        return self._observations

    def reset(self) -> np.ndarray:
        obs = self.env.reset()
        self._observations = np.array(obs)
        return obs

    def step(
        self, actions: np.ndarray, env_ids: np.ndarray | None = None, observe: bool = True
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        obs, rewards, terminated, truncated = self.env.step(actions, env_ids)
        ids = slice(None) if env_ids is None else env_ids
        self.observations[ids] = obs
        return (obs if observe else None), rewards, terminated, truncated  # type: ignore[return-value]

    def close(self) -> None:
        self.env.close()


def incremental(env: VecEnv) -> IncrementalVecEnv:
    """`env` itself where it says what each step changed, else a BufferedVecEnv over it."""
    return env if isinstance(env, IncrementalVecEnv) else BufferedVecEnv(env)  # type: ignore[return-value]


class Suite(Protocol):
    """What every suite has (the built-in ones derive from SuiteDefaults for the attributes
    most suites leave at their default):

    name, tasks (in the teacher's order), obs_shape, num_actions: the spaces the student sees.
    backend: the engine in use; episode_limit: the job's cut-off (0 = each task's own limit).
    (A built-in suite's job defaults, such as football's student, are the parser's data:
    tscl/suites.toml.) eval_batch: the most environments an evaluation keeps alive at
    once (0 = no cap). job_memory_gb, eval_process_memory_gb: a job's footprint with one
    evaluation process and each further one's (0 = no limit). frame_shape, extra_inputs: for an observation that is an image
    (frame_shape) followed by a vector of extra_inputs entries (None, 0 for a plain one).
    """

    name: str
    tasks: tuple[str, ...]
    obs_shape: tuple[int, ...]
    num_actions: int
    backend: str
    episode_limit: int
    eval_batch: int
    job_memory_gb: float
    eval_process_memory_gb: float
    frame_shape: tuple[int, ...] | None
    extra_inputs: int

    def make_vec(
        self, tasks: Sequence[str], seeds: Sequence[int], autoreset: bool = True
    ) -> VecEnv:
        """One environment per entry of `tasks`, the i-th seeded with `seeds[i]` at its first
        reset. autoreset=False (evaluation): an environment whose episode ended is not stepped
        again, so the suite may skip building its next episode."""
        ...

    def max_steps(self, task: str) -> int:
        """The episode length limit of `task` (evaluation cost is bounded by it)."""
        ...


class SuiteDefaults:
    """The defaults of a suite's optional attributes (see Suite)."""

    backend: str = ""
    backends: tuple[str, ...] = ()  # a built-in suite's engines, the default first
    same_results: bool = False  # every backend gives the same rows (not part of a job's id)
    episode_limit: int = 0
    eval_batch: int = 0
    # A job's memory with one evaluation process, and what each further one adds (0: small
    # enough not to limit them): a job that declares resources.memory_gb evaluates on no more
    # processes than fit in it (tscl.spec.PlannedJob.evaluation_processes).
    job_memory_gb: float = 0.0
    eval_process_memory_gb: float = 0.0
    frame_shape: tuple[int, ...] | None = None
    extra_inputs: int = 0


def episode_cutoff(own_limit: int, episode_limit: int) -> int:
    """The step count at which an episode is truncated: the task's own limit, or the job's
    `episode_limit` where that is set (> 0) and shorter (Gymnasium's TimeLimit, as one rule for
    every suite and engine)."""
    return min(own_limit, episode_limit) if episode_limit > 0 else own_limit


# name -> (factory(backend, episode_limit), the valid backends; the first is the default)
_REGISTRY: dict[str, tuple[Callable[[str, int], Suite], tuple[str, ...]]] = {}
_CACHE: dict[tuple[str, str, int], Suite] = {}
# suites whose backends all give identical results (tested), so a job's id leaves them out
_SAME_RESULTS: set[str] = set()


def register_suite(
    name: str,
    factory: Callable[[str, int], Suite],
    backends: Sequence[str],
    same_results: bool = False,
) -> None:
    """`same_results`: every backend gives the same observations, rewards and episode ends
    (the backend is a way of computing, not part of the experiment)."""
    _REGISTRY[name] = (factory, tuple(backends))
    if same_results:
        _SAME_RESULTS.add(name)


def backends_give_same_results(name: str) -> bool:
    _load_builtin()
    return name in _SAME_RESULTS


def suite_backends(name: str) -> tuple[str, ...]:
    """The engine backends of suite `name`, the default first."""
    _load_builtin()
    return _REGISTRY[name][1]


def suite_names() -> tuple[str, ...]:
    _load_builtin()
    return tuple(sorted(_REGISTRY))


def get_suite(name: str, backend: str = "", episode_limit: int = 0) -> Suite:
    """The suite called `name` on `backend` ("" = its default); with `episode_limit` > 0 its
    episodes are truncated after that many steps. An unknown name or backend raises ValueError
    listing the valid ones."""
    _load_builtin()
    if name not in _REGISTRY:
        raise ValueError(f"unknown suite {name!r}; valid suites: {', '.join(sorted(_REGISTRY))}")
    factory, backends = _REGISTRY[name]
    backend = backend or backends[0]
    if backend not in backends:
        raise ValueError(
            f"unknown backend {backend!r} of suite {name!r}; valid backends: {', '.join(backends)}"
        )
    key = (name, backend, episode_limit)
    if key not in _CACHE:
        _CACHE[key] = factory(backend, episode_limit)
    return _CACHE[key]


def check_task(suite: Suite, task: str) -> int:
    """The index of `task` in `suite`; an unknown name raises ValueError listing the valid ones."""
    try:
        return suite.tasks.index(task)
    except ValueError:
        raise ValueError(
            f"unknown task {task!r} in suite {suite.name!r}; valid tasks: {', '.join(suite.tasks)}"
        ) from None


# The built-in suites, as "module:Class" (imported when first asked for: a suite's module
# imports its engine's Python package). Each class names its `backends` (the default first) and
# whether they all give the same rows (`same_results`).
BUILTIN_SUITES = {
    "minigrid": "tscl.envs.minigrid.suite:MiniGridSuite",
    "football": "tscl.envs.football.suite:FootballSuite",
}


def _load_builtin() -> None:
    for name, path in BUILTIN_SUITES.items():
        if name not in _REGISTRY:
            module, _, attribute = path.partition(":")
            cls = getattr(importlib.import_module(module), attribute)
            register_suite(
                name,
                lambda backend, limit, cls=cls: cls(backend=backend, episode_limit=limit),
                cls.backends,
                same_results=cls.same_results,
            )
