"""Every teacher against its written definition over long histories (docs/testing.md, "Seams").

A history of one evaluated row cannot tell "the latest evaluation" from "every evaluation", nor
"the latest evaluated row" from "the latest row". So each teacher here is driven through 48
CMDP steps over 4 tasks whose returns and success rates change over time, evaluated every step
and every third step (NaN rows between), with ties built in on purpose (task 2 copies task 0's
returns for a stretch, returns on a grid of 1/8 so that differences tie exactly), and at every
step its distribution is compared with a reference written here from docs/teachers.md, in plain
loops over the definition, not with the teacher's code.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from tscl.rl.config import TeacherPPOConfig
from tscl.teachers.bandits import Exp3STeacher, Exp3Teacher
from tscl.teachers.base import History, Training
from tscl.teachers.heuristics import (
    LearningProgressTeacher,
    SequenceTeacher,
    ThompsonTeacher,
    WindowTeacher,
)
from tscl.teachers.learnability import LearnabilityTeacher
from tscl.teachers.observations import OBSERVATIONS
from tscl.teachers.ppo_teacher import PPOTeacher
from tscl.teachers.replay import PrioritizedReplayTeacher

N, STEPS = 4, 48
TASKS = tuple(f"task-{i}" for i in range(N))
TIED = range(10, 30)  # the steps at which task 2's returns are task 0's


def synthetic(eval_every: int, seed: int = 7) -> tuple[list[int], np.ndarray, np.ndarray]:
    """(chosen, returns, success rates) of STEPS steps; NaN rows at the unevaluated steps.
    Returns climb, plateau and fall again (forgetting), on a grid of 1/8."""
    rng = np.random.default_rng(seed)
    chosen = rng.integers(N, size=STEPS).tolist()
    drift = rng.normal(0.02, 0.08, size=(STEPS, N))
    drift[STEPS // 2 :, 1] -= 0.1  # task 1 is being forgotten in the second half
    returns = np.round(np.clip(np.cumsum(drift, axis=0), 0, 1) * 8) / 8
    returns[TIED, 2] = returns[TIED, 0]
    successes = np.clip(returns + rng.normal(0, 0.1, size=returns.shape), 0, 1)
    successes[TIED, 2] = successes[TIED, 0]
    for t in range(STEPS):
        if (t + 1) % eval_every:
            returns[t] = successes[t] = np.nan
    return chosen, returns, successes


def evaluated_rows(rows: np.ndarray) -> list[np.ndarray]:
    return [row for row in rows if not np.isnan(row).all()]


def greedy(scores, epsilon: float) -> np.ndarray:
    """The argmax, ties uniform, mixed with epsilon-uniform exploration."""
    top = max(scores)
    best = [i for i in range(N) if scores[i] == top]
    return np.array([epsilon / N + ((1 - epsilon) / len(best) if i in best else 0.0)
                     for i in range(N)])  # fmt: skip


# -- the written definitions, step t seeing rows 0..t-1 -----------------------------------------


def lp(chosen, rows, epsilon):
    """docs/teachers.md: argmax of r_t - r_{t-1} over the last two evaluations, ties uniform."""
    seen = evaluated_rows(rows)
    scores = [0.0] * N if len(seen) < 2 else [seen[-1][i] - seen[-2][i] for i in range(N)]
    return greedy(scores, epsilon)


def window(chosen, rows, size, epsilon):
    """argmax of |slope| of the least-squares line through each task's last `size` returns."""
    seen = evaluated_rows(rows)[-size:]
    if len(seen) < 2:
        return greedy([0.0] * N, epsilon)
    x = list(range(len(seen)))
    mean_x = sum(x) / len(x)
    slopes = []
    for i in range(N):
        y = [row[i] for row in seen]
        mean_y = sum(y) / len(y)
        numerator = sum((a - mean_x) * (b - mean_y) for a, b in zip(x, y, strict=True))
        slopes.append(abs(numerator / sum((a - mean_x) ** 2 for a in x)))
    if len(set(np.round(slopes, 12))) < len(set(slopes)):  # a float near-tie: read as a tie
        slopes = list(np.round(slopes, 12))
    return greedy(slopes, epsilon)


