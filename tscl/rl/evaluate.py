"""The evaluation protocol (thesis "Evaluation Protocol"): N episodes on each task, per task the
mean and standard deviation of the return and whether it is solved (mean return > 0); overall
the total mean return (the sum over tasks) and the fraction of tasks solved.

Every episode is independent of every other: episode e of task k starts from its own level seed
and draws its actions from its own stream of uniforms, both derived from (evaluation seed, task,
episode), and its logits come from a row-independent forward pass (tscl/rl/eval_policy.py). So
an episode's trajectory depends only on the model and its own seeds: not on the batch it runs
in, the batch size, or how many processes share the evaluation, and any split of the episodes
gives the same rows.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import closing
from dataclasses import dataclass
from typing import Protocol

import numba
import numpy as np
import torch

from tscl.envs.suite import Suite, check_task, incremental
from tscl.foundation.seeding import int_seeds, numpy_generator
from tscl.rl.eval_policy import row_policy
from tscl.rl.networks import ActorCritic


@dataclass(frozen=True)
class TaskEval:
    task: str
    mean_return: float
    std_return: float  # population standard deviation over the episodes
    episodes: int
    # the fraction of episodes with a positive return (MiniGrid: reached the goal; football:
    # won), the success probability of the `learnability` teacher; NaN where not computed
    success_rate: float = float("nan")

    @property
    def solved(self) -> bool:
        return self.mean_return > 0


def total_mean_return(results: Sequence[TaskEval]) -> float:
    return float(sum(r.mean_return for r in results))


def fraction_solved(results: Sequence[TaskEval]) -> float:
    return sum(r.solved for r in results) / len(results) if results else float("nan")


@dataclass(frozen=True)
class Episode:
    """One evaluation episode: its task, the seed of its level, the seed of its action stream."""

    task: str
    level_seed: int
    action_seed: int


class EpisodePool(Protocol):
    """What `evaluate` needs of a pool of processes (tscl.rl.eval_shards.EvalPool, which
    imports this module: the protocol keeps the two from importing each other)."""

    def episode_returns(
        self,
        model: ActorCritic,
        suite: Suite,
        plan: Sequence[Episode],
        greedy: bool = False,
        batch_cap: int | None = None,
    ) -> np.ndarray: ...


def episode_plan(suite: Suite, tasks: Sequence[str], episodes: int, seed: int) -> list[Episode]:
    """The episodes of an evaluation, task by task. Episode e of task k (k its index in the
    suite) plays level int_seeds(seed, "episode", k)[e] with actions from stream
    int_seeds(seed, "actions", k)[e], so a task's episodes do not depend on which other tasks
    are evaluated with it, nor on how many episodes follow."""
    plan = []
    for task in tasks:
        index = check_task(suite, task)
        levels = int_seeds(seed, "episode", index, count=episodes)
        actions = int_seeds(seed, "actions", index, count=episodes)
        plan += [Episode(task, lv, ac) for lv, ac in zip(levels, actions, strict=True)]
    return plan


def sample_from_uniforms(logits: np.ndarray, uniforms: np.ndarray) -> np.ndarray:
    """Inverse-CDF sampling, row by row: the action a with cdf(a-1) <= u < cdf(a) of
    softmax(logits), computed in float64 so each row is independent of the others."""
    shifted = _shifted(logits)
    # numpy's exp, the rest compiled: the sums and comparisons are the same in either, but an
    # exp's last bit can differ between libraries
    return _invert_cdf(np.exp(shifted, out=shifted), uniforms)


@numba.njit(cache=True, nogil=True)
def _shifted(logits):
    """Per row, logits - their maximum in float64 (exact: a float32 maximum and float32 values
    widened to float64), in one pass instead of numpy's three."""
    rows, actions = logits.shape
    shifted = np.empty((rows, actions), dtype=np.float64)
    for i in range(rows):
        largest = logits[i, 0]
        for a in range(1, actions):
            value = logits[i, a]
            if value > largest or value != value:  # a NaN propagates, as in numpy's max
                largest = value
        for a in range(actions):
            shifted[i, a] = np.float64(logits[i, a]) - np.float64(largest)
    return shifted


