"""The teachers beyond the thesis (docs/teachers.md): PLR, EXP3, Exp3.S and learnability.

Each definition is checked against a case computed by hand in the test (the formula written
out, not the teacher's code), and PLR and EXP3 against numbers produced by the papers' public
reference code (facebookresearch/level-replay's `LevelSampler.sample_weights`, and
cmuslima/reinforcement_teaching's `exp3_bandit`, run once outside this repository; the inputs
are in each test). Graves et al. published no code for Exp3.S. The end-to-end tests run every
new teacher through `tscl run`, killed and resumed."""

import math
import time

import numpy as np
import pytest

from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError
from tscl.rl.evaluate import summarize
from tscl.teachers.bandits import Exp3STeacher, Exp3Teacher
from tscl.teachers.base import History, Training
from tscl.teachers.learnability import LearnabilityTeacher
from tscl.teachers.progress import return_gain
from tscl.teachers.replay import PrioritizedReplayTeacher

TASKS3 = ("a", "b", "c")
NAN = float("nan")


def trained(task: int, positive: float, absolute: float = 0.0) -> Training:
    return Training(task, 64, positive, absolute)


def history(chosen, returns, training=None, successes=None) -> History:
    returns = (
        np.array(returns, dtype=float).reshape(len(chosen), -1) if chosen else np.zeros((0, 3))
    )
    return History(tuple(chosen), returns, None, successes, training)


def rng():
    return np.random.default_rng(0)


# -- PLR ------------------------------------------------------------------------------------


def visit(teacher, tasks_and_scores):
    chosen = []
    for task, score in tasks_and_scores:
        chosen.append(task)
        teacher.update(history(chosen, [[0.0] * teacher.num_tasks] * len(chosen),
                               trained(task, score, 10 * score)), NAN)  # fmt: skip


def test_plr_tries_every_unvisited_task_first():
    teacher = PrioritizedReplayTeacher(TASKS3)
    assert teacher.choose(history([], []), rng()).probabilities.tolist() == [1 / 3] * 3
    visit(teacher, [(0, 0.5)])
    assert teacher.choose(history([0], [[0, 0, 0]]), rng()).probabilities.tolist() == [0, 0.5, 0.5]


def test_plr_rank_prioritisation_and_staleness_by_hand():
    # visits 0, 1, 2 with positive value losses 0.2, 0.5, 0.1: ranks 2, 1, 3, so
    # h = (1/2, 1, 1/3), h^(1/0.1) = (2^-10, 1, 3^-10); staleness after the visits (2, 1, 0)
    teacher = PrioritizedReplayTeacher(TASKS3, temperature=0.1, staleness=0.1)
    visit(teacher, [(0, 0.2), (1, 0.5), (2, 0.1)])
    h = np.array([2.0**-10, 1.0, 3.0**-10])
    expected = 0.9 * h / h.sum() + 0.1 * np.array([2, 1, 0]) / 3
    choice = teacher.choose(history([0, 1, 2], [[0] * 3] * 3), rng())
    np.testing.assert_allclose(choice.probabilities, expected, rtol=1e-12)
    assert choice.observation.tolist() == [0.2, 0.5, 0.1]


def test_plr_value_l1_reads_the_absolute_advantage():
    teacher = PrioritizedReplayTeacher(TASKS3, score="value_l1")
    visit(teacher, [(0, 0.2), (1, 0.5), (2, 0.1)])
    assert teacher.scores.tolist() == [2.0, 5.0, 1.0]


def test_plr_matches_the_reference_level_sampler():
    # level-replay's LevelSampler(strategy="value_l1", score_transform="rank", temperature=0.1,
    # staleness_coef=0.1, staleness_transform="power", staleness_temperature=1.0), every level
    # seen, seed_scores = [0.3, 0.05, 0.7, 0.2], staleness updated for samples 0, 1, 2, 3, 1:
    # sample_weights() returned these
    reference = [0.05802089023174371, 8.574541883657903e-07, 0.9276773115912755,
                 0.014300940722792303]  # fmt: skip
    teacher = PrioritizedReplayTeacher(("a", "b", "c", "d"), score="value_l1")
    visit(teacher, [(0, 0.03), (1, 0.0), (2, 0.07), (3, 0.02), (1, 0.005)])  # |A| = 10x these
    assert teacher.steps_since_chosen.tolist() == [4, 0, 2, 1]
    np.testing.assert_allclose(teacher.probabilities(), reference, rtol=1e-12)


