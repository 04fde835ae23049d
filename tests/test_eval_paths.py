"""One evaluation, every path (docs/testing.md, "Seams"): for each student network, each
MiniGrid backend, batch caps of 1, 7 and 64, one or two processes, with or without an episode
limit, and sampled or greedy actions, every episode's return equals an unbatched reference that
plays it alone with the model's plain forward pass on the reference backend (the minigrid
package). `EVALUATION_OPTIONS` names every option an evaluation takes, with the case that
varies it; an option added to `evaluate`, `episode_returns`, the pool or `get_suite` without
one fails `test_every_option_of_an_evaluation_has_a_case`.

The evaluation's fast paths (the per-slot reads of the array backend, the MLP's incremental
first layer, the CNN's fixed chunks, shards that rebuild the suite in another process) are each
taken by some networks and settings only; a path that one network takes and the reference
never sees is what this module closes.
"""

from __future__ import annotations

import importlib.util
import itertools

import pytest
import torch
from helpers import replay_alone

from tscl.envs import get_suite
from tscl.rl.config import StudentConfig
from tscl.rl.eval_shards import EvalPool
from tscl.rl.evaluate import episode_plan, episode_returns
from tscl.rl.student import make_student

pytestmark = pytest.mark.xdist_group("eval_paths")  # one pool and one reference per module

# Tasks whose episodes end at very different times (a goal a few steps away, a locked door, a
# corridor), under a policy decisive enough that some reach their goal, one on its last step.
TASKS = ("Empty-5x5", "DoorKey-5x5", "MultiRoom-N2-S4", "KeyCorridor-S3R1")
EPISODES = 4
# The CNN's episodes per task: half the MLP's, since its forward pass is most of the slow part's
# time here (12 combinations of 15-25 s each with 4); 2 per task still end at 6 different
# times without a limit and 3 with it, and reach the goal (the test below checks it)
CNN_EPISODES = 2
LIMIT = 60  # an episode limit under most tasks' own: it truncates some episodes, not all
PLAN_SEED = 2
# The greedy cases' plan: the decisive model's greedy episodes never reach a goal, so sampled
# and greedy returns differ only where a sampled episode does; under this plan seed some do in
# each half of a 2-process pool's shards (episodes 0, 2, ... and 1, 3, ...), with and without
# the limit, so that a shard that ignored `greedy` would show
GREEDY_PLAN_SEED = 11
NETWORKS = ("mlp", "cnn")


def decisive_model(suite, network: str):
    config = StudentConfig(network=network, hidden_sizes=(32,))
    model = make_student(suite, config, torch.Generator().manual_seed(5)).model
    with torch.no_grad():
        model.policy_head.weight.mul_(3)
    return model


def episodes(network: str) -> int:
    return CNN_EPISODES if network == "cnn" else EPISODES


@pytest.fixture(scope="module")
def pool():
    with EvalPool(2) as shared:
        yield shared


class References(dict):
    """{(network, episode limit[, greedy, plan seed]): (model, [(return, steps)] per episode of
    the plan)}, each computed when first asked for (the CNN's only by the slow tests that use
    it); sampled under PLAN_SEED unless the key says otherwise."""

    def __missing__(self, key):
        network, limit, greedy, plan_seed = (*key, False, PLAN_SEED)[:4] if len(key) == 2 else key
        suite = get_suite("minigrid", "minigrid", episode_limit=limit)
        model = decisive_model(suite, network)
        plan = episode_plan(suite, TASKS, episodes(network), seed=plan_seed)
        self[key] = (
            model,
            [replay_alone(model, suite, e.task, e.level_seed, e.action_seed, greedy) for e in plan],
        )
        return self[key]


@pytest.fixture(scope="module")
def reference():
    return References()


@pytest.mark.parametrize("network", ["mlp", pytest.param("cnn", marks=pytest.mark.slow)])
def test_the_reference_episodes_end_at_different_times_and_some_succeed(network, reference):
    """Otherwise the comparison below could not tell a wrong step count or reward."""
    for limit in (0, LIMIT):
        _, episodes = reference[network, limit]
        lengths = {steps for _, steps in episodes}
        assert len(lengths) >= 3, (network, limit, lengths)
        if limit:
            assert max(lengths) == LIMIT, (network, lengths)
        assert any(r > 0 for r, _ in episodes), (network, limit, episodes)


