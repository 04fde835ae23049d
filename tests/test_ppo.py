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
        # around log(1/6), so that some ratios fall outside the clip range and some inside
        log_probs=-1.79 + 0.4 * torch.randn(n, generator=generator),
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
    assert 0 < whole_stats["clip_fraction"] < 1  # the parts' clip fractions add up
    for key, value in whole_stats.items():
        assert stats[key] == pytest.approx(value, rel=1e-4, abs=1e-6), key


def _ratio_batch(model, ratios, advantages, returns_offset=0.0):
    """A batch whose old log-probabilities make pi_new / pi_old equal `ratios` exactly."""
    size = len(ratios)
    g = torch.Generator().manual_seed(3)
    obs = torch.randint(0, 11, (size, 5, 5, 3), generator=g, dtype=torch.uint8)
    actions = torch.arange(size) % 4
    with torch.no_grad():
        logits, values = model(obs)
    log_probs = torch.log_softmax(logits, -1).gather(1, actions[:, None]).squeeze(1)
    old = log_probs - torch.log(torch.tensor(ratios))
    advantages = torch.tensor(advantages)
    return Batch(obs, actions, old, values, advantages, values + returns_offset), logits


def test_policy_loss_is_the_clipped_surrogate_by_hand():
    """Clip range 0.2, four samples (ratio, advantage): loss_i = max(-A r, -A clip(r, 0.8, 1.2))
    (1.5, +1): max(-1.5, -1.2) = -1.2    (1.5, -1): max(1.5, 1.2) = 1.5
    (0.5, +1): max(-0.5, -0.8) = -0.5    (0.5, -1): max(0.5, 0.8) = 0.8
    mean 0.15 (the unclipped surrogate would give 0). Every ratio is outside [0.8, 1.2]: clip
    fraction 1. Values equal returns - 2: value loss (V - V_target)^2 = 2^2 = 4 (the thesis's
    c1 (V - V_target)^2, section "Proximal Policy Optimization"; not half of it)."""
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    config = PPOConfig(epochs=1, minibatches=1, normalize_advantage=False, clipping_range=0.2)
    batch, logits = _ratio_batch(model, [1.5, 1.5, 0.5, 0.5], [1.0, -1.0, 1.0, -1.0], 2.0)
    stats = ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 0.0)
    assert stats["policy_loss"] == pytest.approx(0.15, abs=1e-6)
    assert stats["clip_fraction"] == 1.0
    assert stats["value_loss"] == pytest.approx(4.0, rel=1e-6)
    probabilities = torch.softmax(logits, -1)
    entropy = float(-(probabilities * probabilities.log()).sum(-1).mean())
    assert stats["entropy"] == pytest.approx(entropy, rel=1e-6)
    # (r - 1) - log r, averaged: the KL estimate
    kl = sum((r - 1) - math.log(r) for r in (1.5, 1.5, 0.5, 0.5)) / 4
    assert stats["approx_kl"] == pytest.approx(kl, rel=1e-5)


def test_loss_weights_the_value_and_entropy_terms_by_their_coefficients():
    """Inside the clip range with zero advantages the policy term is 0, so the total loss's
    gradient is c_v * grad(value loss) - c_e * grad(entropy): checked against autograd of that
    expression written out here."""
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    config = PPOConfig(
        epochs=1, minibatches=1, normalize_advantage=False, value_loss_coefficient=0.7,
        entropy_loss_coefficient=0.3, gradient_norm_clip=1e9,
    )  # fmt: skip
    batch, _ = _ratio_batch(model, [1.0] * 4, [0.0] * 4, 1.0)
    ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 0.0)
    got = [p.grad.clone() for p in model.parameters()]
    model.zero_grad()
    logits, values = model(batch.obs)
    log_p = torch.log_softmax(logits, -1)
    entropy = -(log_p.exp() * log_p).sum(-1).mean()
    (0.7 * (values - batch.returns).pow(2).mean() - 0.3 * entropy).backward()
    for a, b in zip(got, (p.grad for p in model.parameters()), strict=True):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-7)