def test_plr_on_two_tasks_by_hand():
    # visits 0 then 1, scores 0.1 and 0.4: ranks (2, 1), h^(1/0.5) = (1/4, 1); staleness (1, 0)
    teacher = PrioritizedReplayTeacher(("a", "b"), temperature=0.5, staleness=0.2)
    visit(teacher, [(0, 0.1), (1, 0.4)])
    np.testing.assert_allclose(
        teacher.probabilities(), 0.8 * np.array([0.2, 0.8]) + 0.2 * np.array([1, 0])
    )


def test_plr_refuses_a_history_without_training_statistics():
    with pytest.raises(ValueError, match="needs the step's training statistics"):
        PrioritizedReplayTeacher(TASKS3).update(history([0], [[0, 0, 0]]), 0.0)


# -- the learning-progress signal -------------------------------------------------------------


def test_return_gain_is_the_chosen_tasks_return_since_the_previous_evaluation():
    assert return_gain(history([1], [[0.1, 0.2, 0.3]])) is None  # nothing before step 0
    assert return_gain(history([1, 2], [[0.1, 0.2, 0.3], [0.1, 0.2, 0.8]])) == pytest.approx(0.5)
    # eval_every = 2: step 1 unevaluated, step 2 compared with step 0
    returns = [[0.1, 0.2, 0.3], [NAN] * 3, [0.4, 0.2, 0.3]]
    assert return_gain(history([0, 1, 0], returns)) == pytest.approx(0.3)
    assert return_gain(history([0, 1], returns[:2])) is None  # the step just run: unevaluated


# -- EXP3 -------------------------------------------------------------------------------------


def rewarded(teacher, steps):
    """Feed (task, gain) pairs: each as a step whose chosen task's return rose by `gain`."""
    chosen, rows = [], [np.zeros(teacher.num_tasks)]
    for task, gain in steps:
        chosen.append(task)
        row = rows[-1].copy()
        row[task] += gain
        rows.append(row)
        teacher.update(history([0, *chosen], rows), NAN)  # after an evaluated step 0
    return teacher


def test_exp3_by_hand():
    # K = 3, gamma = 0.1: p = 1/3 each; a gain of 0.3 on task 0 is x = 0.3 / (1/3) = 0.9 and
    # multiplies w_0 by exp(0.1 * 0.9 / 3) = exp(0.03)
    teacher = rewarded(Exp3Teacher(TASKS3, gamma=0.1), [(0, 0.3)])
    w = np.array([math.exp(0.03), 1.0, 1.0])
    expected = 0.9 * w / w.sum() + 0.1 / 3
    np.testing.assert_allclose(teacher.probabilities(), expected, rtol=1e-12)


def test_exp3_matches_the_reference_bandit():
    # cmuslima/reinforcement_teaching's exp3_bandit over 3 arms with gamma set to 0.1 (the
    # reference hard-codes 0): act, then update_action_prob with (task, reward) = (0, 0.3),
    # (2, -0.1), (0, 0.05), (1, 0.4); action_prob after the next act():
    reference = [0.33724028363435476, 0.33888854601403356, 0.3238711703516118]
    teacher = rewarded(Exp3Teacher(TASKS3), [(0, 0.3), (2, -0.1), (0, 0.05), (1, 0.4)])
    np.testing.assert_allclose(teacher.probabilities(), reference, rtol=1e-12)


# -- Exp3.S -----------------------------------------------------------------------------------


def test_exp3s_rescales_by_the_20th_and_80th_percentiles():
    teacher = Exp3STeacher(TASKS3)
    teacher.gains = [0.1]
    assert teacher.rescaled(0.1) == 0.0  # q_lo = q_hi
    teacher.gains = [0.1, 0.5]  # q_lo = 0.1 + 0.2 * 0.4 = 0.18, q_hi = 0.42
    assert teacher.rescaled(0.5) == 1.0 and teacher.rescaled(0.1) == -1.0
    assert teacher.rescaled(0.36) == pytest.approx(2 * (0.36 - 0.18) / (0.42 - 0.18) - 1)  # 0.5