def paths() -> list:
    """Every combination, the CNN's in the slow part; the CNN one episode at a time only with
    the limit (without it, 20 s a combination, and the path is the same)."""
    combinations = []
    for network, limit, backend, batch_cap, processes in itertools.product(
        NETWORKS, (0, LIMIT), ("arrays", "minigrid"), (1, 7, 64), (1, 2)
    ):
        if network == "cnn" and batch_cap == 1 and not limit:
            continue
        marks = [pytest.mark.slow] if network == "cnn" else []
        combinations.append(
            pytest.param(network, limit, backend, batch_cap, processes, marks=marks)
        )
    return combinations


@pytest.mark.parametrize(("network", "limit", "backend", "batch_cap", "processes"), paths())
def test_every_path_gives_the_reference_returns(
    network, limit, backend, batch_cap, processes, reference, pool
):
    model, expected = reference[network, limit]
    suite = get_suite("minigrid", backend, episode_limit=limit)
    plan = episode_plan(suite, TASKS, episodes(network), seed=PLAN_SEED)
    if processes == 1:
        returns = episode_returns(model, suite, plan, batch_cap=batch_cap)
    else:
        returns = pool.episode_returns(model, suite, plan, batch_cap=batch_cap)
    assert returns.tolist() == [r for r, _ in expected]


def greedy_paths() -> list:
    """Greedy actions on each backend, both process counts, a cap that splits the plan, with
    and without the limit. The MLP's only: greedy or not is decided after the logits, in the
    loop both networks share (tscl.rl.evaluate._play); the networks' own paths are above."""
    return [
        pytest.param("mlp", limit, backend, 7, processes)
        for limit, backend, processes in itertools.product((0, LIMIT), ("arrays", "minigrid"), (1, 2))
    ]  # fmt: skip


@pytest.mark.parametrize(("network", "limit", "backend", "batch_cap", "processes"), greedy_paths())
def test_greedy_evaluation_gives_the_reference_returns_on_every_path(
    network, limit, backend, batch_cap, processes, reference, pool
):
    model, expected = reference[network, limit, True, GREEDY_PLAN_SEED]
    sampled = reference[network, limit, False, GREEDY_PLAN_SEED][1]
    for shard in (slice(0, None, 2), slice(1, None, 2)):  # the comparison can tell them apart
        assert [r for r, _ in expected[shard]] != [r for r, _ in sampled[shard]]
    suite = get_suite("minigrid", backend, episode_limit=limit)
    plan = episode_plan(suite, TASKS, episodes(network), seed=GREEDY_PLAN_SEED)
    play = episode_returns if processes == 1 else pool.episode_returns
    returns = play(model, suite, plan, greedy=True, batch_cap=batch_cap)
    assert returns.tolist() == [r for r, _ in expected]


@pytest.mark.parametrize("greedy", [False, True])
def test_evaluate_summarises_the_reference_episodes_in_process_and_in_the_pool(
    greedy, reference, pool
):
    """`evaluate` itself (the plan, the pool, the per-task summary) over the same episodes."""
    import numpy as np

    from tscl.rl.evaluate import evaluate

    model, expected = reference["mlp", LIMIT, greedy, GREEDY_PLAN_SEED]
    suite = get_suite("minigrid", "arrays", episode_limit=LIMIT)
    per_task = np.array([r for r, _ in expected]).reshape(len(TASKS), EPISODES)
    for shared in (None, pool):
        found = evaluate(
            model, suite, TASKS, EPISODES, GREEDY_PLAN_SEED, greedy, batch_cap=7, pool=shared
        )
        assert [t.task for t in found] == list(TASKS)
        assert [t.mean_return for t in found] == per_task.mean(axis=1).tolist()
        assert [t.std_return for t in found] == per_task.std(axis=1).tolist()


def test_a_gymnasium_suites_own_tasks_give_the_episodes_played_alone(pool):
    """`get_suite(..., tasks=...)`: a gymnasium task set (here two MiniGrid tasks through
    gymnasium.make) batched, capped and in the pool, sampled and greedy, against each episode
    played alone through the same suite."""
    from tscl.envs.suite import TaskDefinition

    definitions = (TaskDefinition("Empty-5x5", "MiniGrid-Empty-5x5-v0"),
                   TaskDefinition("DoorKey-5x5", "MiniGrid-DoorKey-5x5-v0"))  # fmt: skip
    suite = get_suite("gymnasium", episode_limit=LIMIT, tasks=definitions)
    model = decisive_model(suite, "mlp")
    plan = episode_plan(suite, suite.tasks, 3, seed=2)
    for greedy in (False, True):
        expected = [replay_alone(model, suite, e.task, e.level_seed, e.action_seed, greedy)[0]
                    for e in plan]  # fmt: skip
        assert any(r > 0 for r in expected) or greedy
        for play in (episode_returns, pool.episode_returns):
            assert play(model, suite, plan, greedy=greedy, batch_cap=4).tolist() == expected


