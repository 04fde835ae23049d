import numpy as np
import pytest
import torch

from tscl.envs import get_suite
from tscl.rl.config import StudentConfig
from tscl.rl.evaluate import TaskEval, evaluate, fraction_solved, total_mean_return
from tscl.rl.student import make_student


@pytest.fixture(scope="module")
def model():
    return make_student(
        get_suite("minigrid"), StudentConfig(hidden_sizes=(32,)), torch.Generator().manual_seed(0)
    ).model


def test_evaluation_is_deterministic_per_seed_and_reports_every_task(model):
    suite = get_suite("minigrid")
    tasks = ["Empty-5x5", "MultiRoom-N2-S4", "FourRooms"]
    first = evaluate(model, suite, tasks, 6, seed=3)
    assert first == evaluate(model, suite, tasks, 6, seed=3)
    assert [r.task for r in first] == tasks
    assert all(r.episodes == 6 and r.std_return >= 0 for r in first)
    assert first != evaluate(model, suite, tasks, 6, seed=4)


def test_returns_match_a_one_by_one_replay(model):
    """Batched evaluation = running each episode alone with the same actions."""
    suite = get_suite("minigrid")
    result = evaluate(model, suite, ["Empty-5x5"], 3, seed=1, greedy=True)[0]
    from tscl.seeding import int_seeds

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


def test_summary_metrics_follow_the_evaluation_protocol():
    results = [
        TaskEval("a", 0.5, 0.1, 10),
        TaskEval("b", 0.0, 0.0, 10),
        TaskEval("c", 0.25, 0.2, 10),
    ]
    assert total_mean_return(results) == pytest.approx(0.75)
    assert fraction_solved(results) == pytest.approx(2 / 3)
    assert [r.solved for r in results] == [True, False, True]