def test_exp3s_update_by_hand():
    # N = 3, eta = 0.5, beta = 0.1, epsilon = 0.2, alpha = 0.3. Gains 0.2 (task 0), then 0.6
    # (task 1): the first rescales to 0 (one gain: q_lo = q_hi), the second to 1 (above q_hi).
    eta, beta, eps, alpha = 0.5, 0.1, 0.2, 0.3
    teacher = rewarded(Exp3STeacher(TASKS3, eta, beta, eps, alpha), [(0, 0.2), (1, 0.6)])

    def step(w, task, r):
        pi = (1 - eps) * np.exp(w) / np.exp(w).sum() + eps / 3
        reward = np.array([beta, beta, beta]) / pi
        reward[task] += r / pi[task]
        x = np.exp(w + eta * reward)
        return np.log([(1 - alpha) * x[i] + alpha / 2 * (x.sum() - x[i]) for i in range(3)])

    w = step(step(np.zeros(3), 0, 0.0), 1, 1.0)
    pi = (1 - eps) * np.exp(w) / np.exp(w).sum() + eps / 3
    np.testing.assert_allclose(teacher.probabilities(), pi, rtol=1e-12)
    assert teacher.gains == pytest.approx([0.2, 0.6])


def test_exp3s_on_two_tasks_by_hand_and_one_task_without_nan():
    # N = 2: w_i <- log[(1 - alpha) exp(x_i) + alpha exp(x_j)]. Gains 0.2 (task 1) then 0.6
    # (task 0): the first rescales to 0 (nothing moves, beta = 0), the second to 1 (above the
    # 80th percentile 0.52), so x = (eta / pi_0, 0) with pi = (1/2, 1/2)
    eta, eps, alpha = 0.1, 0.0, 0.25
    teacher = rewarded(Exp3STeacher(("a", "b"), eta, 0.0, eps, alpha), [(1, 0.2), (0, 0.6)])
    x = np.array([eta / 0.5, 0.0])
    w = np.log([(1 - alpha) * np.exp(x[0]) + alpha * np.exp(x[1]),
                (1 - alpha) * np.exp(x[1]) + alpha * np.exp(x[0])])  # fmt: skip
    np.testing.assert_allclose(teacher.probabilities(), np.exp(w) / np.exp(w).sum(), rtol=1e-12)
    alone = rewarded(Exp3STeacher(("a",), beta=0.5), [(0, 0.2), (0, 0.4)])
    assert alone.probabilities().tolist() == [1.0] and not np.isnan(alone.weights).any()


def test_bandit_weights_are_shifted_so_the_largest_is_zero():
    exp3 = rewarded(Exp3Teacher(TASKS3), [(0, 0.3), (1, 0.5)])
    exp3s = rewarded(Exp3STeacher(TASKS3, beta=0.1), [(0, 0.3), (1, 0.5)])
    assert exp3.log_weights.max() == 0.0 and exp3s.weights.max() == 0.0
    assert exp3.log_weights.min() < 0 and exp3s.weights.min() < 0


def test_every_new_teacher_draws_from_its_distribution_and_shows_what_it_saw():
    plr = PrioritizedReplayTeacher(TASKS3, staleness=0.0)
    visit(plr, [(0, 0.1), (1, 0.9), (2, 0.2)])  # P ~ (1e-10, 1, 1e-7): task 1
    exp3 = rewarded(Exp3Teacher(TASKS3, gamma=0.5), [(2, 1.0)] * 30)  # p_2 -> 0.5 + 0.5/3
    successes = np.array([[0.0, 0.5, 1.0]])
    cases = [
        (plr, history([0, 1, 2], [[0] * 3] * 3), 1, [0.1, 0.9, 0.2]),
        (LearnabilityTeacher(TASKS3), history([0], [[0] * 3], None, successes), 1, [0, 0.5, 1]),
    ]
    for teacher, seen, favoured, observation in cases:
        picks = {teacher.choose(seen, np.random.default_rng(k)).task_index for k in range(50)}
        assert picks == {favoured}
        assert teacher.choose(seen, rng()).observation.tolist() == observation
    exp3_picks = [exp3.choose(history([0], [[0] * 3]), np.random.default_rng(k)).task_index
                  for k in range(200)]  # fmt: skip
    assert exp3_picks.count(2) > 110  # p_2 = 2/3: 133 expected, standard deviation 6.7
    choice = exp3.choose(history([0], [[0] * 3]), rng())
    np.testing.assert_array_equal(choice.observation, exp3.log_weights)
    exp3s = rewarded(Exp3STeacher(TASKS3, beta=0.1), [(0, 0.3)])
    np.testing.assert_array_equal(
        exp3s.choose(history([0], [[0] * 3]), rng()).observation, exp3s.weights
    )
    greedy = Exp3STeacher(TASKS3, eta=1.0, epsilon=0.0, alpha=0.0)
    greedy.weights = np.array([0.0, 0.0, 30.0])  # pi_2 = 1 - 2e-13
    picks = {greedy.choose(history([0], [[0] * 3]), np.random.default_rng(k)).task_index
             for k in range(50)}  # fmt: skip
    assert picks == {2}
    first = LearnabilityTeacher(TASKS3).choose(
        History((), np.zeros((0, 3)), None, np.zeros((0, 3))), rng()
    )
    assert first.observation.size == 0 and first.probabilities.tolist() == [1 / 3] * 3


