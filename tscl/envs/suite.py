"""The suite abstraction and its registry.

A suite is a fixed, ordered set of tasks that share one observation space and one action space,
so a single student network can move between them (thesis "Transfer Method"). The student only
sees `obs_shape`, `num_actions` and batched `VecEnv`s; nothing grid-specific leaks into it.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Any, Protocol, runtime_checkable

import numpy as np

from tscl.foundation.plugins import (
    PluginError,
    check_methods,
    declared_version,
    import_class,
    installed_plugins,
)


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
    defaults (a class attribute, optional): the suite's job defaults as an experiment's
    `[defaults]` table would give them (football's scenarios and student), the lowest layer of
    every job of the suite (`job_defaults`). eval_batch: the most environments an evaluation keeps alive at
    once (0 = no cap). job_memory_gb, eval_process_memory_gb: a job's footprint with one
    evaluation process and each further one's (0 = no limit). frame_shape, extra_inputs: for an observation that is an image
    (frame_shape) followed by a vector of extra_inputs entries (None, 0 for a plain one).
    obs_dtype: uint8 (the default: images, grid encodings, one-hot codes) or float32 (vectors
    such as CartPole's). tasks_from_experiment: the suite's tasks are the experiment's own
    (`tasks = [...]` entries, each a TaskDefinition), passed to the constructor as `tasks`.
    version: a plugin suite's version, part of its jobs' ids (docs/suites.md).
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
    obs_dtype: type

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
    # processes than fit in it (tscl.experiments.spec.PlannedJob.evaluation_processes).
    job_memory_gb: float = 0.0
    eval_process_memory_gb: float = 0.0
    frame_shape: tuple[int, ...] | None = None
    extra_inputs: int = 0
    obs_dtype: type = np.uint8
    tasks_from_experiment: bool = False


@dataclass(frozen=True)
class TaskDefinition:
    """A task the experiment file defines (a suite with `tasks_from_experiment`): its name in
    the teacher's list, the store and the reports; the environment's id (a Gymnasium id for the
    gymnasium suite); the keyword arguments its constructor gets (sorted (name, value) pairs,
    values numbers, strings, booleans or lists of them, lists held as tuples)."""

    name: str
    env_id: str
    kwargs: tuple[tuple[str, Any], ...] = ()

    def kwargs_dict(self) -> dict[str, Any]:
        return {key: _as_lists(value) for key, value in self.kwargs}

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> TaskDefinition:
        """From the stored form (kwargs as [name, value] pairs, or a table)."""
        kwargs = data.get("kwargs", ())
        items = kwargs.items() if isinstance(kwargs, dict) else kwargs
        return cls(
            str(data["name"]),
            str(data["env_id"]),
            tuple(sorted((str(k), _as_tuples(v)) for k, v in items)),
        )


def _as_tuples(value: Any) -> Any:
    return tuple(_as_tuples(v) for v in value) if isinstance(value, list | tuple) else value


def _as_lists(value: Any) -> Any:
    return [_as_lists(v) for v in value] if isinstance(value, list | tuple) else value


def episode_cutoff(own_limit: int, episode_limit: int) -> int:
    """The step count at which an episode is truncated: the task's own limit, or the job's
    `episode_limit` where that is set (> 0) and shorter (Gymnasium's TimeLimit, as one rule for
    every suite and engine)."""
    return min(own_limit, episode_limit) if episode_limit > 0 else own_limit


# A suite's factory: (backend, episode_limit, tasks) -> the suite object.
Factory = Callable[[str, int, tuple[TaskDefinition, ...]], Suite]


@dataclass(frozen=True)
class SuiteEntry:
    """What the registry knows of one suite name, read once from its class (`_load`)."""

    factory: Factory
    backends: tuple[str, ...]  # the first is the default
    same_results: bool = False  # every backend gives identical rows (tested): not in the id
    tasks_from_experiment: bool = False  # its tasks are the experiment file's (gymnasium)
    version: str = ""  # a plugin's declared version, part of its jobs' ids


_REGISTRY: dict[str, SuiteEntry] = {}
# (name, backend, episode_limit, tasks) -> the suite built for it, and back (by object): how an
# evaluation worker rebuilds the same suite (`registry_key`)
_CACHE: dict[tuple[str, str, int, tuple[TaskDefinition, ...]], Suite] = {}
_KEYS: dict[int, tuple[str, str, int, tuple[TaskDefinition, ...]]] = {}
ENTRY_POINT_GROUP = "tscl.suites"
# what a suite class must have (the Suite protocol's methods; its attributes are checked on
# the object it builds, tscl.envs.suite.check_suite)
PROTOCOL = ("make_vec", "max_steps")


def backends_give_same_results(name: str) -> bool:
    """Only a built-in suite's backends can be ways of computing the same rows (tested for
    each); a plugin's backend is always part of its jobs' ids, so an id never needs the
    plugin imported."""
    if name not in BUILTIN_SUITES:
        return False
    _load(name)
    return _REGISTRY[name].same_results


def takes_tasks_from_experiment(name: str) -> bool:
    """Whether suite `name`'s tasks are the experiment file's (TaskDefinition entries)."""
    _load(name)
    return _REGISTRY[name].tasks_from_experiment


def suite_version(name: str) -> str:
    """A plugin suite's declared version ("" for a built-in suite): part of its jobs' ids."""
    _load(name)
    return _REGISTRY[name].version


def suite_backends(name: str) -> tuple[str, ...]:
    """The engine backends of suite `name`, the default first."""
    _load(name)
    return _REGISTRY[name].backends


def missing_install(name: str, backend: str = "") -> str | None:
    """How to install what suite `name`'s `backend` ("" = its default) needs, when that is not
    installed; None when it is, or when the suite declares nothing. A suite declares it as a
    class attribute `requires = {backend: (module, install line)}` (football's EnvPool and
    gfootball); the module is looked for, not imported."""
    import importlib.util

    requires = getattr(suite_class(name), "requires", {})
    backend = backend or suite_backends(name)[0]
    if backend in requires:
        module, install = requires[backend]
        if importlib.util.find_spec(module) is None:
            return install
    return None


def job_defaults(name: str) -> dict[str, Any]:
    """The job defaults suite `name` declares (its class's `defaults`, a table as an
    experiment's `[defaults]`; {} for none); the parser checks them as a file's values."""
    return dict(getattr(suite_class(name), "defaults", {}))


def suite_names() -> tuple[str, ...]:
    """The built-in suites and the installed plugins' (entry points of group tscl.suites)."""
    return tuple(sorted({*BUILTIN_SUITES, *installed_plugins(ENTRY_POINT_GROUP)}))


def is_suite_plugin(name: str) -> bool:
    return name not in BUILTIN_SUITES


def get_suite(
    name: str,
    backend: str = "",
    episode_limit: int = 0,
    tasks: tuple[TaskDefinition, ...] = (),
) -> Suite:
    """The suite called `name` (built-in, an installed plugin's entry-point name or
    "package.module:Class") on `backend` ("" = its default); with `episode_limit` > 0 its
    episodes are truncated after that many steps; `tasks`: the experiment's task definitions,
    for a suite that takes them. An unknown name or backend raises ValueError listing the
    valid ones (a PluginError for a plugin that cannot be used); a suite that cannot be built
    from `tasks` raises ValueError saying why."""
    _load(name)
    entry = _REGISTRY[name]
    backends = entry.backends
    backend = backend or backends[0]
    if backend not in backends:
        raise ValueError(
            f"unknown backend {backend!r} of suite {name!r}; valid backends: {', '.join(backends)}"
        )
    if entry.tasks_from_experiment and not tasks:
        raise ValueError(f"suite {name!r} takes its tasks from the experiment: give `tasks`")
    if tasks and not entry.tasks_from_experiment:
        raise ValueError(
            f"suite {name!r} has its own tasks; task tables are for suites that take them"
        )
    key = (name, backend, episode_limit, tuple(tasks))
    if key not in _CACHE:
        suite = entry.factory(backend, episode_limit, tuple(tasks))
        if name not in BUILTIN_SUITES:
            for attribute, default in vars(SuiteDefaults).items():  # the optional attributes
                if not attribute.startswith("_") and not hasattr(suite, attribute):
                    setattr(suite, attribute, default)
            check_suite(name, suite)
        _CACHE[key] = suite
        _KEYS[id(suite)] = key  # the cache keeps the object, so its id stays its own
    return _CACHE[key]


def registry_key(suite: Suite) -> tuple[str, str, int, tuple[TaskDefinition, ...]]:
    """What `get_suite` built `suite` from, for a process that rebuilds it (an evaluation
    worker); a suite object built outside get_suite by its name, backend and episode limit."""
    return _KEYS.get(id(suite), (suite.name, suite.backend, suite.episode_limit, ()))


def check_suite(name: str, suite: Suite) -> None:
    """A plugin suite's object has the protocol's attributes (a PluginError says which not)."""
    problems = []
    tasks = getattr(suite, "tasks", None)
    if not isinstance(tasks, tuple) or not tasks or not all(isinstance(t, str) for t in tasks):
        problems.append("`tasks`, a non-empty tuple of task names")
    elif len(set(tasks)) != len(tasks):
        problems.append("`tasks` without a name twice")
    shape = getattr(suite, "obs_shape", None)
    if not isinstance(shape, tuple) or not all(isinstance(d, int) and d > 0 for d in shape):
        problems.append("`obs_shape`, a tuple of positive integers")
    actions = getattr(suite, "num_actions", None)
    if not isinstance(actions, int) or actions < 1:
        problems.append("`num_actions`, a positive integer")
    if getattr(suite, "obs_dtype", np.uint8) not in (np.uint8, np.float32):
        problems.append("`obs_dtype`, numpy.uint8 or numpy.float32")
    if problems:
        raise PluginError(
            f"suite {name!r} lacks the suite protocol's {'; '.join(problems)} "
            "(tscl/envs/suite.py, docs/suites.md)"
        )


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
    "gymnasium": "tscl.envs.gymnasium.suite:GymnasiumSuite",
}


