"""The simulated student (tscl/studies/simulated_student.py): its documented dynamics by hand, its
pinned task table, and teachers run on it as a job runs them."""

import numpy as np
import pytest

from tscl.envs.suite import get_suite
from tscl.experiments.spec import JobSpec
from tscl.studies.simulated_student import (
    TASKS,
    NoiseStudent,
    SimulatedStudent,
    greedy_oracle,
    simulate,
    simulate_spec,
)
from tscl.teachers import make_teacher
from tscl.teachers.base import Choice

SMALL = SimulatedStudent(
    tasks=(("A", "a1", 0.5), ("A", "a2", 0.4), ("B", "b1", 0.2)),
    transfer=0.25, prerequisite=0.5, forgetting=0.1, noise=0.0, ceiling=0.9,
)  # fmt: skip


def test_one_step_of_training_by_hand():
    """From skills (0.4, 0.1, 0.5), training a1: forgetting first (x 0.9: 0.36, 0.09, 0.45);
    a1 gains 0.5 x 1 x 1 x 0.64 = 0.32; a2 (same family, share 0.25, readiness 0.36 / 0.5 =
    0.72) gains 0.4 x 0.72 x 0.25 x 0.91 = 0.06552; b1 (another family) gains nothing."""
    skills = SMALL.train(np.array([0.4, 0.1, 0.5]), 0)
    np.testing.assert_allclose(skills, [0.36 + 0.32, 0.09 + 0.06552, 0.45])
    # training a2 itself: its readiness caps its rate; b1 is the easiest of its family: ready
    np.testing.assert_allclose(SMALL.readiness(np.array([0.36, 0.0, 0.0])), [1.0, 0.72, 1.0])
    np.testing.assert_allclose(SMALL.readiness(np.array([0.8, 0.0, 0.0])), [1.0, 1.0, 1.0])


def test_an_evaluation_is_ceiling_times_skill_plus_clipped_noise():
    noisy = SimulatedStudent(tasks=SMALL.tasks, noise=0.05, ceiling=0.9)
    skills = np.array([0.0, 0.5, 1.0])
    draws = np.array([noisy.evaluate(skills, np.random.default_rng(k))[0] for k in range(4000)])
    assert draws.min() >= 0.0 and draws.max() <= 0.9  # clipped to [0, ceiling]
    assert draws[:, 1].mean() == pytest.approx(0.45, abs=0.005)
    assert draws[:, 1].std() == pytest.approx(0.05, rel=0.05)
    returns, successes = SMALL.evaluate(skills, np.random.default_rng(0))  # no noise
    np.testing.assert_allclose(returns, [0.0, 0.45, 0.9])
    np.testing.assert_allclose(successes, skills)


def test_the_documented_task_table():
    """The 18 tasks of the thesis's suite, in its order, by family, learning rates falling
    within each family from 0.02 (Empty-5x5) to 0.0002 (KeyCorridor-S6R3)."""
    names = [name for _, name, _ in TASKS]
    assert names == list(get_suite("minigrid").tasks)
    student = SimulatedStudent()
    assert (student.transfer, student.prerequisite, student.forgetting, student.noise,
            student.ceiling) == (0.3, 0.8, 0.0005, 0.03, 0.95)  # fmt: skip
    rates = dict((name, rate) for _, name, rate in TASKS)
    assert rates["Empty-5x5"] == 0.02 and rates["KeyCorridor-S6R3"] == 0.0002
    for family in {f for f, _, _ in TASKS}:
        within = [rate for f, _, rate in TASKS if f == family]
        assert within == sorted(within, reverse=True), family
    previous = student._previous()
    assert names[previous[names.index("DoorKey-8x8")]] == "DoorKey-6x6"
    assert previous[names.index("FourRooms")] == -1 and previous[names.index("Empty-5x5")] == -1


def test_uniform_heuristics_and_the_oracle_on_the_default_student():
    """The scores docs/teachers.md quotes (1,000 steps): uniform about 3.3, the greedy oracle
    4.65; LP, which follows learning progress, in between."""
    student = SimulatedStudent()
    oracle = greedy_oracle(student, 1000).final_total
    assert oracle == pytest.approx(4.6531, abs=1e-4)
    uniform = [simulate_spec(JobSpec(teacher="uniform", seed=s, teacher_steps=1000), student)
               for s in range(2)]  # fmt: skip
    lp = simulate_spec(JobSpec(teacher="lp", seed=0, teacher_steps=1000), student)
    assert all(3.1 < u.final_total < 3.5 for u in uniform)
    assert uniform[0].final_total < lp.final_total < oracle
    assert uniform[0].first_collapse() is None and lp.first_collapse() is not None


def test_a_simulation_is_deterministic_and_two_teachers_that_choose_alike_see_the_same():
    student = SimulatedStudent()
    spec = JobSpec(teacher="ppo", seed=3, teacher_steps=40)
    a, b = simulate_spec(spec, student), simulate_spec(spec, student)
    assert a.chosen == b.chosen and a.totals == b.totals

    class Replay:
        """A teacher that replays a's choices: it sees a's evaluations, noise included."""

        def __init__(self):
            self.t = 0

        def choose(self, history, rng):
            assert len(history.chosen) == self.t and history.returns.shape == (self.t, 18)
            p = np.full(18, 1 / 18)
            return Choice(a.chosen[self.t], p, np.zeros(0))

        def update(self, history, reward):
            assert reward == pytest.approx(history.returns[-1].sum())
            assert history.training.task_index == a.chosen[self.t]
            self.t += 1

    replayed = simulate(Replay(), student, 40, seed=3)
    assert replayed.totals == a.totals and replayed.expected == a.expected


def test_the_noise_student_learns_nothing_and_returns_uniform_noise():
    student = NoiseStudent()
    teacher = make_teacher(JobSpec(teacher="uniform"), student.names)
    sim = simulate(teacher, student, 200, seed=0)
    assert all(np.all(s == 0) for s in sim.skills)
    totals = np.array(sim.totals)
    assert totals.mean() == pytest.approx(18 * 0.15, rel=0.05)  # 18 tasks x U[0, 0.3]
    stopped = simulate(make_teacher(JobSpec(teacher="ppo"), student.names), student, 1000, 0,
                       stop=lambda s: s.first_collapse() is not None)  # fmt: skip
    assert len(stopped.chosen) < 1000  # tab:teacherPPO collapses on noise alone
    assert stopped.first_collapse() == len(stopped.chosen) - 1
