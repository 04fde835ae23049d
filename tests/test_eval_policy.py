"""The evaluation forward pass: each row a function of its own input, the MLP's incremental
first layer exact, and the logits within a stated bound of the plain float32 forward pass."""

import numpy as np
import pytest
import torch

from tscl.envs import get_suite
from tscl.foundation.seeding import int_seeds
from tscl.rl.config import StudentConfig
from tscl.rl.eval_policy import (
    CHUNK_ROWS,
    ChunkedPolicy,
    IncrementalMLPPolicy,
    chunked,
    fixed_point_shift,
    row_policy,
)
from tscl.rl.student import make_student

SUITE = get_suite("minigrid")


def _model(network="mlp", seed=0, hidden=(192, 192)):
    config = StudentConfig(network=network, hidden_sizes=hidden)
    return make_student(SUITE, config, torch.Generator().manual_seed(seed)).model


def _observations(count, seed=0):
    """Real observations: `count` random-action steps of DoorKey-8x8 and KeyCorridor-S3R1."""
    env = SUITE.make_vec(["DoorKey-8x8", "KeyCorridor-S3R1"], int_seeds(seed, "obs", count=2))
    rng = np.random.default_rng(seed)
    rows = [env.reset().copy()]
    while sum(len(r) for r in rows) < count:
        rows.append(env.step(rng.integers(0, 6, 2))[0].copy())
    return np.concatenate(rows)[:count]


def test_a_plain_float32_product_does_depend_on_the_batch_size():
    """Why fixed chunks exist: if this ever stops failing, the chunks are merely harmless."""
    generator = torch.Generator().manual_seed(0)
    weight, rows = (
        torch.randn(192, 192, generator=generator),
        torch.randn(64, 192, generator=generator),
    )
    alone = [torch.mm(rows[:1], weight)[0]] * 63
    batched = [torch.mm(rows[:m], weight)[0] for m in range(2, 65)]
    assert any(not torch.equal(a, b) for a, b in zip(alone, batched, strict=True))


def test_chunked_rows_do_not_depend_on_their_companions():
    generator = torch.Generator().manual_seed(1)
    layer = torch.nn.Linear(192, 192)
    rows = torch.randn(150, 192, generator=generator)
    with torch.no_grad():
        whole = chunked(layer, rows)
        for count in (1, 7, CHUNK_ROWS, 149):
            assert torch.equal(chunked(layer, rows[:count]), whole[:count])
        order = torch.randperm(150, generator=generator)
        assert torch.equal(chunked(layer, rows[order]), whole[order])


def test_fixed_point_weights_keep_every_sum_exact_in_float64():
    weight = torch.tensor([[0.75, -0.001], [3.0, 2.0**-30]])
    shift = fixed_point_shift(weight, inputs=1875)
    # by hand: headroom ceil(log2(256)) + ceil(log2(2 * 1875 + 1)) = 8 + 12 bits, so weights get
    # 53 - 20 = 33 bits; the largest weight 3.0 needs ceil(log2(3)) = 2 of them: shift 31
    assert shift == 31
    # 2 (largest weight <= 2**2) ... the sum of 1875 + 9 products of 255 stays below 2**53
    assert 2.0 ** (shift + 2) * 255 * (2 * 1875 + 1) <= 2.0**53
    assert 2.0 ** (shift + 3) * 255 * (2 * 1875 + 1) > 2.0**53 / 2  # and uses the room
    assert fixed_point_shift(torch.zeros(2, 2), 10) == 0


# 200 fresh recomputes: 3.7 s alone, 5.2 s in the quick part on an AMD EPYC vCPU
@pytest.mark.slow
def test_incremental_first_layer_equals_a_full_recompute_bit_for_bit():
    model = _model()
    obs = _observations(400)
    slots = np.arange(2)
    incremental = IncrementalMLPPolicy(model, 2)
    fresh_each_step = []
    incremental.start(slots, obs[:2])
    steps = [incremental.logits(slots, obs[:2])]
    fresh_each_step.append(steps[0])
    for t in range(2, 400, 2):
        steps.append(incremental.logits(slots, obs[t : t + 2]))
        fresh = IncrementalMLPPolicy(model, 2)
        fresh.start(slots, obs[t : t + 2])
        fresh_each_step.append(fresh.logits(slots, obs[t : t + 2]))
    assert all(np.array_equal(a, b) for a, b in zip(steps, fresh_each_step, strict=True))


def test_changed_cell_hints_give_the_same_logits_as_comparing_every_input():
    model = _model()
    env = SUITE.make_vec(["DoorKey-5x5"] * 3, int_seeds(2, "hint", count=3))
    hinted, compared = IncrementalMLPPolicy(model, 3), IncrementalMLPPolicy(model, 3)
    slots = np.arange(3)
    obs = env.reset().copy()
    hinted.start(slots, obs)
    compared.start(slots, obs)
    rng = np.random.default_rng(0)
    for _ in range(60):  # DoorKey-5x5 episodes last 250 steps: no episode ends here
        obs, _, term, trunc = env.step(rng.integers(0, 6, 3))
        assert not (term | trunc).any()
        a = hinted.logits(slots, obs, env.changed_cells)
        b = compared.logits(slots, obs)
        assert np.array_equal(a, b)