def suite_class(name: str) -> type:
    """The class of suite `name`: built-in, an installed plugin or "package.module:Class"
    (checked for the protocol's methods and, for a plugin, a declared version)."""
    path = BUILTIN_SUITES.get(name) or installed_plugins(ENTRY_POINT_GROUP).get(name)
    if path is None and ":" not in name:
        raise ValueError(
            f"unknown suite {name!r}; valid suites: {', '.join(suite_names())}, or a class of "
            'your own as "package.module:ClassName" (docs/suites.md)'
        )
    cls = import_class("suite", name, path or name)
    check_methods("suite", name, cls, PROTOCOL, "tscl/envs/suite.py, docs/suites.md")
    if name not in BUILTIN_SUITES:
        declared_version("suite", name, cls, "its environments change")
    return cls


def _load(name: str) -> None:
    """Register suite `name` on first use (a ValueError or PluginError if it cannot be)."""
    if name in _REGISTRY:
        return
    cls = suite_class(name)
    takes_tasks = bool(getattr(cls, "tasks_from_experiment", False))

    def factory(backend: str, limit: int, tasks: tuple[TaskDefinition, ...]) -> Suite:
        extra = {"tasks": tasks} if takes_tasks else {}
        return cls(backend=backend, episode_limit=limit, **extra)

    _REGISTRY[name] = SuiteEntry(
        factory,
        tuple(getattr(cls, "backends", ())) or ("",),
        same_results=name in BUILTIN_SUITES and bool(getattr(cls, "same_results", False)),
        tasks_from_experiment=takes_tasks,
        version="" if name in BUILTIN_SUITES else str(cls.version),  # checked by suite_class
    )
