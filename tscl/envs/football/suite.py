"""The thesis's 11 Google Research Football scenarios on two engine backends.

Thesis "Google Football Environment" and "Google Football Experiments": the student sees the
Super Mini Map (SMM, 72x96x4: left team, right team, ball, active player; 0 or 255), the last 4
frames stacked on the channel axis (oldest first, as gfootball's FrameStack wrapper), and the
previous action one-hot as an extra network input; it acts with gfootball's default action set
(19 actions) and receives the SCORING reward (+1 for a goal scored, -1 for one conceded).

One observation is a flat uint8 vector: the 72x96x16 frame stack (row-major, channels last)
followed by the 19-entry one-hot of the previous action (all zero at an episode's start).
Keeping it one array lets the generic rollout, evaluation and PPO code carry it unchanged;
`split_observation` and the football network (tscl/rl/networks.py) read the two parts back.
At an episode's start the stack holds 4 copies of the first frame (gfootball's FrameStack).

Backends (the `backend` key of experiments.toml):
- `envpool` (default): the EnvPool wheel from PyPI ships the football engine with batched,
  multithreaded stepping. Each environment is seeded once at creation (`env_seed`) and draws
  every later episode's engine seed from its own generator, so results do not depend on the
  batch or on the thread count (TSCL_FOOTBALL_THREADS, default 1; tests/test_football_suite.py).
- `gfootball`: Google's original package (scripts/maintenance/install_gfootball.sh builds it), driven
  through `football_env.FootballEnv` directly (its gym wrappers break on gym 0.26). The SMM is
  made from the raw observation by gfootball's own `observation_preprocessing.generate_smm`.
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from typing import ClassVar

import numpy as np

from tscl.envs.football.spaces import (
    FRAME_SHAPE,
    NUM_ACTIONS,
    OBS_SIZE,
    SMM_SHAPE,
    STACK,
    split_observation,
)
from tscl.envs.suite import SuiteDefaults, check_task, episode_cutoff

# Thesis name (tab:footballAcademy) -> engine scenario. "11 vs 11 lazy" is the academy's
# "11 versus 11 with Lazy Opponents"; easy/medium/hard are the stochastic full games
# (gfootball's 11_vs_11_stochastic is the medium difficulty).
FOOTBALL_SCENARIOS: dict[str, str] = {
    "Empty Goal Close": "academy_empty_goal_close",
    "Empty Goal": "academy_empty_goal",
    "Run to Score": "academy_run_to_score",
    "Pass and Shoot with Keeper": "academy_pass_and_shoot_with_keeper",
    "Run Pass and Shoot with Keeper": "academy_run_pass_and_shoot_with_keeper",
    "Easy Counter-Attack": "academy_counterattack_easy",
    "Hard Counter-Attack": "academy_counterattack_hard",
    "11 vs 11 lazy": "academy_single_goal_versus_lazy",
    "11 vs 11 easy": "11_vs_11_easy_stochastic",
    "11 vs 11 medium": "11_vs_11_stochastic",
    "11 vs 11 hard": "11_vs_11_hard_stochastic",
}
# Episode limits in frames (tab:footballAcademy's caption: 400; the full games and the lazy
# 11 vs 11 academy scenario: 3000).
_LONG_SCENARIOS = {"academy_single_goal_versus_lazy", "11_vs_11_easy_stochastic",
                   "11_vs_11_stochastic", "11_vs_11_hard_stochastic"}  # fmt: skip

BACKENDS = ("envpool", "gfootball")
DEFAULT_BACKEND = "envpool"
# The most environments alive at once in an evaluation (per shard): each football engine holds
# about 50-60 MB, so 1,100 evaluation episodes cannot all run together. 40, as many as training
# keeps (tab:FixedHyperparameters' actors), so evaluation never needs more engine memory than
# training. It changes the speed and the memory only: every episode has its own action stream
# (tscl/rl/evaluate.py).
EVAL_BATCH = 40
INSTALL_HINT = {
    "envpool": "pip install 'tscl[football]'  (or: pip install envpool)",
    "gfootball": "scripts/maintenance/install_gfootball.sh  (builds Google's gfootball for this Python)",
}


def max_frames(scenario_name: str) -> int:
    return 3000 if scenario_name in _LONG_SCENARIOS else 400


class MissingBackendError(RuntimeError):
    def __init__(self, backend: str, cause: Exception):
        super().__init__(
            f"football backend {backend!r} is not installed ({cause}); install it with: "
            f"{INSTALL_HINT[backend]}"
        )


def _threads() -> int:
    return max(1, int(os.environ.get("TSCL_FOOTBALL_THREADS", "1")))


class _StackedObservations:
    """The batch's observation buffer: frame stacks and previous actions, updated in place."""

    def __init__(self, num_envs: int):
        self.obs = np.zeros((num_envs, OBS_SIZE), dtype=np.uint8)
        self.frames, self.previous = split_observation(self.obs)

    def start(self, ids: np.ndarray, smm: np.ndarray) -> None:
        """First frame of a new episode in envs `ids`: 4 copies of it, no previous action."""
        self.frames[ids] = np.tile(smm, (1, 1, 1, STACK))
        self.previous[ids] = 0

    def push(self, ids: np.ndarray, smm: np.ndarray, actions: np.ndarray) -> None:
        stack = self.frames[ids]
        self.frames[ids] = np.concatenate([stack[..., SMM_SHAPE[2] :], smm], axis=-1)
        self.previous[ids] = 0
        self.previous[ids, actions] = 1


