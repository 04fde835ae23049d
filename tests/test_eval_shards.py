"""Sharded evaluation: the same returns from 1, 2 and 3 processes, bit for bit."""

import numpy as np
import pytest
import torch

from tscl.envs import get_suite
from tscl.rl.config import StudentConfig
from tscl.rl.eval_shards import EvalPool
from tscl.rl.evaluate import episode_plan, episode_returns, evaluate
from tscl.rl.student import make_student

pytestmark = pytest.mark.xdist_group("eval_shards")  # its module fixtures run once


@pytest.fixture(scope="module")
def decisive_model():
    suite = get_suite("minigrid")
    model = make_student(suite, StudentConfig(), torch.Generator().manual_seed(3)).model
    with torch.no_grad():
        model.policy_head.weight.mul_(30)  # episodes of different lengths, some successes
    return model


@pytest.mark.slow
def test_one_two_and_three_shards_give_identical_rows(decisive_model):
    suite = get_suite("minigrid")
    tasks = ["Empty-5x5", "DoorKey-5x5", "MultiRoom-N2-S4", "KeyCorridor-S3R1"]
    plan = episode_plan(suite, tasks, 7, seed=11)
    alone = episode_returns(decisive_model, suite, plan)
    assert (alone > 0).any()
    reference = evaluate(decisive_model, suite, tasks, 7, seed=11)
    for processes in (1, 2, 3):
        with EvalPool(processes) as pool:
            np.testing.assert_array_equal(pool.episode_returns(decisive_model, suite, plan), alone)
            assert evaluate(decisive_model, suite, tasks, 7, seed=11, pool=pool) == reference
            # the pool's workers are reused from one evaluation to the next
            assert evaluate(decisive_model, suite, tasks, 7, seed=11, pool=pool) == reference


@pytest.mark.slow  # two fresh shard processes on minigrid's objects: 2-5 s, 5.3 s on a busy VM
def test_shards_evaluate_on_the_reference_backend_too(decisive_model):
    suite = get_suite("minigrid", "minigrid")
    plan = episode_plan(suite, ["Empty-6x6", "FourRooms"], 3, seed=2)
    with EvalPool(2) as pool:
        np.testing.assert_array_equal(
            pool.episode_returns(decisive_model, suite, plan),
            episode_returns(decisive_model, get_suite("minigrid"), plan),
        )


def test_a_pool_needs_a_process():
    with pytest.raises(ValueError, match="at least one process"):
        EvalPool(0)


def test_a_local_job_evaluates_on_its_share_of_the_cores(monkeypatch):
    from tscl.executors import local
    from tscl.experiments.spec import JobSpec, PlannedJob, Resources

    monkeypatch.setattr(local, "usable_cpus", lambda: 8)
    job = PlannedJob(("a",), JobSpec(), Resources())
    assert local.eval_processes(job, workers=8) == 1  # one job per core: one process each
    assert local.eval_processes(job, workers=1) == 8  # --jobs 1 on an idle machine: all cores
    assert local.eval_processes(job, workers=3) == 2
    wide = PlannedJob(("a",), JobSpec(), Resources(cpus=4))
    assert local.eval_processes(wide, workers=8) == 4  # what the job asks for
    huge = PlannedJob(("a",), JobSpec(), Resources(cpus=64))
    assert local.eval_processes(huge, workers=1) == 8  # never more than the machine has


@pytest.mark.slow
def test_football_evaluation_shards_give_the_same_rows():
    """Football's engines run in each shard's own server process; the rows do not change."""
    pytest.importorskip("envpool", reason="the envpool backend needs: pip install 'tscl[football]'")
    from tscl.experiments.spec import suite_student

    suite = get_suite("football", "", episode_limit=12)
    model = make_student(suite, suite_student(suite.name), torch.Generator().manual_seed(0))
    plan = episode_plan(suite, ["Empty Goal Close", "Run to Score"], 2, seed=4)
    alone = episode_returns(model.model, suite, plan)
    with EvalPool(2) as pool:
        np.testing.assert_array_equal(pool.episode_returns(model.model, suite, plan), alone)


@pytest.mark.slow
def test_a_shard_that_fails_or_dies_fails_the_evaluation_with_its_reason(decisive_model):
    """A shard's exception comes back as its traceback and the pool goes on serving; a shard
    killed outright is an error naming its exit code, not a hang."""
    import dataclasses
    import os
    import signal

    suite = get_suite("minigrid")
    plan = episode_plan(suite, ["Empty-5x5"], 4, seed=1)
    broken = list(plan)
    broken[1] = dataclasses.replace(plan[1], task="No-Such-Task")  # episode 1: shard 1's
    with EvalPool(2) as pool:
        with pytest.raises(RuntimeError, match=r"(?s)an evaluation shard failed:.*No-Such-Task"):
            pool.episode_returns(decisive_model, suite, broken)
        np.testing.assert_array_equal(
            pool.episode_returns(decisive_model, suite, plan),
            episode_returns(decisive_model, suite, plan),
        )
        ((worker, _),) = pool._workers
        os.kill(worker.pid, signal.SIGKILL)
        worker.join()
        with pytest.raises(
            RuntimeError, match=r"an evaluation shard process died \(exit code -9\)"
        ):
            pool.episode_returns(decisive_model, suite, plan)
