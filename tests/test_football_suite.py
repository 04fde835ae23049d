"""The football suite on the envpool backend (the PyPI wheel; CI installs it with tscl[football])."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest
import torch

from tscl.envs import get_suite
from tscl.envs.football.spaces import FRAME_SHAPE, NUM_ACTIONS, OBS_SIZE, split_observation
from tscl.envs.football.suite import FOOTBALL_SCENARIOS, EnvPoolVecEnv, MissingBackendError

pytest.importorskip("envpool", reason="the envpool backend needs: pip install 'tscl[football]'")

SHOT, RIGHT = 12, 5  # gfootball's default action set


def test_suite_has_the_thesis_scenarios():
    suite = get_suite("football")
    assert suite.tasks == (
        "Empty Goal Close", "Empty Goal", "Run to Score", "Pass and Shoot with Keeper",
        "Run Pass and Shoot with Keeper", "Easy Counter-Attack", "Hard Counter-Attack",
        "11 vs 11 lazy", "11 vs 11 easy", "11 vs 11 medium", "11 vs 11 hard",
    )  # fmt: skip
    assert FOOTBALL_SCENARIOS["11 vs 11 medium"] == "11_vs_11_stochastic"
    assert suite.num_actions == NUM_ACTIONS == 19
    assert suite.obs_shape == (72 * 96 * 16 + 19,)
    assert suite.max_steps("Empty Goal") == 400
    assert suite.max_steps("11 vs 11 lazy") == suite.max_steps("11 vs 11 hard") == 3000
    assert get_suite("football", episode_limit=100).max_steps("11 vs 11 hard") == 100


def test_unknown_backend_names_the_valid_ones():
    with pytest.raises(ValueError, match="valid backends: envpool, gfootball"):
        get_suite("football", "atari")


def test_missing_backend_names_the_install_command(monkeypatch):
    monkeypatch.setitem(sys.modules, "envpool", None)  # makes `import envpool` fail
    with pytest.raises(MissingBackendError, match=r"pip install 'tscl\[football\]'"):
        EnvPoolVecEnv(["academy_empty_goal"], [0])


def test_reset_stacks_four_copies_of_the_first_frame_and_no_previous_action():
    obs = get_suite("football").make_vec(["Empty Goal", "Run to Score"], [1, 2]).reset()
    assert obs.shape == (2, OBS_SIZE) and obs.dtype == np.uint8
    frames, previous = split_observation(obs)
    assert frames.shape == (2, *FRAME_SHAPE) and np.shares_memory(frames, obs)
    assert set(np.unique(frames)) == {0, 255}
    for k in range(1, 4):
        np.testing.assert_array_equal(frames[..., 4 * k : 4 * k + 4], frames[..., :4])
    assert not previous.any()
    # every layer is present: both teams, the ball, the active player
    assert all(frames[0, :, :, c].any() for c in range(4))


def test_step_shifts_the_stack_and_records_the_previous_action():
    env = get_suite("football").make_vec(["Run to Score"] * 3, [1, 2, 3])
    before = env.reset().copy()
    actions = np.array([RIGHT, SHOT, 0])
    after, rewards, terminated, truncated = env.step(actions)
    assert rewards.dtype == np.float32 and not (terminated | truncated).any()
    old, _ = split_observation(before)
    new, previous = split_observation(after)
    np.testing.assert_array_equal(new[..., :12], old[..., 4:])
    np.testing.assert_array_equal(previous.argmax(1), actions)
    assert (previous.sum(1) == 1).all()


def _play(env, policy, steps):
    obs = env.reset().copy()
    out = [obs]
    for t in range(steps):
        obs, reward, terminated, truncated = env.step(policy(t))
        out.append(np.concatenate([obs.reshape(env.num_envs, -1),
                                   reward[:, None].view(np.uint8),
                                   terminated[:, None], truncated[:, None]], axis=1))  # fmt: skip
    return np.stack(out[1:])


def test_a_goal_gives_plus_one_ends_the_episode_and_the_next_observation_starts_anew():
    suite = get_suite("football")
    env = suite.make_vec(["Empty Goal Close"], [0])
    first = env.reset().copy()
    rewards = []
    for t in range(60):  # run toward the goal, then shoot until the episode ends
        obs, reward, terminated, truncated = env.step(np.array([RIGHT if t < 4 else SHOT]))
        rewards.append(float(reward[0]))
        if terminated[0] or truncated[0]:
            break
    assert terminated[0] and rewards[-1] == 1.0 and sum(rewards) == 1.0
    # the returned observation is the next episode's first: same start, no previous action
    np.testing.assert_array_equal(obs, first)


@pytest.mark.slow
def test_same_seeds_same_episodes_whatever_the_batch_and_thread_count(monkeypatch):
    suite = get_suite("football")
    rng = np.random.default_rng(0)
    actions = rng.integers(0, NUM_ACTIONS, (120, 3))
    a = _play(suite.make_vec(["Run to Score"] * 3, [4, 5, 6]), lambda t: actions[t], 120)
    monkeypatch.setenv("TSCL_FOOTBALL_THREADS", "2")
    b = _play(suite.make_vec(["Run to Score"] * 3, [4, 5, 6]), lambda t: actions[t], 120)
    np.testing.assert_array_equal(a, b)
    # env seeded 5 alone, with the same actions, plays the same episodes as in the batch
    c = _play(suite.make_vec(["Run to Score"], [5]), lambda t: actions[t, 1:2], 120)
    np.testing.assert_array_equal(a[:, 1], c[:, 0])
    d = _play(suite.make_vec(["Run to Score"] * 3, [4, 9, 6]), lambda t: actions[t], 120)
    assert not np.array_equal(a[:, 1], d[:, 1])


@pytest.mark.slow
def test_stepping_a_subset_of_a_mixed_batch():
    suite = get_suite("football")
    tasks = ["Empty Goal", "11 vs 11 easy", "Empty Goal", "Hard Counter-Attack"]
    full = suite.make_vec(tasks, [1, 2, 3, 4])
    part = suite.make_vec(tasks, [1, 2, 3, 4])
    full.reset(), part.reset()
    for _ in range(5):
        full_obs, _, _, _ = full.step(np.full(4, RIGHT))
        obs, _, _, _ = part.step(np.full(2, RIGHT), np.array([3, 0]))
    np.testing.assert_array_equal(obs, full_obs[[3, 0]])
    # the environments left out did not move
    untouched = suite.make_vec(tasks, [1, 2, 3, 4]).reset()
    np.testing.assert_array_equal(part.step(np.zeros(1, int), np.array([1]))[0][:, :100],
                                  untouched[[1], :100])  # fmt: skip


def test_episode_limit_truncates_and_restarts():
    # (an academy scenario: its start is fixed; a full game's kick-off team is drawn)
    env = get_suite("football", episode_limit=10).make_vec(["Empty Goal"], [0])
    first = env.reset().copy()
    for t in range(10):
        obs, _, terminated, truncated = env.step(np.array([0]))
        assert bool(truncated[0]) == (t == 9) and not terminated[0]
    np.testing.assert_array_equal(obs, first)


def test_the_football_student_network():
    from tscl.rl.config import StudentConfig
    from tscl.rl.networks import count_parameters
    from tscl.rl.student import make_student

    suite = get_suite("football")
    student = make_student(
        suite, StudentConfig(network="gfootball-cnn"), torch.Generator().manual_seed(0)
    )
    assert count_parameters(student.model) == 401_732
    obs = torch.from_numpy(suite.make_vec(["Empty Goal"] * 2, [0, 1]).reset().copy())
    logits, value = student.model(obs)
    assert logits.shape == (2, 19) and value.shape == (2,)
    moved = obs.clone()
    moved[:, -19 + SHOT] = 1  # the previous action is an input: changing it changes the output
    assert not torch.equal(student.model(moved)[0], logits)


def test_same_max_pool_matches_tensorflow_same_padding():
    from tscl.rl.networks import _same_max_pool

    x = -torch.arange(1, 1 + 9 * 72, dtype=torch.float32).reshape(1, 1, 9, 72)
    y = _same_max_pool(x)
    assert y.shape == (1, 1, 5, 36)  # ceil(n / 2)
    # TF SAME for n=72: no padding before, one cell after; for n=9: one before, one after.
    # Window of output (0, 0) covers rows -1..1 and columns 0..2; its max is x[0, 0].
    assert y[0, 0, 0, 0] == x[0, 0, 0, 0]
    assert y[0, 0, 1, 1] == x[0, 0, 1, 2]
    assert torch.isfinite(y).all()  # a padded cell is never the maximum


def explicit_same_max_pool(x: torch.Tensor) -> torch.Tensor:
    """SAME max pooling as TensorFlow defines it: pad with -inf (the extra cell of an even
    side at its end), then a plain 3x3 stride-2 pool."""
    pads = []
    for size in (x.shape[3], x.shape[2]):  # F.pad wants the last axis first
        total = max((math.ceil(size / 2) - 1) * 2 + 3 - size, 0)
        pads += [total // 2, total - total // 2]
    return torch.nn.functional.max_pool2d(torch.nn.functional.pad(x, pads, value=-math.inf), 3, 2)


@pytest.mark.parametrize(
    "shape", [(2, 4, 72, 96), (2, 8, 36, 48), (2, 8, 9, 12), (2, 3, 5, 6), (1, 2, 7, 8)]
)
@pytest.mark.parametrize("values", ["random", "ties"])
def test_same_max_pool_is_the_explicitly_padded_pool_bit_for_bit(shape, values):
    """Forward and backward: the football student's rows do not change with the faster pool,
    also where windows hold equal maxima (frames of 0 and 255)."""
    from tscl.rl.networks import _same_max_pool

    generator = torch.Generator().manual_seed(sum(shape))
    if values == "random":
        base = torch.rand(shape, generator=generator)
    else:
        base = torch.randint(0, 2, shape, generator=generator).float()
    ours, reference = base.clone().requires_grad_(), base.clone().requires_grad_()
    out, expected = _same_max_pool(ours), explicit_same_max_pool(reference)
    assert torch.equal(out, expected)
    weights = torch.rand(out.shape, generator=generator)
    (out * weights).sum().backward()
    (expected * weights).sum().backward()
    assert torch.equal(ours.grad, reference.grad)
