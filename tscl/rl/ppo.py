"""The PPO update (Schulman et al. 2017, "Proximal Policy Optimization Algorithms", eq. 7 and 9):
clipped surrogate objective, squared-error value loss, entropy bonus, advantage normalisation
and gradient-norm clipping, in one function of (model, optimizer, batch, config).

The objective is the thesis's (section "Proximal Policy Optimization"):
J^CLIP - c1 (V(s) - V_target(s))^2 + c2 H, as means over the minibatch, so the value term is
`value_loss_coefficient` x the mean squared error, as in Stable-Baselines3. OpenAI baselines
and CleanRL halve the squared error first (0.5 x mse x c1); tscl did too before
ALGORITHM_VERSION 3. That update is `value_loss_coefficient` / 2 here, exactly (docs/ppo.md)."""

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
            advantages = batch.advantages[idx]
            if config.normalize_advantage and advantages.numel() > 1:
                advantages = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
            optimizer.zero_grad(set_to_none=True)
            parts = _minibatch_losses(model, batch, idx, advantages, config)
            loss = parts["loss"]
            if not torch.isfinite(loss):
                raise NonFiniteLossError(f"PPO loss is {loss.item()}")
            grad_norm = nn.utils.clip_grad_norm_(model.parameters(), config.gradient_norm_clip)
            optimizer.step()
            for key in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"):
                totals[key] += float(parts[key])
            totals["grad_norm"] += float(grad_norm)
            count += 1
    return {key: value / max(count, 1) for key, value in totals.items()}


def _minibatch_losses(
    model: nn.Module,
    batch: Batch,
    idx: torch.Tensor,
    advantages: torch.Tensor,
    config: PPOConfig,
) -> dict[str, torch.Tensor]:
    """The minibatch's PPO loss (eq. 7 and 9 as means over the minibatch) with its gradients
    accumulated in `model`, and its diagnostics. With `config.micro_batch` > 0 the samples go
    through the network that many at a time; each part's sums are divided by the whole
    minibatch's size, so the parts add up to the same means (up to float rounding)."""
    size = idx.shape[0]
    step = config.micro_batch if 0 < config.micro_batch < size else size

    # One part: the plain means (bit for bit the update without micro-batches); several: sums
    # over the part divided by the minibatch's size.
    def mean(values: torch.Tensor) -> torch.Tensor:
        return values.mean() if step == size else values.sum() / size

    sums = dict.fromkeys(
        ("loss", "policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"), 0.0
    )
    for start in range(0, size, step):
        part = idx[start : start + step]
        logits, values = model(batch.obs[part])
        log_probs_all = F.log_softmax(logits, dim=-1)
        log_probs = log_probs_all.gather(1, batch.actions[part, None]).squeeze(1)
        entropy = mean(-(log_probs_all.exp() * log_probs_all).sum(-1))
        part_advantages = advantages[start : start + step]
        log_ratio = log_probs - batch.log_probs[part]
        ratio = log_ratio.exp()
        clipped = ratio.clamp(1.0 - config.clipping_range, 1.0 + config.clipping_range)
        policy_loss = mean(torch.max(-part_advantages * ratio, -part_advantages * clipped))
        value_loss = mean((values - batch.returns[part]).pow(2))  # (V - V_target)^2
        loss = (
            policy_loss
            + config.value_loss_coefficient * value_loss
            - config.entropy_loss_coefficient * entropy
        )
        if torch.isfinite(loss):  # a non-finite part is reported by the caller, not applied
            loss.backward()
        with torch.no_grad():
            sums["loss"] += loss.detach()
            sums["policy_loss"] += policy_loss.item()
            sums["value_loss"] += value_loss.item()
            sums["entropy"] += entropy.item()
            # The low-variance KL estimator (r - 1) - log r (Schulman, "Approximating KL").
            sums["approx_kl"] += mean((ratio - 1) - log_ratio).item()
            sums["clip_fraction"] += mean(
                ((ratio - 1).abs() > config.clipping_range).float()
            ).item()
    return sums


def explained_variance(values: torch.Tensor, returns: torch.Tensor) -> float:
    """1 - Var[returns - values] / Var[returns]: 1 is a perfect critic, <= 0 an uninformative one."""
    variance = returns.var()
    if variance == 0:
        return float("nan")
    return float(1 - (returns - values).var() / variance)
