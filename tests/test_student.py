import dataclasses

import numpy as np
import pytest
import torch

from tscl.envs import get_suite
from tscl.experiments.spec import JobSpec
from tscl.foundation.seeding import int_seeds, torch_generator
from tscl.job.loop import learning_curve
from tscl.rl.config import StudentConfig
from tscl.rl.evaluate import evaluate
from tscl.rl.student import make_student, train


def train_once(seed: int, network: str = "mlp", steps: int = 256):
    suite = get_suite("minigrid")
    config = StudentConfig(
        number_of_actors=4, unroll_length=32, epochs=2, minibatches=2, network=network
    )
    student = make_student(suite, config, torch_generator(seed, "init"))
    env = suite.make_vec(["DoorKey-5x5"] * 4, int_seeds(seed, "env", count=4))
    stats = train(student, env, steps, torch_generator(seed, "train"))
    result = evaluate(student.model, suite, ["DoorKey-5x5", "Empty-6x6"], 4, seed)
    return student, stats, result


@pytest.mark.parametrize("network", ["mlp", pytest.param("cnn", marks=pytest.mark.slow)])
def test_same_seed_gives_bit_identical_weights_and_returns(network):
    a, stats_a, eval_a = train_once(1, network)
    b, stats_b, eval_b = train_once(1, network)
    for pa, pb in zip(a.model.parameters(), b.model.parameters(), strict=True):
        assert torch.equal(pa, pb)
    np.testing.assert_equal(dataclasses.astuple(stats_a), dataclasses.astuple(stats_b))  # NaN-aware
    assert eval_a == eval_b
    c, _, _ = train_once(2, network)
    assert not torch.equal(next(a.model.parameters()), next(c.model.parameters()))


@pytest.mark.parametrize(("steps", "updates"), [(1, 1), (128, 1), (129, 2), (200, 2), (256, 2)])
def test_train_rounds_up_to_whole_rollouts(steps, updates):
    # one rollout is 4 actors x 32 steps = 128 environment steps: ceil(steps / 128) rollouts
    _, stats, _ = train_once(0, steps=steps)
    assert stats.updates == updates and stats.env_steps == 128 * updates


# Scaled configuration for CI: the thesis settings (40 actors x 256 steps, 2 epochs of one
# minibatch, gamma 0.999) make one gradient step pair per 10,240 samples and need millions of
# steps; 16 actors x 128 steps, 4 epochs of 4 minibatches, lr 5e-4, gamma 0.99 learns these two
# tasks in about 10 s and 60 s on one core. scripts/studies/learn.py runs the thesis settings.
FAST = StudentConfig(
    number_of_actors=16,
    unroll_length=128,
    epochs=4,
    minibatches=4,
    learning_rate=5e-4,
    discount=0.99,
)


# Thresholds: an untrained (near-uniform) policy returns 0.24 on Empty-5x5 (200 episodes) and
# about 0 on DoorKey-5x5; the best possible return is about 0.95 on both. 0.85 on Empty-5x5
# (seed 1 reaches 0.91 after 73,728 steps, then 0.90) leaves room for the sampling noise of 50
# episodes, which moved when evaluation got per-episode action streams (ALGORITHM_VERSION 2).
# DoorKey-5x5 takes 60 s on an idle core and 108 s beside the slow part's other worker (an AMD
# EPYC vCPU): `make learning-test` runs it, `make test` only Empty-5x5 (CI's 20 minutes)
@pytest.mark.slow
@pytest.mark.parametrize(
    ("task", "steps", "threshold"),
    [
        ("Empty-5x5", 98_304, 0.85),
        pytest.param("DoorKey-5x5", 491_520, 0.8, marks=pytest.mark.learning),
    ],
)
def test_student_learns(task, steps, threshold):
    curve = list(
        learning_curve(
            task,
            steps,
            steps // 4,
            eval_episodes=50,
            seed=1,
            student=JobSpec(student=FAST),
            tasks=[task],
        )
    )
    final = curve[-1].evals[0]
    assert [e.task for e in curve[-1].evals] == [task]  # evaluated on the asked tasks only
    assert curve[-1].total_student_steps == steps
    assert final.mean_return >= threshold, [p.evals[0].mean_return for p in curve]


def test_student_on_task_is_a_fresh_seeded_student_with_one_environment_per_actor():
    from tscl.envs.suite import get_suite
    from tscl.rl.config import StudentConfig
    from tscl.rl.student import student_on_task

    suite = get_suite("minigrid")
    config = StudentConfig(number_of_actors=3, unroll_length=8, hidden_sizes=(8,))
    (a, env_a), (b, env_b) = (student_on_task(suite, "Empty-5x5", config) for _ in range(2))
    try:
        for x, y in zip(a.model.parameters(), b.model.parameters(), strict=True):
            assert torch.equal(x, y)
        assert (env_a.reset() == env_b.reset()).all() and len(env_a.reset()) == 3
    finally:
        env_a.close(), env_b.close()
