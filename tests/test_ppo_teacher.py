"""The PPO teacher on a synthetic CMDP (a bandit whose reward is known), and its checkpoints."""

import dataclasses
import io

import numpy as np
import pytest
import torch

from tscl.rl.config import TeacherPPOConfig
from tscl.spec import JobSpec
from tscl.teachers import make_teacher
from tscl.teachers.base import History

TASKS = ("Empty-5x5", "Empty-6x6", "DoorKey-5x5", "FourRooms", "KeyCorridor-S3R1")


def spec(network="mlp", steps=200, **changes):
    return dataclasses.replace(
        JobSpec(
            teacher="ppo",
            observation="ptr",
            teacher_steps=steps,
            teacher_ppo=TeacherPPOConfig(network=network),
        ),
        **changes,
    )


def play(teacher, steps, start=0, chosen=None, rows=None):
    """A bandit CMDP: reward 1 for task 3, 0 otherwise; evaluations echo the reward."""
    chosen, rows = list(chosen or []), list(rows or [])
    for t in range(start, start + steps):
        choice = teacher.choose(
            History(tuple(chosen), np.array(rows).reshape(-1, len(TASKS))), np.random.default_rng(t)
        )
        reward = 1.0 if choice.task_index == 3 else 0.0
        chosen.append(choice.task_index)
        row = np.zeros(len(TASKS))
        row[choice.task_index] = reward
        rows.append(row)
        teacher.update(History(tuple(chosen), np.array(rows)), reward)
    return chosen, rows


@pytest.mark.parametrize("network", ["mlp", "lstm"])
def test_the_teacher_learns_to_pick_the_rewarding_task(network):
    teacher = make_teacher(spec(network), TASKS)
    first = teacher.choose(History((), np.zeros((0, len(TASKS)))), np.random.default_rng(0))
    np.testing.assert_allclose(first.probabilities, 1 / len(TASKS), atol=0.02)  # starts uniform
    teacher.pending = None
    chosen, _ = play(teacher, 200)
    assert teacher.updates == 50  # unroll 4
    assert chosen[-40:].count(3) > 30, chosen


def test_the_mlp_follows_the_thesis_architecture():
    teacher = make_teacher(spec(), TASKS)
    linears = [m for m in teacher.model.torso if isinstance(m, torch.nn.Linear)]
    assert [m.out_features for m in linears] == [64, 128, 64]
    assert linears[0].in_features == len(TASKS) + 1  # PTR: one-hot + return
    lstm = make_teacher(spec("lstm"), TASKS).model.lstm
    assert lstm.hidden_size == 128


def test_a_restored_teacher_continues_identically():
    a = make_teacher(spec("lstm"), TASKS)
    chosen, rows = play(a, 10)  # mid-unroll: 2 transitions pending
    b = make_teacher(spec("lstm"), TASKS)
    buffer = io.BytesIO()  # through serialisation, as a checkpoint does
    torch.save(a.state_dict(), buffer)
    buffer.seek(0)
    b.load_state_dict(torch.load(buffer, weights_only=False))
    assert play(a, 20, 10, chosen, rows)[0] == play(b, 20, 10, chosen, rows)[0]


def test_learning_rate_decays_linearly_to_zero():
    teacher = make_teacher(spec(steps=16), TASKS)
    rates = []
    original = teacher._learn

    def spy(next_inputs):
        original(next_inputs)
        rates.append(teacher.optimizer.param_groups[0]["lr"])

    teacher._learn = spy
    play(teacher, 16)
    np.testing.assert_allclose(rates, [0.03, 0.0225, 0.015, 0.0075])