def test_half_the_coefficient_is_the_halved_loss_of_algorithm_version_2_bit_for_bit():
    """Before ALGORITHM_VERSION 3 the value term was c1 x 0.5 x mse (OpenAI baselines'
    convention). Scaling by a power of two is exact in floating point, so c1 / 2 under the
    thesis's loss is that update bit for bit: the old student stays one parameter away."""
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    config = PPOConfig(
        epochs=1, minibatches=1, normalize_advantage=False, value_loss_coefficient=0.25,
        entropy_loss_coefficient=0.3, gradient_norm_clip=1e9,
    )  # fmt: skip
    batch, _ = _ratio_batch(model, [1.1, 0.9, 1.0, 1.3], [0.5, -1.0, 2.0, 0.1], 1.5)
    ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 0.0)
    got = [p.grad.clone() for p in model.parameters()]
    model.zero_grad()
    order = torch.randperm(4, generator=torch.Generator())  # the update's minibatch order
    logits, values = model(batch.obs[order])
    log_p = torch.log_softmax(logits, -1)
    log_prob = log_p.gather(1, batch.actions[order, None]).squeeze(1)
    ratio = (log_prob - batch.log_probs[order]).exp()
    clipped = ratio.clamp(0.8, 1.2)
    advantages = batch.advantages[order]
    policy = torch.max(-advantages * ratio, -advantages * clipped).mean()
    entropy = -(log_p.exp() * log_p).sum(-1).mean()
    old_value_loss = 0.5 * (values - batch.returns[order]).pow(2).mean()  # version 2's line
    (policy + 0.5 * old_value_loss - 0.3 * entropy).backward()
    for a, b in zip(got, (p.grad for p in model.parameters()), strict=True):
        assert torch.equal(a, b)


def test_gradients_are_clipped_to_the_configured_norm():
    """Large advantages make a gradient far above the clip norm: the reported grad_norm is the
    norm before clipping, and the gradient the optimizer used has exactly the clip norm."""
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    config = PPOConfig(epochs=1, minibatches=1, normalize_advantage=False, gradient_norm_clip=0.5)
    batch, _ = _ratio_batch(model, [1.0] * 4, [100.0, -100.0, 50.0, -50.0])
    stats = ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 0.0)
    applied = torch.cat([p.grad.flatten() for p in model.parameters()]).norm()
    assert stats["grad_norm"] > 10 * 0.5
    assert float(applied) == pytest.approx(0.5, rel=1e-5)


def test_explained_variance_by_hand():
    """1 - Var[returns - values] / Var[returns]. returns (1, 2, 3, 5), values (1, 2, 3, 4): the
    squared deviations sum to 8.75 for the returns and 0.75 for the residual (0, 0, 0, 1), so
    EV = 1 - 0.75 / 8.75 = 32/35; a perfect critic gives 1, a constant one 0, and constant
    returns (nothing to explain) NaN."""
    from tscl.rl.ppo import explained_variance

    returns = torch.tensor([1.0, 2.0, 3.0, 5.0])
    assert explained_variance(torch.tensor([1.0, 2.0, 3.0, 4.0]), returns) == pytest.approx(32 / 35)
    assert explained_variance(returns.clone(), returns) == 1.0
    assert explained_variance(torch.full((4,), 7.0), returns) == pytest.approx(0.0, abs=1e-7)
    assert math.isnan(explained_variance(returns, torch.full((4,), 2.0)))


def test_the_optimizer_is_adam_with_the_configured_learning_rate():
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    optimizer = make_optimizer(model, PPOConfig(learning_rate=0.0123))
    assert isinstance(optimizer, torch.optim.Adam)
    assert optimizer.param_groups[0]["lr"] == 0.0123
    assert optimizer.param_groups[0]["eps"] == 1e-5
    with pytest.raises(ValueError, match="unknown optimizer 'sgd'; valid optimizers: adam"):
        make_optimizer(model, PPOConfig(optimizer="sgd"))


