import numpy as np
import pytest
import torch
from helpers import replay_alone

from tscl.envs import get_suite
from tscl.foundation.seeding import int_seeds
from tscl.rl.config import StudentConfig
from tscl.rl.evaluate import (
    TaskEval,
    episode_plan,
    episode_returns,
    evaluate,
    fraction_solved,
    sample_from_uniforms,
    total_mean_return,
)
from tscl.rl.student import make_student

pytestmark = pytest.mark.xdist_group("evaluate")  # its module fixtures run once


@pytest.fixture(scope="module")
def model():
    return make_student(
        get_suite("minigrid"), StudentConfig(hidden_sizes=(32,)), torch.Generator().manual_seed(0)
    ).model


@pytest.mark.slow  # every task's evaluation, twice: 6.7 s in CI
def test_evaluation_is_deterministic_per_seed_and_reports_every_task(model):
    suite = get_suite("minigrid")
    tasks = ["Empty-5x5", "MultiRoom-N2-S4", "FourRooms"]
    first = evaluate(model, suite, tasks, 6, seed=3)
    assert first == evaluate(model, suite, tasks, 6, seed=3)
    assert [r.task for r in first] == tasks
    assert all(r.episodes == 6 and r.std_return >= 0 for r in first)
    assert first != evaluate(model, suite, tasks, 6, seed=4)


def test_each_episode_replays_alone_from_its_own_level_and_action_stream(model):
    """Batched evaluation = running each episode alone with its own seeds. The replay uses the
    plain float32 forward pass, so it could differ in a near-tie of the cdf: it does not here."""
    suite = get_suite("minigrid")
    tasks = ["Empty-5x5", "MultiRoom-N2-S4"]
    with torch.no_grad():
        model.policy_head.weight.mul_(100)  # a decisive policy, so episodes reach the goal
        try:
            results = evaluate(model, suite, tasks, 4, seed=1)
            for k, (task, result) in enumerate(zip(tasks, results, strict=True)):
                index = suite.tasks.index(task)
                levels = int_seeds(1, "episode", index, count=4)
                streams = int_seeds(1, "actions", index, count=4)
                returns = [
                    replay_alone(model, suite, task, lv, ac)[0]
                    for lv, ac in zip(levels, streams, strict=True)
                ]
                assert result.mean_return == pytest.approx(np.mean(returns), abs=1e-12), k
                assert result.std_return == pytest.approx(np.std(returns), abs=1e-12)
        finally:
            model.policy_head.weight.div_(100)


def test_greedy_evaluation_takes_the_argmax(model):
    suite = get_suite("minigrid")
    result = evaluate(model, suite, ["Empty-5x5"], 3, seed=1, greedy=True)[0]
    returns = []
    for seed in int_seeds(1, "episode", 0, count=3):
        env = suite.make_vec(["Empty-5x5"], [seed])
        obs, total, done = env.reset(), 0.0, False
        while not done:
            action = model(torch.from_numpy(obs))[0].argmax(-1).numpy()
            obs, reward, term, trunc = env.step(action)
            total += float(reward[0])
            done = bool(term[0] or trunc[0])
        returns.append(total)
    assert result.mean_return == pytest.approx(np.mean(returns))
    assert result.std_return == pytest.approx(np.std(returns))


def test_rows_do_not_depend_on_the_batch_cap(model):
    """Batch caps of 1, 7 and unlimited give the same return in every episode, bit for bit."""
    suite = get_suite("minigrid")
    with torch.no_grad():
        model.policy_head.weight.mul_(30)  # some episodes end early, so batches shrink unevenly
        try:
            plan = episode_plan(suite, ["Empty-5x5", "DoorKey-5x5", "FourRooms"], 5, seed=7)
            unlimited = episode_returns(model, suite, plan)
            assert (unlimited > 0).any()
            for cap in (1, 7):
                assert np.array_equal(episode_returns(model, suite, plan, batch_cap=cap), unlimited)
            # and on the order of the episodes: the plan reversed gives the returns reversed
            reversed_returns = episode_returns(model, suite, plan[::-1], batch_cap=7)
            assert np.array_equal(reversed_returns, unlimited[::-1])
        finally:
            model.policy_head.weight.div_(30)