@pytest.mark.parametrize(
    "make",
    [
        lambda: rewarded(Exp3Teacher(TASKS3), [(0, 0.3), (2, -0.1)]),
        lambda: rewarded(Exp3STeacher(TASKS3, beta=0.1), [(0, 0.3), (2, -0.1), (1, 0.2)]),
        lambda: _visited_plr(),
    ],
)
def test_a_teacher_restored_from_its_state_dict_continues_identically(make):
    import copy
    import json

    teacher = make()
    restored = type(teacher).__new__(type(teacher))
    restored.__dict__.update(copy.deepcopy(teacher.__dict__))  # parameters as constructed
    restored.load_state_dict(json.loads(json.dumps(teacher.state_dict())))  # through JSON
    for one in (teacher, restored):
        if isinstance(one, PrioritizedReplayTeacher):
            visit(one, [(2, 0.7)])
        else:
            rewarded(one, [(1, 0.25)])
    np.testing.assert_array_equal(teacher.probabilities(), restored.probabilities())
    assert json.dumps(teacher.state_dict()) == json.dumps(restored.state_dict())


def _visited_plr():
    teacher = PrioritizedReplayTeacher(TASKS3)
    visit(teacher, [(0, 0.2), (1, 0.5), (2, 0.1), (0, 0.3)])
    return teacher


def test_bandits_do_not_move_without_a_signal():
    for teacher in (Exp3Teacher(TASKS3), Exp3STeacher(TASKS3)):
        teacher.update(history([0], [[0.5, 0.0, 0.0]]), 1.0)  # step 0: nothing to compare
        assert teacher.probabilities().tolist() == pytest.approx([1 / 3] * 3)


# -- learnability -----------------------------------------------------------------------------


def test_learnability_samples_in_proportion_to_p_times_one_minus_p():
    successes = np.array([[0.5, 1.0, 0.2]])
    choice = LearnabilityTeacher(TASKS3).choose(
        history([0], [[0.4, 0.9, 0.1]], None, successes), rng()
    )
    np.testing.assert_allclose(choice.probabilities, [0.25 / 0.41, 0.0, 0.16 / 0.41])
    nothing_to_learn = np.array([[0.0, 1.0, 0.0]])
    choice = LearnabilityTeacher(TASKS3).choose(
        history([0], [[0.0, 0.9, 0.0]], None, nothing_to_learn), rng()
    )
    assert choice.probabilities.tolist() == [1 / 3] * 3


def test_success_rate_is_the_fraction_of_episodes_with_a_positive_return():
    (result,) = summarize(["a"], np.array([[0.0, 0.5, 0.9, 0.0]]))
    assert result.success_rate == 0.5 and result.mean_return == pytest.approx(0.35)


# -- the experiment file ----------------------------------------------------------------------


def grid(teacher: str, params: str = "") -> Document:
    return Document.parse(
        f'[experiment.zoo]\nteacher = "{teacher}"\ntasks = ["Empty-5x5", "DoorKey-5x5"]\n'
        f"[experiment.zoo.teacher_params]\n{params}\n"
    )