@pytest.mark.parametrize("hidden", [(192, 192), (64,)])
def test_mlp_logits_stay_within_float32_rounding_of_the_plain_forward_pass(hidden):
    """The documented bound: |logit difference| <= 1e-5 (the logits are O(0.1) at init and
    O(10) after training; float32 rounding of a 1,875-term sum alone is about 1e-6 relative)."""
    for seed in range(3):
        model = _model(seed=seed, hidden=hidden)
        with torch.no_grad():  # a trained-looking first layer: larger, uneven weights
            model.torso[1].weight.mul_(torch.linspace(0.1, 30, 1875))
        obs = _observations(200, seed)
        policy = IncrementalMLPPolicy(model, len(obs))
        policy.start(np.arange(len(obs)), obs)
        ours = policy.logits(np.arange(len(obs)), obs)
        with torch.no_grad():
            plain = model(torch.from_numpy(obs))[0].numpy()
        assert np.abs(ours - plain).max() <= 1e-5 * max(1.0, np.abs(plain).max())


def test_networks_other_than_the_mlp_use_fixed_chunks():
    model = _model("cnn")
    policy = row_policy(model, 10)
    assert isinstance(policy, ChunkedPolicy)
    obs = _observations(9)
    policy.start(np.arange(9), obs)
    whole = policy.logits(np.arange(9), obs)
    assert np.array_equal(policy.logits(np.arange(3), obs[:3]), whole[:3])
    assert isinstance(row_policy(_model(), 4), IncrementalMLPPolicy)


def _turning_observations():
    """DoorKey-5x5 seen while the agent turns left eight times: every observation after the
    fourth repeats one the episode has already seen (the agent's direction is its only change)."""
    env = SUITE.make_vec(["DoorKey-5x5"], int_seeds(4, "turns", count=1))
    observations, cells = [env.reset().copy()], []
    for _ in range(8):
        obs, *_ = env.step(np.array([0]))
        observations.append(obs.copy())
        cells.append(env.changed_cells.copy())
    return observations, cells


def test_the_memo_recalls_seen_observations_instead_of_recomputing_them():
    observations, cells = _turning_observations()
    slots = np.arange(1)
    with_memo = IncrementalMLPPolicy(_model(), 1)
    without = IncrementalMLPPolicy(_model(), 1, memo_entries=0)
    tail_rows = []
    plain_tail = with_memo._tail
    with_memo._tail = lambda rows: tail_rows.append(rows.shape[0]) or plain_tail(rows)
    with_memo.start(slots, observations[0])
    without.start(slots, observations[0])
    for obs, changed in zip(observations[1:], cells, strict=True):
        assert np.array_equal(
            with_memo.logits(slots, obs, changed), without.logits(slots, obs, changed)
        )
    # four directions: the start and three turns run the network, the next five are recalled
    assert len(tail_rows) == 4


def test_fingerprints_updated_from_changes_equal_the_fingerprint_of_the_whole_observation():
    observations, cells = _turning_observations()
    slots = np.arange(1)
    policy = IncrementalMLPPolicy(_model(), 1)
    policy.start(slots, observations[0])
    for obs, changed in zip(observations[1:], cells, strict=True):
        policy.logits(slots, obs, changed)
        fresh = IncrementalMLPPolicy(_model(), 1)
        fresh.start(slots, obs)
        assert np.array_equal(policy.fingerprint, fresh.fingerprint)
    # the four directions: four different fingerprints
    firsts = []
    for obs in observations[:4]:
        fresh = IncrementalMLPPolicy(_model(), 1)
        fresh.start(slots, obs)
        firsts.append(tuple(fresh.fingerprint[0]))
    assert len(set(firsts)) == 4


def test_a_restarted_slot_forgets_its_memo():
    observations, cells = _turning_observations()
    policy = IncrementalMLPPolicy(_model(), 1)
    policy.start(np.arange(1), observations[0])
    for obs, changed in zip(observations[1:4], cells[:3], strict=True):
        policy.logits(np.arange(1), obs, changed)
    assert policy.memo_filled.sum() == 4
    # a new episode in the slot: only its own first observation is remembered
    policy.start(np.arange(1), observations[1])
    assert policy.memo_filled.sum() == 1


def test_memo_entries_must_be_a_power_of_two():
    with pytest.raises(ValueError, match="power of two"):
        IncrementalMLPPolicy(_model(), 1, memo_entries=24)


def test_evaluation_returns_are_the_same_with_and_without_the_memo(monkeypatch):
    from tscl.rl import evaluate as evaluation

    model = _model()
    plan = evaluation.episode_plan(SUITE, ["DoorKey-6x6", "FourRooms", "KeyCorridor-S3R1"], 8, 3)
    with_memo = evaluation.episode_returns(model, SUITE, plan)
    monkeypatch.setattr(
        evaluation,
        "row_policy",
        lambda m, slots, dtype: IncrementalMLPPolicy(m, slots, memo_entries=0),
    )
    assert np.array_equal(evaluation.episode_returns(model, SUITE, plan), with_memo)
