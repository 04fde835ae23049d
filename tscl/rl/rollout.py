"""Rollout collection: `unroll_length` steps of every actor of a VecEnv under the current policy."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch

from tscl.envs.suite import VecEnv
from tscl.rl.config import PPOConfig
from tscl.rl.gae import gae
from tscl.rl.networks import ActorCritic
from tscl.rl.ppo import Batch

# A reward bonus computed from the observation the action was taken in (thesis "Transfer
# Method": r_i + v_prev(s_i) for value-function reward shaping). (N, *obs) uint8 -> (N,) float.
RewardBonus = Callable[[torch.Tensor], torch.Tensor]


@dataclass
class EpisodeTracker:
    """Running return and length per actor; finished episodes are appended to the lists."""

    num_envs: int
    running_return: np.ndarray = field(init=False)
    running_length: np.ndarray = field(init=False)
    returns: list[float] = field(default_factory=list)
    lengths: list[int] = field(default_factory=list)

    def __post_init__(self) -> None:
        self.running_return = np.zeros(self.num_envs, dtype=np.float64)
        self.running_length = np.zeros(self.num_envs, dtype=np.int64)

    def add(self, rewards: np.ndarray, dones: np.ndarray) -> None:
        self.running_return += rewards
        self.running_length += 1
        for i in np.flatnonzero(dones):
            self.returns.append(float(self.running_return[i]))
            self.lengths.append(int(self.running_length[i]))
        self.running_return[dones] = 0.0
        self.running_length[dones] = 0


def sample_actions(logits: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """One action per row of `logits`, drawn from softmax(logits) with an explicit generator."""
    return torch.multinomial(torch.softmax(logits, dim=-1), 1, generator=generator).squeeze(1)


@torch.no_grad()
def collect_rollout(
    model: ActorCritic,
    env: VecEnv,
    obs: np.ndarray,
    config: PPOConfig,
    generator: torch.Generator,
    tracker: EpisodeTracker,
    reward_bonus: RewardBonus | None = None,
) -> tuple[Batch, np.ndarray]:
    """Run the policy for `config.unroll_length` steps from `obs`; returns (batch, next obs)."""
    steps, n = config.unroll_length, env.num_envs
    obs_buffer = np.empty((steps, n, *obs.shape[1:]), dtype=obs.dtype)
    actions = torch.empty((steps, n), dtype=torch.int64)
    log_probs = torch.empty((steps, n))
    values = np.empty((steps, n), dtype=np.float32)
    rewards = np.empty((steps, n), dtype=np.float32)
    dones = np.empty((steps, n), dtype=bool)
    for t in range(steps):
        obs_buffer[t] = obs
        obs_t = torch.from_numpy(obs_buffer[t])
        logits, value = model(obs_t)
        action = sample_actions(logits, generator)
        actions[t] = action
        log_probs[t] = torch.log_softmax(logits, -1).gather(1, action[:, None]).squeeze(1)
        values[t] = value.numpy()
        obs, reward, terminated, truncated = env.step(action.numpy())
        done = terminated | truncated
        tracker.add(reward, done)
        if reward_bonus is not None:
            reward = reward + reward_bonus(obs_t).numpy()
        rewards[t], dones[t] = reward, done
    last_values = model.value(torch.from_numpy(obs)).numpy()
    advantages, returns = gae(
        rewards, values, dones, last_values, config.discount, config.gae_lambda
    )
    batch = Batch(
        obs=torch.from_numpy(obs_buffer.reshape(steps * n, *obs.shape[1:])),
        actions=actions.reshape(-1),
        log_probs=log_probs.reshape(-1),
        values=torch.from_numpy(values.reshape(-1)),
        advantages=torch.from_numpy(advantages.reshape(-1)),
        returns=torch.from_numpy(returns.reshape(-1)),
    )
    return batch, obs