@pytest.mark.parametrize(
    ("teacher", "params", "key", "message"),
    [
        ("plr", "temperature = -1.0", "temperature", "expected a positive number, found -1.0"),
        (
            "plr",
            'score = "regret"',
            "score",
            "unknown score 'regret'; allowed: positive_value_loss",
        ),
        ("plr", 'temperature = "hot"', "temperature", "expected a number"),
        ("plr", "depth = 2", "depth", "takes no parameter 'depth'; its parameters: score, temp"),
        ("exp3", "gamma = 0.0", "gamma", r"expected a number in \(0, 1\], found 0.0"),
        ("exp3s", "alpha = 2.0", "alpha", r"expected a number in \[0, 1\], found 2.0"),
        ("exp3s", "eta = 0.0", "eta", "expected a positive number, found 0.0"),
        ("exp3s", "beta = -0.5", "beta", "expected a number >= 0, found -0.5"),
        ("exp3s", "epsilon = 1.5", "epsilon", r"expected a number in \[0, 1\], found 1.5"),
        ("plr", "staleness = 1.5", "staleness", r"expected a number in \[0, 1\], found 1.5"),
        ("plr", "temperature = 0.0", "temperature", "expected a positive number, found 0.0"),
        ("learnability", "epsilon = 0.1", "epsilon", "takes no parameter 'epsilon'"),
    ],
)
def test_a_bad_teacher_parameter_is_an_error_at_its_key(teacher, params, key, message):
    with pytest.raises(DSLError, match=message) as error:
        expand(grid(teacher, params))
    assert error.value.key == f"experiment.zoo.teacher_params.{key}" and error.value.line == 5


@pytest.mark.parametrize(
    ("teacher", "params"),
    [
        ("plr", "staleness = 0.0"), ("plr", "staleness = 1.0"), ("exp3", "gamma = 1.0"),
        ("exp3s", "epsilon = 0.0"), ("exp3s", "alpha = 1.0"), ("exp3s", "beta = 0.0"),
    ],
)  # fmt: skip
def test_a_parameter_on_the_edge_of_its_range_is_accepted(teacher, params):
    (job,) = expand(grid(teacher, params))
    key, value = params.split(" = ")
    assert dict(job.spec.teacher_params)[key] == float(value)


def test_the_defaults_are_the_documented_ones_where_they_are_used():
    plr, exp3, exp3s = PrioritizedReplayTeacher(TASKS3), Exp3Teacher(TASKS3), Exp3STeacher(TASKS3)
    assert (plr.score, plr.temperature, plr.staleness) == ("positive_value_loss", 0.1, 0.1)
    assert exp3.gamma == 0.1
    assert (exp3s.eta, exp3s.beta, exp3s.epsilon, exp3s.alpha) == (0.001, 0.0, 0.05, 0.001)


def test_the_defaults_are_the_documented_ones():
    defaults = {teacher: dict(expand(grid(teacher))[0].spec.teacher_params)
                for teacher in ("plr", "exp3", "exp3s", "learnability")}  # fmt: skip
    assert defaults == {
        "plr": {"score": "positive_value_loss", "temperature": 0.1, "staleness": 0.1},
        "exp3": {"gamma": 0.1},
        "exp3s": {"eta": 0.001, "beta": 0.0, "epsilon": 0.05, "alpha": 0.001},
        "learnability": {},
    }


def test_the_job_id_records_every_parameter_so_a_default_written_out_is_the_same_job():
    (omitted,) = expand(grid("plr"))
    (written,) = expand(grid("plr", 'temperature = 0.1\nscore = "positive_value_loss"'))
    (as_integer,) = expand(grid("exp3s", "eta = 1"))
    (as_float,) = expand(grid("exp3s", "eta = 1.0"))
    (other,) = expand(grid("plr", "temperature = 0.3"))
    assert omitted.job_id == written.job_id and as_integer.job_id == as_float.job_id
    assert other.job_id != omitted.job_id
    assert dict(omitted.spec.teacher_params) == {
        "score": "positive_value_loss", "temperature": 0.1, "staleness": 0.1,
    }  # fmt: skip


# -- end to end: killed and resumed, bit for bit ----------------------------------------------

ZOO_GRID = """
[experiment.zoo]
teacher = ["plr", "exp3", "exp3s", "learnability"]
tasks = ["Empty-5x5", "Empty-6x6"]
seed = 1
teacher_steps = 4
student_steps = 128
eval_episodes = 4
final_eval_seeds = 1
student = {number_of_actors = 2, unroll_length = 64, hidden_sizes = [[64]]}
[experiment.zoo.teacher_params]
"""


