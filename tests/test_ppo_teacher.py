"""The PPO teacher on a synthetic CMDP (a bandit whose reward is known), and its checkpoints."""

import dataclasses
import io

import numpy as np
import pytest
import torch

from tscl.experiments.spec import JobSpec
from tscl.foundation.errors import ConfigError
from tscl.rl.config import TeacherPPOConfig
from tscl.teachers import make_teacher
from tscl.teachers.base import History
from tscl.teachers.ppo_teacher import PPOTeacher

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


def spec_with(**teacher_ppo):
    return spec(teacher_ppo=TeacherPPOConfig(**teacher_ppo))


@pytest.mark.parametrize(
    "options",
    [{}, {"shared_torso": False}, {"value_normalization": True},
     {"shared_torso": False, "value_normalization": True}],
    ids=["thesis", "separate", "normalised", "separate-normalised"],
)  # fmt: skip
def test_every_configuration_learns_and_resumes_identically(options):
    """The bandit is learnt with each network and value option (at learning rate 0.003: at
    tab:teacherPPO's 0.03 separate torsos collapse onto a wrong task, docs/teachers.md), and a
    teacher restored from a checkpoint mid-unroll continues as the one that kept running (the
    running moments of the value normalisation travel in the checkpoint)."""
    a = make_teacher(spec_with(learning_rate=0.003, **options), TASKS)
    chosen, rows = play(a, 10)
    b = make_teacher(spec_with(learning_rate=0.003, **options), TASKS)
    buffer = io.BytesIO()
    torch.save(a.state_dict(), buffer)
    buffer.seek(0)
    b.load_state_dict(torch.load(buffer, weights_only=False))
    rest_a, _ = play(a, 190, 10, chosen, rows)
    assert rest_a == play(b, 190, 10, chosen, rows)[0]
    last = rest_a[-40:]
    assert last.count(3) >= 20, rest_a  # at least half the time (uniform: a fifth)


def test_separate_torsos_keep_the_value_loss_out_of_the_policy():
    """shared_torso = false: the value head reads its own torso, so a value-only loss leaves
    every parameter under the policy head without a gradient (with the thesis's shared torso
    it reaches the policy's features)."""
    inputs = torch.rand(4, len(TASKS) + 1)
    for shared in (True, False):
        model = make_teacher(spec_with(shared_torso=shared), TASKS).model
        model.value(inputs).pow(2).mean().backward()
        policy = [p.grad for p in model.torso.parameters()]
        touched = any(g is not None and g.abs().sum() > 0 for g in policy)
        assert touched == shared
    separate = make_teacher(spec_with(shared_torso=False), TASKS).model
    sizes = [m.out_features for m in separate.value_torso if isinstance(m, torch.nn.Linear)]
    assert sizes == [64, 128, 64]


def test_value_normalisation_learns_scaled_targets_and_reports_returns():
    """With discount 1 the targets grow with the CMDP's cumulative reward. Normalised, the
    value head's raw outputs stay near the scale of a standard normal, while the value
    estimate the teacher reports (its diagnostics, its GAE) is in return units: the running
    mean and std of the targets undone."""
    teacher = make_teacher(spec_with(value_normalization=True), TASKS)
    play(teacher, 200)
    count, mean, squares = teacher.return_moments
    assert count == 200  # every target of the 50 updates
    std = np.sqrt(squares / count)
    with torch.no_grad():
        inputs = teacher._input(teacher.observation(History(tuple(range(5)), np.eye(5))))
        raw = float(teacher.model.value(inputs[None])[0])
    assert abs(raw) < 5
    assert teacher._denormalised(raw) == pytest.approx(raw * std + mean)
    assert teacher.diagnostics()["value"] == pytest.approx(teacher.last_value)


def test_diagnostics_report_the_value_every_step_and_the_update_on_its_steps():
    """The value estimate of every step's choice; the approximate KL and clip fraction of the
    PPO update on the steps that complete one (every unroll_length = 4th), NaN between."""
    teacher = make_teacher(spec(), TASKS)
    chosen, rows, reports = [], [], []
    for t in range(8):
        chosen, rows = play(teacher, 1, t, chosen, rows)
        reports.append(teacher.diagnostics())
    assert all(np.isfinite(r["value"]) for r in reports)
    updated = [t for t, r in enumerate(reports) if np.isfinite(r["approx_kl"])]
    assert updated == [3, 7]
    assert all(np.isfinite(reports[t]["clip_fraction"]) for t in updated)
    assert all(np.isnan(r["clip_fraction"]) for t, r in enumerate(reports) if t not in updated)


def test_the_per_task_network_scores_every_task_with_the_same_weights():
    """Permuting the tasks of an observation permutes the logits alike and leaves the value
    unchanged: the network has no notion of a task's position, only of its features."""
    for observation, width in (("ema", 1), ("rh", 2)):
        per_task = spec(observation=observation, teacher_ppo=TeacherPPOConfig(network="per-task"))
        teacher = make_teacher(per_task, TASKS)
        features = torch.rand(3, len(TASKS), width)
        order = torch.tensor([3, 0, 4, 1, 2])
        with torch.no_grad():
            logits, value = teacher.model(features.reshape(3, -1))
            moved, same = teacher.model(features[:, order].reshape(3, -1))
        torch.testing.assert_close(moved, logits[:, order])
        torch.testing.assert_close(same, value)
        assert teacher.model.torso[1].in_features == width
    # PTR is not per task: the spec refuses it (at its key), and so does the teacher built
    # without one
    with pytest.raises(
        ConfigError, match=r"per-task network reads each task.s own features"
    ) as refused:
        spec_with(network="per-task")
    assert refused.value.key == "teacher_ppo.network"
    config = TeacherPPOConfig(network="per-task")
    with pytest.raises(ValueError, match=r"per-task network reads each task.s own features"):
        PPOTeacher(TASKS, observation="ptr", teacher_ppo=config, seed=0, teacher_steps=10)