def test_inverse_cdf_sampling_follows_the_softmax():
    logits = np.array([[0.0, np.log(3.0), 0.0], [5.0, -100.0, -100.0]], dtype=np.float32)
    # row 0: probabilities 0.2, 0.6, 0.2 -> cdf 0.2, 0.8, 1.0
    u = np.array([0.0, 0.1999, 0.2001, 0.7999, 0.8001, 0.999999])
    actions = sample_from_uniforms(np.repeat(logits[:1], 6, 0), u)
    assert actions.tolist() == [0, 0, 1, 1, 2, 2]
    assert sample_from_uniforms(logits[1:], np.array([0.99])).tolist() == [0]
    draws = sample_from_uniforms(
        np.repeat(logits[:1], 20000, 0), np.random.default_rng(0).random(20000)
    )
    assert np.bincount(draws, minlength=3) / 20000 == pytest.approx([0.2, 0.6, 0.2], abs=0.01)


def test_sampling_equals_the_numpy_inverse_cdf_on_every_row():
    """The compiled running sums are numpy's cumsum, sum for sum: 100,000 random rows (and
    uniforms at the edges) pick the same actions as the plain numpy formula."""
    rng = np.random.default_rng(1)
    logits = (rng.standard_normal((100_000, 6)) * rng.uniform(0.1, 20, (100_000, 1))).astype(
        np.float32
    )
    u = rng.random(100_000)
    u[:3] = [0.0, 1 - 2**-53, 0.5]
    shifted = logits.astype(np.float64) - logits.max(axis=1, keepdims=True)
    cumulative = np.cumsum(np.exp(shifted), axis=1)
    expected = np.minimum((cumulative <= u[:, None] * cumulative[:, -1:]).sum(axis=1), 5)
    assert np.array_equal(sample_from_uniforms(logits, u), expected)


def test_the_compiled_shift_is_numpys_including_nan_and_infinities():
    """The compiled per-row `logits - max` equals numpy's, NaN propagating through the maximum
    as in numpy (a diverged student's rows sample as they did with numpy's formula)."""
    from tscl.rl.evaluate import _shifted

    logits = np.random.default_rng(2).standard_normal((50, 6)).astype(np.float32)
    logits[1, 3] = logits[2, 0] = np.nan
    logits[3] = np.nan
    logits[4, 5], logits[5, 0] = np.inf, -np.inf
    with np.errstate(invalid="ignore"):  # inf - inf
        expected = logits.astype(np.float64) - logits.max(axis=1, keepdims=True)
    np.testing.assert_array_equal(_shifted(logits), expected)


def test_summary_metrics_follow_the_evaluation_protocol():
    results = [
        TaskEval("a", 0.5, 0.1, 10),
        TaskEval("b", 0.0, 0.0, 10),
        TaskEval("c", 0.25, 0.2, 10),
    ]
    assert total_mean_return(results) == pytest.approx(0.75)
    assert fraction_solved(results) == pytest.approx(2 / 3)
    assert [r.solved for r in results] == [True, False, True]


def test_episode_seeds_follow_the_documented_derivation():
    """docs/evaluation.md: episode e of task k (its index in the suite) plays level
    int_seeds(seed, "episode", k)[e] with actions from int_seeds(seed, "actions", k)[e]; so a
    task's episodes are its own whichever tasks are evaluated with it."""
    suite = get_suite("minigrid")
    plan = episode_plan(suite, ["DoorKey-5x5", "Empty-6x6"], 3, seed=7)
    for task, episodes in (("DoorKey-5x5", plan[:3]), ("Empty-6x6", plan[3:])):
        k = suite.tasks.index(task)
        assert [e.task for e in episodes] == [task] * 3
        assert [e.level_seed for e in episodes] == list(int_seeds(7, "episode", k, count=3))
        assert [e.action_seed for e in episodes] == list(int_seeds(7, "actions", k, count=3))
    assert episode_plan(suite, ["Empty-6x6"], 3, seed=7) == plan[3:]
    assert {e.level_seed for e in plan[:3]}.isdisjoint(e.level_seed for e in plan[3:])


def test_one_episode_per_task_is_an_evaluation_and_none_is_refused(model):
    suite = get_suite("minigrid")
    (result,) = evaluate(model, suite, ["Empty-5x5"], 1, seed=0)
    assert result.episodes == 1 and result.std_return == 0.0
    with pytest.raises(ValueError, match="episodes must be >= 1"):
        evaluate(model, suite, ["Empty-5x5"], 0, seed=0)


def test_the_fraction_solved_of_no_tasks_is_undefined():
    assert np.isnan(fraction_solved([]))