@pytest.mark.slow
@pytest.mark.timeout(900)
@pytest.mark.xdist_group("resume")
def test_every_new_teacher_resumes_bit_for_bit_after_sigkill(tmp_path):
    from helpers import (
        FAULT_VARIABLE,
        KEEP_CHECKPOINT_VARIABLE,
        all_rows,
        assert_same_state,
        final_states,
        session_processes,
        tscl,
        tscl_background,
    )

    keep = {KEEP_CHECKPOINT_VARIABLE: "1"}
    grid = tmp_path / "zoo.toml"
    grid.write_text(ZOO_GRID)
    straight = tmp_path / "straight"
    done = tscl("run", str(grid), "-r", str(straight), "--jobs", "2", "--yes", env=keep)
    assert done.returncode == 0, done.stderr
    expected, states = all_rows(straight), final_states(straight)
    assert {r[0] for r in expected["steps"]} == {s for s in states}  # the four jobs ran

    results = tmp_path / "killed"
    args = ("run", str(grid), "-r", str(results), "--jobs", "2", "--yes")
    # the run dies once after a step-1 checkpoint (teachers updated twice), once after step 2's
    # rows but before its checkpoint (an update made in memory only)
    for moment, step in (("checkpoint", 1), ("parts", 2)):
        env = {**keep, FAULT_VARIABLE: f"at={moment} step={step} kill=run"}
        killed = tscl_background(*args, log=tmp_path / f"{moment}.log", env=env)
        killed.wait(300)
        assert killed.returncode == -9, (tmp_path / f"{moment}.log").read_text()
        for _ in range(300):  # its workers follow their parent within 30 s
            if not session_processes(killed.pid):
                break
            time.sleep(0.1)
    final = tscl(*args, env=keep)
    assert final.returncode == 0, final.stderr
    assert "resumed" in final.stderr
    assert all_rows(results) == expected
    assert_same_state(final_states(results), states)
    # the teachers learned something worth resuming: PLR scored both tasks, Exp3.S kept gains
    saved = [state["checkpoint.pt"]["teacher"] for state in states.values()]
    plr = next(t for t in saved if "scores" in t)
    assert all(plr["visited"]) and all(score != 0 for score in plr["scores"])
    assert len(next(t for t in saved if "gains" in t)["gains"]) == 3  # steps 1-3 had signals


def test_a_teachers_parameters_label_a_column_only_where_they_tell_its_jobs_apart():
    from tscl.experiments.spec import differing_keys

    specs = [job.spec for job in expand(grid("plr")) + expand(grid("exp3s"))]
    assert differing_keys(specs) == ["teacher"]  # each teacher's defaults: nothing new
    specs += [expand(grid("plr", "temperature = 0.3"))[0].spec]
    assert differing_keys(specs) == ["teacher", "teacher_params.temperature"]


def test_only_selects_by_a_teachers_parameter():
    from tscl.planning.selection import select

    jobs = expand(grid("plr")) + expand(grid("plr", "temperature = 0.3")) + expand(grid("exp3"))
    (chosen,) = select(jobs, ["teacher_params.temperature=0.3"])
    assert dict(chosen.spec.teacher_params)["temperature"] == 0.3
    assert [j.spec.teacher for j in select(jobs, ["teacher_params.gamma=0.1"])] == ["exp3"]


def test_success_rates_are_read_at_the_evaluated_steps_only():
    returns = np.array([[NAN, NAN, NAN], [0.2, 0.0, 0.9], [NAN, NAN, NAN]])
    successes = np.array([[NAN, NAN, NAN], [0.5, 0.0, 1.0], [NAN, NAN, NAN]])
    seen = History((0, 1, 2), returns, None, successes)
    np.testing.assert_array_equal(seen.evaluated_success_rates(), [[0.5, 0.0, 1.0]])
    choice = LearnabilityTeacher(TASKS3).choose(seen, rng())
    assert choice.probabilities.tolist() == [1.0, 0.0, 0.0]  # only task 0 has 0 < p < 1
    with pytest.raises(ValueError, match="no success rates"):
        History((0,), returns[:1]).evaluated_success_rates()
