"""Generalized advantage estimation (Schulman et al. 2016, "High-dimensional continuous control
using generalized advantage estimation"), as a small pure function."""

from __future__ import annotations

import numpy as np


def gae(
    rewards: np.ndarray,
    values: np.ndarray,
    dones: np.ndarray,
    last_values: np.ndarray,
    discount: float,
    gae_lambda: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Advantages and returns for a (T, N) rollout.

    rewards[t], dones[t]: the reward of the action taken at t and whether the episode ended
    with it; values[t]: V(s_t); last_values: V(s_T) of the observation after the rollout.
    An ended episode (terminated or truncated alike) bootstraps nothing.
    delta_t = r_t + discount * V(s_{t+1}) * (1 - done_t) - V(s_t)
    A_t = delta_t + discount * gae_lambda * (1 - done_t) * A_{t+1};  returns = A + V.
    """
    steps = rewards.shape[0]
    advantages = np.zeros_like(rewards, dtype=np.float32)
    next_advantage = np.zeros_like(last_values, dtype=np.float32)
    next_values = last_values
    for t in reversed(range(steps)):
        not_done = 1.0 - dones[t].astype(np.float32)
        delta = rewards[t] + discount * next_values * not_done - values[t]
        next_advantage = delta + discount * gae_lambda * not_done * next_advantage
        advantages[t] = next_advantage
        next_values = values[t]
    return advantages, advantages + values