# Every option an evaluation takes, with the test that varies it against the reference (the
# model, the suite, the plan, the tasks, episodes and seed are what is evaluated, not options).
EVALUATION_OPTIONS = {
    "greedy": "test_greedy_evaluation_gives_the_reference_returns_on_every_path",
    "batch_cap": "test_every_path_gives_the_reference_returns (1, 7, 64)",
    "pool": "test_every_path_gives_the_reference_returns (processes 1 and 2)",
    "episode_limit": "test_every_path_gives_the_reference_returns (0 and LIMIT)",
    "backend": "test_every_path_gives_the_reference_returns (arrays and minigrid)",
    "suite": "test_the_plain_vecenv_path_gives_the_reference_returns (football's VecEnv kind)",
    "tasks": "test_a_gymnasium_suites_own_tasks_give_the_episodes_played_alone",
}
EVALUATED = {"self", "model", "plan", "tasks", "episodes", "seed", "name"}


def test_every_option_of_an_evaluation_has_a_case():
    import inspect

    from tscl.rl.evaluate import evaluate

    for function in (evaluate, episode_returns, EvalPool.episode_returns, get_suite):
        options = set(inspect.signature(function).parameters) - EVALUATED
        assert options <= set(EVALUATION_OPTIONS), (
            f"{function.__qualname__} takes {sorted(options - set(EVALUATION_OPTIONS))}: give "
            "each a case against the reference here and an entry in EVALUATION_OPTIONS"
        )


@pytest.mark.slow
@pytest.mark.skipif(
    importlib.util.find_spec("envpool") is None, reason="needs the football extra (envpool)"
)
def test_the_football_network_gives_the_reference_returns(pool):
    suite = get_suite("football", episode_limit=12)
    model = decisive_model(suite, "gfootball-cnn")
    plan = episode_plan(suite, suite.tasks[:2], 2, seed=2)
    expected = [replay_alone(model, suite, e.task, e.level_seed, e.action_seed)[0] for e in plan]
    for batch_cap in (1, 3):
        assert episode_returns(model, suite, plan, batch_cap=batch_cap).tolist() == expected
        assert pool.episode_returns(model, suite, plan, batch_cap=batch_cap).tolist() == expected


class _PlainVecEnv:
    """A MiniGrid batch seen through the plain VecEnv protocol only (what football's engines
    give): no observation buffer, no changed cells."""

    def __init__(self, inner):
        self.inner, self.num_envs = inner, inner.num_envs

    def reset(self):
        return self.inner.reset().copy()

    def step(self, actions, env_ids=None):
        obs, rewards, terminated, truncated = self.inner.step(actions, env_ids)
        return obs.copy(), rewards, terminated, truncated

    def close(self):
        self.inner.close()


class _PlainSuite:
    def __init__(self, inner):
        self.inner = inner

    def __getattr__(self, name):
        return getattr(self.inner, name)

    def make_vec(self, tasks, seeds, autoreset=True):
        return _PlainVecEnv(self.inner.make_vec(tasks, seeds, autoreset))


@pytest.mark.parametrize("limit", [0, LIMIT])
def test_the_plain_vecenv_path_gives_the_reference_returns(limit, reference):
    """The evaluation loop's other branch, for environments without the incremental protocol
    (tscl.envs.suite.IncrementalVecEnv): football's, here MiniGrid's seen through a plain
    adapter, so that the branch is tested without the football extra."""
    from tscl.envs.suite import IncrementalVecEnv

    model, expected = reference["mlp", limit]
    suite = _PlainSuite(get_suite("minigrid", episode_limit=limit))
    assert not isinstance(suite.make_vec(["Empty-5x5"], [0]), IncrementalVecEnv)
    plan = episode_plan(suite, TASKS, EPISODES, seed=2)
    for batch_cap in (1, 7):
        returns = episode_returns(model, suite, plan, batch_cap=batch_cap)
        assert returns.tolist() == [r for r, _ in expected]