def thompson(chosen, rows, buffer_size):
    """One uniform draw from each task's buffer of its last `buffer_size` learning-progress
    values, argmax of |draw|, ties split: the exact probabilities, every draw enumerated."""
    seen = evaluated_rows(rows)
    progress = [seen[k + 1] - seen[k] for k in range(len(seen) - 1)][-buffer_size:]
    if not progress:
        return np.full(N, 1 / N)
    wins = np.zeros(N)
    for draw in itertools.product(range(len(progress)), repeat=N):
        values = [abs(progress[k][i]) for i, k in enumerate(draw)]
        best = [i for i in range(N) if values[i] == max(values)]
        for i in best:
            wins[i] += 1 / len(best)
    return wins / len(progress) ** N


def learnability(chosen, rows, success_rows):
    """p (1 - p) of the latest evaluated success rates, normalised; uniform when all are 0."""
    seen = evaluated_rows(success_rows)
    if not seen:
        return np.full(N, 1 / N)
    scores = [p * (1 - p) for p in seen[-1]]
    total = sum(scores)
    return np.array([s / total for s in scores]) if total > 0 else np.full(N, 1 / N)


def return_gains(chosen, rows):
    """Per step, the chosen task's return since the previous evaluation (None: no signal)."""
    gains, previous = [], None
    for t, row in enumerate(rows):
        evaluated = not np.isnan(row).all()
        gains.append(row[chosen[t]] - previous[chosen[t]] if evaluated and previous is not None
                     else None)  # fmt: skip
        previous = row if evaluated else previous
    return gains


def exp3_run(chosen, rows, gamma):
    """EXP3 (docs/teachers.md): weights, not their logarithms, over the whole run."""
    w, out = [1.0] * N, []
    for t, gain in enumerate(return_gains(chosen, rows)):
        p = [(1 - gamma) * wi / sum(w) + gamma / N for wi in w]
        out.append(np.array(p))
        if gain is not None:
            a = chosen[t]
            w[a] *= np.exp(gamma * gain / p[a] / N)
    return out


def quantile(values, q):
    ordered, position = sorted(values), q * (len(values) - 1)
    low = int(np.floor(position))
    high = min(low + 1, len(ordered) - 1)
    return ordered[low] + (position - low) * (ordered[high] - ordered[low])


def exp3s_run(chosen, rows, eta, beta, epsilon, alpha):
    """Exp3.S with Graves et al.'s rescaling by the 20th and 80th percentiles of the gains."""
    w, gains, out = [0.0] * N, [], []
    for t, gain in enumerate(return_gains(chosen, rows)):
        total = sum(np.exp(wi) for wi in w)
        p = [(1 - epsilon) * np.exp(wi) / total + epsilon / N for wi in w]
        out.append(np.array(p))
        if gain is None:
            continue
        gains.append(gain)
        low, high = quantile(gains, 0.2), quantile(gains, 0.8)
        r = -1.0 if gain < low else 1.0 if gain > high else (
            0.0 if high == low else 2 * (gain - low) / (high - low) - 1)  # fmt: skip
        reward = [beta / p[i] + (r / p[i] if i == chosen[t] else 0.0) for i in range(N)]
        x = [np.exp(w[i] + eta * reward[i]) for i in range(N)]
        w = [np.log((1 - alpha) * x[i] + alpha / (N - 1) * (sum(x) - x[i])) for i in range(N)]
    return out


def plr_run(chosen, scores, temperature, staleness):
    """PLR over tasks: unvisited tasks first, uniformly; then rank prioritisation (ties by task
    order) mixed with staleness (steps since each task was last chosen)."""
    latest, last_chosen, out = [None] * N, [None] * N, []
    for t, task in enumerate(chosen):
        if any(s is None for s in latest):
            unvisited = [float(s is None) for s in latest]
            out.append(np.array(unvisited) / sum(unvisited))
        else:
            order = sorted(range(N), key=lambda i: (-latest[i], i))
            h = [0.0] * N
            for rank, i in enumerate(order, start=1):
                h[i] = (1 / rank) ** (1 / temperature)
            stale = [t - last_chosen[i] for i in range(N)]
            out.append(np.array([(1 - staleness) * h[i] / sum(h) + staleness * stale[i] / sum(stale)
                                 for i in range(N)]))  # fmt: skip
        latest[task], last_chosen[task] = scores[t], t + 1
    return out


