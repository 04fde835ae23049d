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


def test_micro_batches_give_the_same_update_up_to_float_rounding():
    """Gradient accumulation over parts of a minibatch (student.micro_batch) computes the same
    means as the whole minibatch: weights and diagnostics agree to float32 rounding, and the
    whole-minibatch path (micro_batch = 0, or >= the minibatch) is unchanged bit for bit."""
    from tscl.rl.config import StudentConfig

    generator = torch.Generator().manual_seed(0)
    n = 96
    batch = Batch(
        obs=torch.randint(0, 11, (n, 25, 25, 3), generator=generator, dtype=torch.uint8),
        actions=torch.randint(0, 6, (n,), generator=generator),
        log_probs=torch.full((n,), -1.79),
        values=torch.randn(n, generator=generator),
        advantages=torch.randn(n, generator=generator),
        returns=torch.randn(n, generator=generator),
    )
    results = {}
    for micro in (0, 10, 48, 1000):
        config = StudentConfig(hidden_sizes=(32,), minibatches=2, micro_batch=micro)
        model = make_network("mlp", (25, 25, 3), 6, (32,), torch.Generator().manual_seed(1))
        optimizer = make_optimizer(model, config)
        stats = ppo_update(model, optimizer, batch, config, torch.Generator().manual_seed(2), 3e-4)
        results[micro] = (torch.cat([p.detach().flatten() for p in model.parameters()]), stats)
    whole_weights, whole_stats = results[0]
    assert torch.equal(results[1000][0], whole_weights) and results[1000][1] == whole_stats
    assert torch.allclose(results[48][0], whole_weights, atol=1e-6)  # one part per minibatch
    weights, stats = results[10]  # 10 does not divide the minibatch of 48: a short last part
    assert not torch.equal(weights, whole_weights)  # different rounding, so really parts
    assert torch.allclose(weights, whole_weights, atol=1e-6)
    for key, value in whole_stats.items():
        assert stats[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key
