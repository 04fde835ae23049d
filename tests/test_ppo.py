import math

import pytest
import torch

from tscl.rl.config import PPOConfig
from tscl.rl.networks import make_network
from tscl.rl.ppo import Batch, NonFiniteLossError, make_optimizer, ppo_update


def make_batch(model, size=32, advantages=None, seed=0):
    g = torch.Generator().manual_seed(seed)
    obs = torch.randint(0, 11, (size, 5, 5, 3), generator=g, dtype=torch.uint8)
    with torch.no_grad():
        logits, values = model(obs)
    actions = torch.randint(0, 4, (size,), generator=g)
    log_probs = torch.log_softmax(logits, -1).gather(1, actions[:, None]).squeeze(1)
    advantages = torch.randn(size, generator=g) if advantages is None else advantages
    return Batch(obs, actions, log_probs, values, advantages, advantages + values)


def test_update_moves_the_policy_toward_positive_advantages():
    torch.manual_seed(0)
    model = make_network("mlp", (5, 5, 3), 4, (32,), torch.Generator().manual_seed(0))
    config = PPOConfig(
        epochs=4, minibatches=2, learning_rate=1e-2, unroll_length=8, number_of_actors=4
    )
    batch = make_batch(model)
    stats = ppo_update(
        model, make_optimizer(model, config), batch, config, torch.Generator().manual_seed(0), 1e-2
    )
    with torch.no_grad():
        new_log_probs = (
            torch.log_softmax(model(batch.obs)[0], -1).gather(1, batch.actions[:, None]).squeeze(1)
        )
    change = new_log_probs - batch.log_probs
    # Actions with positive advantage became more likely on the whole, negative ones less.
    assert (change * batch.advantages).sum() > 0
    assert set(stats) == {
        "policy_loss",
        "value_loss",
        "entropy",
        "approx_kl",
        "clip_fraction",
        "grad_norm",
    }
    assert all(math.isfinite(v) for v in stats.values())
    assert stats["entropy"] > 0


def test_zero_advantage_and_exact_values_give_zero_policy_and_value_loss():
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    config = PPOConfig(
        epochs=1, minibatches=1, normalize_advantage=False, entropy_loss_coefficient=0.0
    )
    batch = make_batch(model, advantages=torch.zeros(32))
    stats = ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 0.0)
    assert stats["policy_loss"] == pytest.approx(0.0, abs=1e-7)
    assert stats["value_loss"] == pytest.approx(0.0, abs=1e-10)
    assert stats["clip_fraction"] == 0.0


def test_non_finite_loss_raises():
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    config = PPOConfig(epochs=1)
    batch = make_batch(model, advantages=torch.full((32,), float("nan")))
    with pytest.raises(NonFiniteLossError):
        ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 1e-3)