class FootballVecEnv:
    """A batch of football environments (any mix of tasks) with autoreset, frame stacks and the
    previous action. Subclasses provide `_first_frames`, `_step_engine` and `_restart`.

    episode_limit: if > 0, an episode still running after that many frames is truncated (the
    smoke scale's cap, so that CPU tests need not play 3,000-frame full games); 0 keeps each
    scenario's own limit.
    """

    def __init__(self, scenarios: Sequence[str], seeds: Sequence[int], episode_limit: int = 0):
        if len(scenarios) != len(seeds):
            raise ValueError("one seed per environment is required")
        self.num_envs = len(scenarios)
        self.episode_limit = episode_limit
        self._scenarios = list(scenarios)
        self._seeds = [int(s) % 2**31 for s in seeds]
        self._buffer = _StackedObservations(self.num_envs)
        self._frames = np.zeros(self.num_envs, dtype=np.int64)  # frames of the running episode
        # the engine ends an episode at the scenario's own limit; this adds the job's cut-off
        self._cutoff = np.array(
            [episode_cutoff(max_frames(s), episode_limit) for s in scenarios], dtype=np.int64
        )

    def reset(self) -> np.ndarray:
        ids = np.arange(self.num_envs)
        self._buffer.start(ids, self._first_frames())
        self._frames[:] = 0
        return self._buffer.obs

    def step(
        self, actions: np.ndarray, env_ids: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        ids = np.arange(self.num_envs) if env_ids is None else np.asarray(env_ids)
        actions = np.asarray(actions, dtype=np.int64)
        smm, rewards, terminated, truncated, first = self._step_engine(ids, actions)
        self._buffer.push(ids, smm, actions)
        self._frames[ids] += 1
        ended = terminated | truncated
        firsts = np.empty((len(ids), *SMM_SHAPE), dtype=np.uint8)
        firsts[ended] = first
        if self.episode_limit:  # without one, the engine's own end is the only end
            over = ~ended & (self._frames[ids] >= self._cutoff[ids])
            if over.any():
                truncated = truncated | over
                firsts[over] = self._restart(ids[over])
                ended = ended | over
        if ended.any():
            self._buffer.start(ids[ended], firsts[ended])
            self._frames[ids[ended]] = 0
        obs = self._buffer.obs if env_ids is None else self._buffer.obs[ids]
        return obs, rewards.astype(np.float32), terminated, truncated

    def _first_frames(self) -> np.ndarray:
        """Reset every environment; the (num_envs, 72, 96, 4) first SMM frames."""
        raise NotImplementedError

    def _step_engine(
        self, ids: np.ndarray, actions: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """Step envs `ids`; (smm, rewards, terminated, truncated) in their order, and the first
        frames of the next episodes of those that ended (in order of `ids[done]`)."""
        raise NotImplementedError

    def _restart(self, ids: np.ndarray) -> np.ndarray:
        """End the running episodes of envs `ids` early; the first frames of their next ones."""
        raise NotImplementedError

    def close(self) -> None:
        """Release the engine (overridden by the backends that hold one)."""


class EnvPoolVecEnv(FootballVecEnv):
    """EnvPool's engine, run in a server process of its own (tscl/envs/football/engine_server.py).

    Why a process: EnvPool's football engine never returns its memory (about 44 MB per
    environment created, measured here, also after `close()`), and a job creates environments
    at every CMDP step (the thesis's evaluation alone is 1,100 per step). The server holds this
    batch's pools; closing the batch ends the process and the memory goes with it.
    """

    def __init__(
        self,
        scenarios: Sequence[str],
        seeds: Sequence[int],
        episode_limit: int = 0,
        threads: int | None = None,
    ):
        super().__init__(scenarios, seeds, episode_limit)
        try:
            import envpool  # noqa: F401  (fail here, with the install command, not in the server)
        except ImportError as error:
            raise MissingBackendError("envpool", error) from None
        from tscl.envs.football.engine_server import EngineClient

        self._engine = EngineClient(self._scenarios, self._seeds, threads or _threads())

    def _first_frames(self) -> np.ndarray:
        return self._engine.call("first_frames")

    def _step_engine(self, ids, actions):
        return self._engine.call("step", ids, actions)

    def _restart(self, ids):
        return self._engine.call("restart", ids)

    def close(self) -> None:
        self._engine.close()


class GFootballVecEnv(FootballVecEnv):
    """Google's FootballEnv, one per environment, stepped in turn.

    Seeding: environment i owns a numpy generator seeded with its seed; every episode's
    `game_engine_random_seed` is the next number it draws, so episodes are reproducible.
    """

    def __init__(self, scenarios: Sequence[str], seeds: Sequence[int], episode_limit: int = 0):
        super().__init__(scenarios, seeds, episode_limit)
        try:
            import six  # noqa: F401  (gfootball imports it without declaring it)
            from gfootball.env import config as gfootball_config
            from gfootball.env import football_env, observation_preprocessing
        except ImportError as error:
            raise MissingBackendError("gfootball", error) from None
        self._smm = observation_preprocessing.generate_smm
        self._generators = [np.random.default_rng(s) for s in self._seeds]
        self._configs, self._envs = [], []
        for name, generator in zip(self._scenarios, self._generators, strict=True):
            # The seed must be in the config from the start: Config() builds a scenario at once
            # and would otherwise fix `reverse_team_processing` from a random seed for good.
            cfg = gfootball_config.Config({
                "level": name, "action_set": "default", "players": ["agent:left_players=1"],
                "game_engine_random_seed": _engine_seed(generator),
            })  # fmt: skip
            self._configs.append(cfg)
            self._envs.append(football_env.FootballEnv(cfg))

    def engine_reset(self, i: int, engine_seed: int | None = None) -> np.ndarray:
        """Start a new episode of env i (engine seed: its generator's next, or the given one)."""
        if engine_seed is None:
            engine_seed = _engine_seed(self._generators[i])
        # What gfootball derives from a fresh config's seed, set anew for every episode (it
        # keeps the first episode's otherwise): which team the engine processes first.
        self._configs[i]["game_engine_random_seed"] = engine_seed
        self._configs[i]["reverse_team_processing"] = bool(engine_seed % 2)
        return self._smm(self._envs[i].reset())[0]

    def _first_frames(self) -> np.ndarray:
        return np.stack([self.engine_reset(i) for i in range(self.num_envs)])

    def _step_engine(self, ids, actions):
        n = len(ids)
        smm = np.empty((n, *SMM_SHAPE), dtype=np.uint8)
        rewards = np.zeros(n, dtype=np.float32)
        terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        first = []
        for slot, (i, action) in enumerate(zip(ids.tolist(), actions.tolist(), strict=True)):
            observation, reward, done, _ = self._envs[i].step(action)
            smm[slot] = self._smm(observation)[0]
            rewards[slot] = float(np.sum(reward))
            if done:
                # gfootball reports one `done`; ending at the scenario's frame limit is the
                # truncation, every other end (goal, lost ball, out of play) a termination
                # (`_frames` counts this frame only after `_step_engine` returns: hence + 1)
                limit = self._frames[i] + 1 >= max_frames(self._scenarios[i])
                truncated[slot], terminated[slot] = limit, not limit
                first.append(self.engine_reset(i))
        frames = np.stack(first) if first else np.empty((0, *SMM_SHAPE), dtype=np.uint8)
        return smm, rewards, terminated, truncated, frames

    def _restart(self, ids):
        return np.stack([self.engine_reset(i) for i in ids.tolist()])

    def close(self) -> None:
        for env in self._envs:
            env.close()


def _engine_seed(generator: np.random.Generator) -> int:
    return int(generator.integers(0, 2**31 - 1))


class FootballSuite(SuiteDefaults):
    """The `football` suite: the thesis's 11 scenarios, stacked SMM + previous action, 19 actions."""

    name = "football"
    backends = BACKENDS
    # what each backend imports, and how to install it (tscl.envs.suite.missing_install)
    requires: ClassVar[dict[str, tuple[str, str]]] = {
        backend: (backend, INSTALL_HINT[backend]) for backend in BACKENDS
    }
    tasks: tuple[str, ...] = tuple(FOOTBALL_SCENARIOS)
    obs_shape = (OBS_SIZE,)
    frame_shape = FRAME_SHAPE  # the image part of the observation (for the football CNN)
    extra_inputs = NUM_ACTIONS  # the one-hot previous action after it
    num_actions = NUM_ACTIONS
    eval_batch = EVAL_BATCH
    # Measured (docs/football.md, scripts/benchmarks/bench_memory.py --football-job all): a job
    # training and evaluating on one core peaked at 5.87 GB (worker and engine server); each
    # further evaluation process adds about 3.4 GB (a shard and its 40 engines).
    job_memory_gb = 6.0
    eval_process_memory_gb = 3.4
    # Every football job's defaults, the lowest layer of an experiment (under [defaults],
    # docs/experiments.md): the thesis's scenario defaults and its student,
    # tab:FixedHyperparameters. Checked by the parser as a file's values are.
    defaults: ClassVar[dict] = {
        "task": "Empty Goal Close",
        "target": "11 vs 11 hard",
        "student": {
            "learning_rate": 0.0011879, "discount": 0.997, "entropy_loss_coefficient": 0.00155,
            "gradient_norm_clip": 0.76, "value_loss_coefficient": 0.5, "gae_lambda": 0.95,
            "clipping_range": 0.115, "normalize_advantage": True, "minibatches": 4, "epochs": 2,
            "unroll_length": 512, "number_of_actors": 40, "network": "gfootball-cnn",
            # Not the thesis's: its minibatch of 5,120 stacked frames through the CNN peaked at
            # 15 GB; 128 at a time with accumulated gradients peaks at 2.95 GB, the same update
            # up to float rounding (scripts/benchmarks/bench_memory.py).
            "micro_batch": 128,
        },
    }  # fmt: skip

    def __init__(self, backend: str = DEFAULT_BACKEND, episode_limit: int = 0):
        self.backend = backend
        self.episode_limit = episode_limit

    def make_vec(
        self, tasks: Sequence[str], seeds: Sequence[int], autoreset: bool = True
    ) -> FootballVecEnv:
        """`autoreset` is accepted for the Suite protocol; the engines always reset (EnvPool
        resets inside its step)."""
        for task in tasks:
            check_task(self, task)
        scenarios = [FOOTBALL_SCENARIOS[t] for t in tasks]
        if self.backend == "envpool":
            return EnvPoolVecEnv(scenarios, seeds, self.episode_limit)
        return GFootballVecEnv(scenarios, seeds, self.episode_limit)

    def max_steps(self, task: str) -> int:
        check_task(self, task)
        frames = max_frames(FOOTBALL_SCENARIOS[task])
        return episode_cutoff(frames, self.episode_limit)
