"""Transfer methods (thesis "Transfer Method"): what the student starts from and what reward it sees."""

import dataclasses

import numpy as np
import pytest
import torch

from tscl.envs import get_suite
from tscl.experiments.spec import JobSpec
from tscl.foundation.seeding import torch_generator
from tscl.job import loop as curriculum
from tscl.rl import student as student_module
from tscl.rl.config import StudentConfig
from tscl.rl.gae import gae
from tscl.rl.rollout import EpisodeTracker, collect_rollout
from tscl.rl.student import make_student

SMALL = StudentConfig(number_of_actors=2, unroll_length=16, hidden_sizes=(16,))


# A sequence teacher that switches task every second step: the task repeats at steps 1 and 3
# and changes at step 2, so a transfer that restarts too often or too rarely shows.
TASK_AT_STEP = ["Empty-5x5", "Empty-5x5", "DoorKey-5x5", "DoorKey-5x5"]


def job(transfer):
    return JobSpec(
        teacher="sequence", teacher_params={"sequence": ("Empty-5x5", "DoorKey-5x5"), "switch_every": 2},
        transfer=transfer, teacher_steps=4, student_steps=32, eval_episodes=1, final_eval_seeds=0,
        student=SMALL, scale="test",
    )  # fmt: skip


def record_training(monkeypatch):
    """Capture, for each call of train(), the student's weights at entry and the reward bonus."""
    calls = []
    real_train = curriculum.train

    def spy(student, env, steps, generator, reward_bonus=None):
        calls.append(
            {
                "weights": [p.detach().clone() for p in student.model.parameters()],
                "bonus": reward_bonus,
                "optimizer_moments": len(student.optimizer.state),  # 0 for a fresh optimizer
                "student": student,
            }
        )
        return real_train(student, env, steps, generator, reward_bonus)

    monkeypatch.setattr(curriculum, "train", spy)
    return calls


def same(a, b):
    return all(torch.equal(x, y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("transfer", ["policy", "reward", "both"])
def test_what_each_transfer_starts_from_and_adds(monkeypatch, transfer):
    calls = record_training(monkeypatch)
    spec = job(transfer)
    state = curriculum.initial_state(spec)
    ends, values, tasks = [], [], []
    probe = torch.from_numpy(
        get_suite("minigrid").make_vec(["DoorKey-5x5"] * 3, [1, 2, 3]).reset().copy()
    )
    for _ in range(4):
        tasks.append(curriculum.step(state, spec).task)
        ends.append([p.detach().clone() for p in state.student.model.parameters()])
        with torch.no_grad():
            values.append(state.student.model.value(probe))
    assert tasks == TASK_AT_STEP
    assert calls[0]["bonus"] is None  # no shaping on the first task
    for t in (1, 2, 3):
        fresh = make_student(
            get_suite("minigrid"), SMALL, torch_generator(spec.seed, "student-init", t)
        )
        if transfer == "reward" and TASK_AT_STEP[t] != TASK_AT_STEP[t - 1]:
            # a fresh student on each new task: its initial weights, not the previous step's
            assert same(calls[t]["weights"], [p.detach() for p in fresh.model.parameters()])
            assert not same(calls[t]["weights"], ends[t - 1])
            assert calls[t]["optimizer_moments"] == 0  # and a fresh optimizer
        else:
            # all weights carry over (for `reward`: while the task repeats)
            assert same(calls[t]["weights"], ends[t - 1])
            assert calls[t]["optimizer_moments"] > 0  # with the optimizer's moments
        if transfer == "policy":
            assert calls[t]["bonus"] is None
        else:
            # the shaped reward is the previous step's value function, frozen
            with torch.no_grad():
                torch.testing.assert_close(calls[t]["bonus"](probe), values[t - 1], rtol=0, atol=0)


def test_the_bonus_is_added_to_the_environment_reward_of_each_step():
    suite = get_suite("minigrid")
    config = dataclasses.replace(SMALL, unroll_length=32)
    model = make_student(suite, config, torch_generator(0, "a")).model
    previous = make_student(suite, config, torch_generator(0, "b")).model
    env = suite.make_vec(["Empty-5x5"] * 2, [5, 6])
    environment_rewards, ended, seen = [], [], []
    step = env.step

    def recording_step(actions, env_ids=None):
        out = step(actions, env_ids)
        environment_rewards.append(out[1].copy())
        ended.append(out[2] | out[3])
        return out

    env.step = recording_step

    def bonus(obs):
        seen.append(obs.clone())
        return previous.value(obs)

    batch, _ = collect_rollout(
        model, env, env.reset(), config, torch_generator(0, "r"), EpisodeTracker(2), bonus
    )
    with torch.no_grad():
        shaped = np.stack(environment_rewards) + np.stack([previous.value(o).numpy() for o in seen])
        last = model.value(torch.from_numpy(env._obs)).numpy()
    values = batch.values.numpy().reshape(32, 2)
    dones = np.stack(ended)
    expected, _ = gae(
        shaped.astype(np.float32), values, dones, last, config.discount, config.gae_lambda
    )
    np.testing.assert_allclose(
        batch.advantages.numpy().reshape(32, 2), expected, rtol=1e-5, atol=1e-6
    )
    assert torch.equal(seen[0], batch.obs[:2])  # v_prev(s_i): the state the action was taken in


def test_student_module_is_the_one_the_fold_uses():
    assert curriculum.train is student_module.train
