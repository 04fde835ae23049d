"""The PPO student: a network, its optimizer, and training for a number of environment steps."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from tscl.envs.suite import Suite, VecEnv
from tscl.foundation.seeding import int_seeds, torch_generator
from tscl.rl.config import PPOConfig, StudentConfig, whole_rollouts
from tscl.rl.networks import ActorCritic, make_network
from tscl.rl.ppo import explained_variance, make_optimizer, ppo_update
from tscl.rl.rollout import EpisodeTracker, RewardBonus, collect_rollout


@dataclass
class Student:
    model: ActorCritic
    optimizer: torch.optim.Optimizer
    config: PPOConfig

    def state_dict(self) -> dict:
        return {"model": self.model.state_dict(), "optimizer": self.optimizer.state_dict()}

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])


def make_student(suite: Suite, config: StudentConfig, generator: torch.Generator) -> Student:
    """A freshly initialised student for `suite` (weights drawn from `generator`)."""
    model = make_network(
        config.network, suite.obs_shape, suite.num_actions, config.hidden_sizes, generator,
        frame_shape=suite.frame_shape,
    )  # fmt: skip
    return Student(model, make_optimizer(model, config), config)


def student_on_task(
    suite: Suite, task: str, config: StudentConfig, seed: int = 0, stream: str = "student"
) -> tuple[Student, VecEnv]:
    """A fresh student of `config` and one `task` environment per actor, seeded from (seed,
    stream): the setup of a training measurement (scripts/benchmarks/). Close the environments
    after use."""
    student = make_student(suite, config, torch_generator(seed, stream, "init"))
    env = suite.make_vec(
        [task] * config.number_of_actors,
        int_seeds(seed, stream, "env", count=config.number_of_actors),
    )
    return student, env


@dataclass(frozen=True)
class TrainStats:
    """What one call of `train` did, averaged over its PPO updates."""

    env_steps: int
    updates: int
    episodes: int
    mean_episode_return: float  # over episodes finished during this call; NaN if none
    policy_loss: float
    value_loss: float
    entropy: float
    approx_kl: float
    clip_fraction: float
    grad_norm: float
    explained_variance: float
    # over every rollout step of the call, the GAE advantages' mean of max(A, 0) and of |A|:
    # Prioritized Level Replay's task scores (tscl/teachers/replay.py)
    mean_positive_advantage: float = float("nan")
    mean_absolute_advantage: float = float("nan")


def train(
    student: Student,
    env: VecEnv,
    steps: int,
    generator: torch.Generator,
    reward_bonus: RewardBonus | None = None,
) -> TrainStats:
    """Train for at least `steps` environment steps, in whole rollouts of
    unroll_length * number_of_actors steps (10,240 with the thesis settings, so the thesis's
    10,000 student steps per CMDP step are one PPO update). Starts from `env.reset()`.
    """
    config = student.config
    updates = whole_rollouts(steps, config.unroll_length, env.num_envs)
    tracker = EpisodeTracker(env.num_envs)
    obs = env.reset()
    sums: dict[str, float] = {}
    for _ in range(updates):
        batch, obs = collect_rollout(
            student.model, env, obs, config, generator, tracker, reward_bonus
        )
        stats = ppo_update(
            student.model, student.optimizer, batch, config, generator, config.learning_rate
        )
        stats["explained_variance"] = explained_variance(batch.values, batch.returns)
        stats["mean_positive_advantage"] = float(batch.advantages.clamp(min=0).mean())
        stats["mean_absolute_advantage"] = float(batch.advantages.abs().mean())
        for key, value in stats.items():
            sums[key] = sums.get(key, 0.0) + value
    means = {key: value / updates for key, value in sums.items()}
    return TrainStats(
        env_steps=updates * config.unroll_length * env.num_envs,
        updates=updates,
        episodes=len(tracker.returns),
        mean_episode_return=float(np.mean(tracker.returns)) if tracker.returns else float("nan"),
        **means,
    )
