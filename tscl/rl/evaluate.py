"""The evaluation protocol (thesis "Evaluation Protocol"): N episodes on each task, per task the
mean and standard deviation of the return and whether it is solved (mean return > 0); overall
the total mean return (the sum over tasks) and the fraction of tasks solved.

All episodes of all tasks run as one batch: one policy forward pass per step for every live
episode; an episode that ends drops out of the batch.
"""

from __future__ import annotations

from collections.abc import Sequence
from contextlib import closing
from dataclasses import dataclass

import numpy as np
import torch

from tscl.envs.suite import Suite, VecEnv, check_task
from tscl.rl.networks import ActorCritic
from tscl.rl.rollout import sample_actions
from tscl.seeding import int_seeds, torch_generator


@dataclass(frozen=True)
class TaskEval:
    task: str
    mean_return: float
    std_return: float  # population standard deviation over the episodes
    episodes: int

    @property
    def solved(self) -> bool:
        return self.mean_return > 0


def total_mean_return(results: Sequence[TaskEval]) -> float:
    return float(sum(r.mean_return for r in results))


def fraction_solved(results: Sequence[TaskEval]) -> float:
    return sum(r.solved for r in results) / len(results) if results else float("nan")


@torch.no_grad()
def evaluate(
    model: ActorCritic,
    suite: Suite,
    tasks: Sequence[str],
    episodes: int,
    seed: int,
    greedy: bool = False,
) -> list[TaskEval]:
    """Evaluate `model` for `episodes` episodes on each of `tasks`.

    Episode e of task k starts from the seed int_seeds(seed, "episode", suite index of k)[e], so
    a task's episodes do not depend on which other tasks are evaluated with it. Actions are
    sampled from the policy (greedy=False, the default) or its argmax; sampling draws from one
    generator derived from `seed`. Deterministic for a given (model, tasks, episodes, seed).
    """
    if episodes < 1:
        raise ValueError("episodes must be >= 1")
    env_tasks: list[str] = []
    env_seeds: list[int] = []
    for task in tasks:
        index = check_task(suite, task)
        env_tasks += [task] * episodes
        env_seeds += int_seeds(seed, "episode", index, count=episodes)
    generator = torch_generator(seed, "actions")
    returns = np.zeros(len(env_tasks), dtype=np.float64)
    # A suite whose environments are heavy (football) caps how many run at once; the cap is a
    # constant of the suite, so the batches, and with them the action stream, are the same on
    # every machine.
    chunk = getattr(suite, "eval_batch", None) or len(env_tasks)
    for start in range(0, len(env_tasks), chunk):
        stop = min(start + chunk, len(env_tasks))
        with closing(suite.make_vec(env_tasks[start:stop], env_seeds[start:stop])) as env:
            returns[start:stop] = _run_episodes(model, env, generator, greedy)
    per_task = returns.reshape(len(tasks), episodes)
    return [
        TaskEval(task, float(r.mean()), float(r.std()), episodes)
        for task, r in zip(tasks, per_task, strict=True)
    ]


def _run_episodes(
    model: ActorCritic, env: VecEnv, generator: torch.Generator, greedy: bool
) -> np.ndarray:
    """One episode in each environment of `env`; their returns."""
    returns = np.zeros(env.num_envs, dtype=np.float64)
    live = np.arange(env.num_envs)
    obs = env.reset().copy()
    while live.size:
        logits = model(torch.from_numpy(obs))[0]
        actions = logits.argmax(-1) if greedy else sample_actions(logits, generator)
        obs, rewards, terminated, truncated = env.step(actions.numpy(), live)
        returns[live] += rewards
        running = ~(terminated | truncated)
        live, obs = live[running], obs[running]
    return returns
