"""The PPO update (Schulman et al. 2017, "Proximal Policy Optimization Algorithms", eq. 7 and 9):
clipped surrogate objective, squared-error value loss, entropy bonus, advantage normalisation
and gradient-norm clipping, in one function of (model, optimizer, batch, config)."""

from __future__ import annotations

from typing import NamedTuple

import torch
from torch import nn
from torch.nn import functional as F

from tscl.rl.config import PPOConfig


class NonFiniteLossError(RuntimeError):
    """The PPO loss became NaN or infinite: the job fails instead of training on garbage."""


class Batch(NamedTuple):
    """A flattened rollout, B = unroll_length * number_of_actors samples."""

    obs: torch.Tensor  # (B, *obs_shape) uint8
    actions: torch.Tensor  # (B,) int64
    log_probs: torch.Tensor  # (B,) log pi_old(a|s)
    values: torch.Tensor  # (B,) V_old(s)
    advantages: torch.Tensor  # (B,)
    returns: torch.Tensor  # (B,) advantages + values


def make_optimizer(model: nn.Module, config: PPOConfig) -> torch.optim.Optimizer:
    if config.optimizer != "adam":
        raise ValueError(f"unknown optimizer {config.optimizer!r}; valid optimizers: adam")
    # eps=1e-5 as in OpenAI baselines' PPO2 and CleanRL, rather than torch's 1e-8.
    return torch.optim.Adam(model.parameters(), lr=config.learning_rate, eps=1e-5)


def ppo_update(
    model: nn.Module,
    optimizer: torch.optim.Optimizer,
    batch: Batch,
    config: PPOConfig,
    generator: torch.Generator,
    learning_rate: float,
) -> dict[str, float]:
    """`config.epochs` passes over `batch` in `config.minibatches` shuffled minibatches.

    Returns the means over all minibatches of the losses and diagnostics.
    """
    for group in optimizer.param_groups:
        group["lr"] = learning_rate
    totals = dict.fromkeys(
        ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction", "grad_norm"), 0.0
    )
    count = 0
    size = batch.actions.shape[0]
    minibatch_size = max(1, size // config.minibatches)
    for _ in range(config.epochs):
        order = torch.randperm(size, generator=generator)
        for start in range(0, size - minibatch_size + 1, minibatch_size):
            idx = order[start : start + minibatch_size]
            logits, values = model(batch.obs[idx])
            log_probs_all = F.log_softmax(logits, dim=-1)
            log_probs = log_probs_all.gather(1, batch.actions[idx, None]).squeeze(1)
            entropy = -(log_probs_all.exp() * log_probs_all).sum(-1).mean()

            advantages = batch.advantages[idx]
            if config.normalize_advantage and advantages.numel() > 1:
                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
            log_ratio = log_probs - batch.log_probs[idx]
            ratio = log_ratio.exp()
            clipped = ratio.clamp(1.0 - config.clipping_range, 1.0 + config.clipping_range)
            policy_loss = torch.max(-advantages * ratio, -advantages * clipped).mean()
            value_loss = 0.5 * (values - batch.returns[idx]).pow(2).mean()
            loss = (
                policy_loss
                + config.value_loss_coefficient * value_loss
                - config.entropy_loss_coefficient * entropy
            )
            if not torch.isfinite(loss):
                raise NonFiniteLossError(f"PPO loss is {loss.item()}")

            optimizer.zero_grad(set_to_none=True)
            loss.backward()
            grad_norm = nn.utils.clip_grad_norm_(model.parameters(), config.gradient_norm_clip)
            optimizer.step()

            with torch.no_grad():
                totals["policy_loss"] += policy_loss.item()
                totals["value_loss"] += value_loss.item()
                totals["entropy"] += entropy.item()
                # The low-variance KL estimator (r - 1) - log r (Schulman, "Approximating KL").
                totals["approx_kl"] += ((ratio - 1) - log_ratio).mean().item()
                totals["clip_fraction"] += (
                    ((ratio - 1).abs() > config.clipping_range).float().mean().item()
                )
                totals["grad_norm"] += float(grad_norm)
            count += 1
    return {key: value / max(count, 1) for key, value in totals.items()}


def explained_variance(values: torch.Tensor, returns: torch.Tensor) -> float:
    """1 - Var[returns - values] / Var[returns]: 1 is a perfect critic, <= 0 an uninformative one."""
    variance = returns.var()
    if variance == 0:
        return float("nan")
    return float(1 - (returns - values).var() / variance)
