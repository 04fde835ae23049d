"""One evaluation, every path (docs/testing.md, "Seams"): for each student network, each
MiniGrid backend, batch caps of 1, 7 and 64, one or two processes and with or without an
episode limit, every episode's return equals an unbatched reference that plays it alone with
the model's plain forward pass on the reference backend (the minigrid package).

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
    """{(network, episode limit): (model, [(return, steps)] per episode of the plan)}, each
    computed when first asked for (the CNN's only by the slow tests that use it)."""

    def __missing__(self, key):
        network, limit = key
        suite = get_suite("minigrid", "minigrid", episode_limit=limit)
        model = decisive_model(suite, network)
        plan = episode_plan(suite, TASKS, episodes(network), seed=2)
        self[key] = (
            model,
            [replay_alone(model, suite, e.task, e.level_seed, e.action_seed) for e in plan],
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
    plan = episode_plan(suite, TASKS, episodes(network), seed=2)
    if processes == 1:
        returns = episode_returns(model, suite, plan, batch_cap=batch_cap)
    else:
        returns = pool.episode_returns(model, suite, plan, batch_cap=batch_cap)
    assert returns.tolist() == [r for r, _ in expected]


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