@numba.njit(cache=True, nogil=True)
def _invert_cdf(weights, uniforms):
    """Per row: how many of the running sums of `weights` are <= u * their total (at most the
    last action), the running sums accumulated left to right as numpy's cumsum does."""
    rows, actions = weights.shape
    chosen = np.empty(rows, dtype=np.int64)
    cumulative = np.empty(actions, dtype=np.float64)
    for i in range(rows):
        total = 0.0
        for a in range(actions):
            total += weights[i, a]
            cumulative[a] = total
        threshold = uniforms[i] * total
        below = 0
        for a in range(actions):
            below += cumulative[a] <= threshold
        chosen[i] = min(below, actions - 1)
    return chosen


@torch.no_grad()
def episode_returns(
    model: ActorCritic,
    suite: Suite,
    plan: Sequence[Episode],
    greedy: bool = False,
    batch_cap: int | None = None,
) -> np.ndarray:
    """The return of every episode of `plan`, in order, running at most `batch_cap` at once
    (default: the suite's `eval_batch`, else all). The cap changes the speed, never a return."""
    cap = batch_cap or suite.eval_batch or len(plan)
    returns = np.zeros(len(plan), dtype=np.float64)
    for start in range(0, len(plan), cap):
        returns[start : start + cap] = _play(model, suite, plan[start : start + cap], greedy)
    return returns


def _play(model: ActorCritic, suite: Suite, plan: Sequence[Episode], greedy: bool) -> np.ndarray:
    """One episode per entry of `plan`, all stepped together until each has ended."""
    count = len(plan)
    limits = [suite.max_steps(e.task) for e in plan]
    # The episode's own stream: one uniform per step it can take.
    uniforms = np.zeros((count, max(limits)), dtype=np.float64)
    if not greedy:
        for i, episode in enumerate(plan):
            uniforms[i, : limits[i]] = numpy_generator(episode.action_seed).random(limits[i])
    policy = row_policy(model, count, suite.obs_dtype)
    returns = np.zeros(count, dtype=np.float64)
    live = np.arange(count)
    tasks, seeds = [e.task for e in plan], [e.level_seed for e in plan]
    # All observations in one buffer, read in place: minigrid's backends keep one and say what
    # each step changed (IncrementalVecEnv); any other VecEnv is wrapped (BufferedVecEnv)
    with closing(incremental(suite.make_vec(tasks, seeds, autoreset=False))) as env:
        policy.start(live, env.reset())
        changed = None if env.changed_cells is None else np.zeros((count, 2), dtype=np.int64)
        t = 0
        while live.size:
            logits = policy.logits(live, env.observations, changed, by_slot=True)
            if greedy:
                actions = logits.argmax(axis=1)
            else:
                actions = sample_from_uniforms(logits, uniforms[live, t])
            _, rewards, terminated, truncated = env.step(actions, live, observe=False)
            returns[live] += rewards
            running = ~(terminated | truncated)
            live = live[running]
            changed = None if env.changed_cells is None else env.changed_cells[running]
            t += 1
    return returns


def evaluate(
    model: ActorCritic,
    suite: Suite,
    tasks: Sequence[str],
    episodes: int,
    seed: int,
    greedy: bool = False,
    batch_cap: int | None = None,
    pool: EpisodePool | None = None,
) -> list[TaskEval]:
    """Evaluate `model` for `episodes` episodes on each of `tasks` (plan: `episode_plan`).

    Actions are sampled from the policy (greedy=False, the default) or its argmax.
    `pool` (tscl/rl/eval_shards.py) spreads the episodes over its processes.
    Deterministic for a given (model, tasks, episodes, seed), whatever `batch_cap` and `pool`.
    """
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    plan = episode_plan(suite, tasks, episodes, seed)
    if pool is not None:
        returns = pool.episode_returns(model, suite, plan, greedy, batch_cap)
    else:
        returns = episode_returns(model, suite, plan, greedy, batch_cap)
    return summarize(tasks, returns.reshape(len(tasks), episodes))


def summarize(tasks: Sequence[str], returns: np.ndarray) -> list[TaskEval]:
    """Per task (rows of `returns`, one column per episode): mean, population std and the
    fraction of episodes with a positive return."""
    return [
        TaskEval(task, float(r.mean()), float(r.std()), r.size, float((r > 0).mean()))
        for task, r in zip(tasks, returns, strict=True)
    ]