# -- driving a teacher -----------------------------------------------------------------------------


def drive(teacher, chosen, rows, successes, scores=None):
    """The teacher's distribution at every step of the history (as a job: choose, then update
    with the step's row), the step's choice discarded: the history's own is the one taken."""
    found = []
    for t in range(STEPS):
        past = History(tuple(chosen[:t]), rows[:t].reshape(t, N), None, successes[:t].reshape(t, N))
        choice = teacher.choose(past, np.random.default_rng(t))
        assert choice.probabilities[choice.task_index] > 0, t
        found.append(np.asarray(choice.probabilities, dtype=float))
        training = Training(chosen[t], 64, scores[t] if scores else 0.0, 0.0)
        now = History(tuple(chosen[: t + 1]), rows[: t + 1], None, successes[: t + 1], training)
        teacher.update(now, float("nan"))
    return found


def stateless(reference):
    def run(chosen, rows, successes, *args):
        return [reference(chosen[:t], rows[:t], *args) for t in range(STEPS)]

    return run


EVAL_EVERY = [1, 3]


@pytest.mark.parametrize("eval_every", EVAL_EVERY)
@pytest.mark.parametrize("epsilon", [0.0, 0.2])
def test_lp_and_window_follow_their_definitions(eval_every, epsilon):
    chosen, rows, successes = synthetic(eval_every)
    teacher = LearningProgressTeacher(TASKS, epsilon)
    expected = stateless(lp)(chosen, rows, successes, epsilon)
    np.testing.assert_allclose(drive(teacher, chosen, rows, successes), expected, atol=1e-12)
    for size in (2, 5):
        teacher = WindowTeacher(TASKS, size, epsilon)
        expected = stateless(window)(chosen, rows, successes, size, epsilon)
        got = drive(teacher, chosen, rows, successes)
        np.testing.assert_allclose(got, expected, atol=1e-12, err_msg=f"window {size}")


def test_the_built_in_ties_are_ties():
    """The comparisons above met real ties: LP's and the window's over the copied stretch."""
    chosen, rows, _successes = synthetic(1)
    tied_lp = [t for t in range(12, 30) if max(lp(chosen, rows[:t], 0.0)) < 1]
    assert len(tied_lp) >= 5, tied_lp
    tied_window = [t for t in range(12, 30) if max(window(chosen, rows[:t], 5, 0.0)) < 1]
    assert len(tied_window) >= 5, tied_window


@pytest.mark.parametrize("eval_every", EVAL_EVERY)
def test_thompson_follows_its_definition(eval_every):
    chosen, rows, successes = synthetic(eval_every)
    for buffer_size in (1, 3):
        teacher = ThompsonTeacher(TASKS, buffer_size)
        expected = stateless(thompson)(chosen, rows, successes, buffer_size)
        got = drive(teacher, chosen, rows, successes)
        # a 1,000-draw estimate of the exact probabilities: within 5 standard errors
        np.testing.assert_allclose(got, expected, atol=0.08, err_msg=f"buffer {buffer_size}")


@pytest.mark.parametrize("eval_every", EVAL_EVERY)
def test_learnability_reads_the_latest_evaluated_success_rates(eval_every):
    chosen, rows, successes = synthetic(eval_every)
    expected = [learnability(chosen[:t], rows[:t], successes[:t]) for t in range(STEPS)]
    got = drive(LearnabilityTeacher(TASKS), chosen, rows, successes)
    np.testing.assert_allclose(got, expected, atol=1e-12)
    assert len({tuple(p) for p in expected}) > STEPS // eval_every // 2  # the rates move


@pytest.mark.parametrize("eval_every", EVAL_EVERY)
def test_the_bandits_follow_their_definitions_over_the_whole_run(eval_every):
    chosen, rows, successes = synthetic(eval_every)
    got = drive(Exp3Teacher(TASKS, gamma=0.3), chosen, rows, successes)
    np.testing.assert_allclose(got, exp3_run(chosen, rows, 0.3), rtol=1e-9)
    settings = {"eta": 0.5, "beta": 0.05, "epsilon": 0.1, "alpha": 0.05}
    got = drive(Exp3STeacher(TASKS, **settings), chosen, rows, successes)
    expected = exp3s_run(chosen, rows, **settings)
    np.testing.assert_allclose(got, expected, rtol=1e-9)
    assert np.ptp(expected[-1]) > 0.05  # the weights moved