def _recording_losses(monkeypatch):
    """Wrap ppo._minibatch_losses: every call's advantages and returned parts, in order."""
    from tscl.rl import ppo

    calls = []
    real = ppo._minibatch_losses

    def record(model, batch, idx, advantages, config):
        parts = real(model, batch, idx, advantages, config)
        calls.append((idx.clone(), advantages.clone(), parts))
        return parts

    monkeypatch.setattr(ppo, "_minibatch_losses", record)
    return calls


def test_advantages_are_normalised_within_each_minibatch(monkeypatch):
    """Advantages (1, 3) in one minibatch: mean 2, sample standard deviation sqrt(2), so
    (-1/sqrt(2), +1/sqrt(2)) (up to the 1e-8 in the denominator); off, they pass unchanged;
    a minibatch of one sample is left as it is (its standard deviation is undefined)."""
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    batch = make_batch(model, size=2, advantages=torch.tensor([1.0, 3.0]))
    for normalize, expected in ((True, [-(0.5**0.5), 0.5**0.5]), (False, [1.0, 3.0])):
        calls = _recording_losses(monkeypatch)
        config = PPOConfig(epochs=1, minibatches=1, normalize_advantage=normalize)
        ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 0.0)
        (idx, advantages, _), *_ = calls
        by_sample = dict(zip(idx.tolist(), advantages.tolist(), strict=True))
        assert [by_sample[0], by_sample[1]] == pytest.approx(expected, abs=1e-6)
    calls = _recording_losses(monkeypatch)
    config = PPOConfig(epochs=1, minibatches=2, normalize_advantage=True)
    ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 0.0)
    assert sorted(float(a) for _, a, _ in calls) == [1.0, 3.0]


def test_reported_statistics_are_means_over_every_minibatch_update(monkeypatch):
    """2 epochs x 3 minibatches: six updates, and each reported number is the mean of the six
    (the train table's loss, entropy, KL, clip fraction and gradient norm)."""
    calls = _recording_losses(monkeypatch)
    norms = []
    real_clip = torch.nn.utils.clip_grad_norm_

    def clip(parameters, max_norm):
        norms.append(float(real_clip(parameters, max_norm)))
        return torch.tensor(norms[-1])

    monkeypatch.setattr(torch.nn.utils, "clip_grad_norm_", clip)
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    # a batch of 30 samples (15 steps x 2 actors): three minibatches of 10
    config = PPOConfig(
        epochs=2, minibatches=3, learning_rate=1e-2, unroll_length=15, number_of_actors=2
    )
    batch = make_batch(model, size=30)
    stats = ppo_update(model, make_optimizer(model, config), batch, config, torch.Generator(), 1e-2)
    assert len(calls) == len(norms) == 6
    for key in ("policy_loss", "value_loss", "entropy", "approx_kl", "clip_fraction"):
        assert stats[key] == pytest.approx(sum(float(p[key]) for *_, p in calls) / 6, rel=1e-12)
    assert stats["grad_norm"] == pytest.approx(sum(norms) / 6, rel=1e-12)
    assert len({float(p["value_loss"]) for *_, p in calls}) == 6  # six different updates


def test_a_non_finite_first_micro_batch_fails_the_update():
    """A NaN return in a sample of the first micro-batch only: the whole minibatch's loss is NaN
    and the update raises, though the later parts are finite."""
    model = make_network("mlp", (5, 5, 3), 4, (16,), torch.Generator().manual_seed(0))
    config = PPOConfig(epochs=1, minibatches=1, micro_batch=8, normalize_advantage=False)
    batch = make_batch(model, size=32)
    first = int(torch.randperm(32, generator=torch.Generator().manual_seed(5))[0])
    returns = batch.returns.clone()
    returns[first] = float("nan")
    batch = batch._replace(returns=returns)
    with pytest.raises(NonFiniteLossError, match="PPO loss is nan"):
        ppo_update(
            model, make_optimizer(model, config), batch, config,
            torch.Generator().manual_seed(5), 1e-3,
        )  # fmt: skip