def test_plr_follows_its_definition_with_ties_by_task_order():
    chosen, rows, successes = synthetic(1)
    # scores on a coarse grid, so that ranks tie often: the documented rule is task order
    scores = (np.random.default_rng(3).integers(0, 3, size=STEPS) / 4).tolist()
    teacher = PrioritizedReplayTeacher(TASKS, temperature=0.5, staleness=0.2)
    got = drive(teacher, chosen, rows, successes, scores)
    np.testing.assert_allclose(got, plr_run(chosen, scores, 0.5, 0.2), rtol=1e-12)


@pytest.mark.parametrize("eval_every", EVAL_EVERY)
@pytest.mark.parametrize("rule", ["every", "threshold"])
def test_sequence_switches_by_its_definition(eval_every, rule):
    chosen, rows, successes = synthetic(eval_every)
    sequence = ("task-3", "task-1", "task-0")
    teacher = SequenceTeacher(TASKS, sequence, rule, switch_every=7, switch_threshold=0.5)
    got = drive(teacher, chosen, rows, successes)
    position, expected = 0, []
    for t in range(STEPS):
        expected.append(np.eye(N)[TASKS.index(sequence[position])])
        if rule == "every":
            position = min((t + 1) // 7, len(sequence) - 1)
        elif not np.isnan(rows[t]).all() and rows[t][TASKS.index(sequence[position])] >= 0.5:
            position = min(position + 1, len(sequence) - 1)
    np.testing.assert_array_equal(got, expected)
    assert len({tuple(p) for p in expected}) >= 2  # it switched


# -- the PPO teacher's observations -----------------------------------------------------------------


def reference_observation(name, chosen, rows, alpha=0.5, fast=0.5, slow=0.1):
    """docs/teachers.md, "Observations", over the evaluated rows (steps counted from 1)."""
    seen = evaluated_rows(rows)
    latest = seen[-1] if seen else np.zeros(N)

    def ema(a):
        if not seen:
            return np.zeros(N)
        value = seen[0]
        for row in seen[1:]:
            value = a * row + (1 - a) * value
        return value

    progress = seen[-1] - seen[-2] if len(seen) >= 2 else np.zeros(N)
    if name == "rh":
        last = [max([s + 1 for s, task in enumerate(chosen) if task == i], default=0)
                for i in range(N)]  # fmt: skip
        return np.array([v for i in range(N) for v in (latest[i], last[i])])
    if name == "ptr":
        one_hot = np.zeros(N + 1)
        if chosen:
            one_hot[chosen[-1]], one_hot[-1] = 1.0, latest[chosen[-1]]
        return one_hot
    return {"lp": progress, "alp": np.abs(progress), "ema": ema(alpha),
            "fs-ema": ema(fast) - ema(slow)}[name]  # fmt: skip


@pytest.mark.parametrize("eval_every", EVAL_EVERY)
@pytest.mark.parametrize("name", [n for n, kind in OBSERVATIONS.items() if kind.compute])
def test_the_ppo_teacher_observes_by_its_definition(name, eval_every):
    chosen, rows, successes = synthetic(eval_every)
    teacher = PPOTeacher(TASKS, observation=name, alpha=0.3, fast_alpha=0.6, slow_alpha=0.2,
                         pca_components=2, teacher_ppo=TeacherPPOConfig(hidden_sizes=(8,)),
                         seed=0, teacher_steps=STEPS)  # fmt: skip
    for t in range(STEPS):
        past = History(tuple(chosen[:t]), rows[:t].reshape(t, N), None, successes[:t].reshape(t, N))
        choice = teacher.choose(past, np.random.default_rng(t))
        expected = reference_observation(name, chosen[:t], rows[:t], 0.3, 0.6, 0.2)
        np.testing.assert_allclose(choice.observation, expected, atol=1e-12, err_msg=f"step {t}")
        now = History(tuple(chosen[: t + 1]), rows[: t + 1], None, successes[: t + 1])
        teacher.update(now, float(np.nansum(rows[t])) if not np.isnan(rows[t]).all() else np.nan)
