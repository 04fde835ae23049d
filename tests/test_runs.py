"""Aggregates over runs x tasks with stratified-bootstrap intervals (tscl/reports/statistics.py),
against their published definitions: hand computations, properties only stratification has,
and rliable's own outputs.

The rliable reference numbers below were computed once with rliable 1.2.0 (arch 6.3.0,
numpy 1.26) in a separate virtual environment, since rliable is not a tscl dependency:
`rly.get_interval_estimates({"X": X}, lambda s: np.array([metrics.aggregate_iqm(s)]),
reps=50000)` after `np.random.seed(0)`, and likewise for aggregate_mean, aggregate_median,
aggregate_optimality_gap, probability_of_improvement(X, Y) and
create_performance_profile({"X": X}, [0.25, 0.5, 0.75]). Point estimates must agree exactly;
interval ends are Monte Carlo estimates from different generators, so they agree within 0.015.
"""

import numpy as np
import pytest

from tscl.reports import statistics as runs

X = np.array(
    [
        [0.625, 0.897, 0.776, 0.225],
        [0.3, 0.874, 0.005, 0.821],
        [0.797, 0.468, 0.303, 0.278],
        [0.255, 0.445, 0.505, 0.553],
        [0.996, 0.793, 0.622, 0.989],
    ]
)  # 5 runs x 4 tasks
Y = np.array([[0.181, 0.42, 0.112, 0.347], [0.554, 0.385, 0.112, 0.835], [0.391, 0.611, 0.495, 0.222],
              [0.6, 0.281, 0.17, 0.345], [0.231, 0.405, 0.478, 0.802]])  # fmt: skip
RLIABLE = {  # statistic: (point, (low, high)) from rliable 1.2.0
    "iqm-runs": (0.5887, (0.41959750000000007, 0.7444999999999999)),
    "mean-runs": (0.57635, (0.46030000000000004, 0.6920512500000001)),
    "median-runs": (0.5839000000000001, (0.43979750000000006, 0.7203999999999999)),
    "optimality-gap": (0.4236500000000001, (0.3079487499999999, 0.5397)),
}
RLIABLE_POI = (0.7400000000000001, (0.5700000000000001, 0.8899999999999999))
RLIABLE_PROFILE = ([0.9, 0.6, 0.4], [0.75, 0.4, 0.2], [1.0, 0.8, 0.6])


def by_task(matrix):
    return {f"task{t}": matrix[:, t] for t in range(matrix.shape[1])}


@pytest.mark.parametrize("name", list(RLIABLE))
def test_aggregates_agree_with_rliable(name):
    point, (low, high) = RLIABLE[name]
    found = runs.estimate(by_task(X), runs.RUN_STATISTICS[name], reps=20000)
    assert found.value == pytest.approx(point, abs=1e-12)
    assert found.low == pytest.approx(low, abs=0.015) and found.high == pytest.approx(
        high, abs=0.015
    )


def test_probability_of_improvement_and_profile_agree_with_rliable():
    found = runs.probability_of_improvement(by_task(X), by_task(Y), reps=20000)
    point, (low, high) = RLIABLE_POI
    assert found.value == pytest.approx(point, abs=1e-12)
    assert found.low == pytest.approx(low, abs=0.015) and found.high == pytest.approx(
        high, abs=0.015
    )
    value, low, high = runs.performance_profile(by_task(X), np.array([0.25, 0.5, 0.75]), reps=20000)
    np.testing.assert_allclose(value, RLIABLE_PROFILE[0], atol=1e-12)
    np.testing.assert_allclose(
        low, RLIABLE_PROFILE[1], atol=0.051
    )  # fractions of 20: steps of 0.05
    np.testing.assert_allclose(high, RLIABLE_PROFILE[2], atol=0.051)


def test_the_point_estimates_by_hand():
    scores = {"a": [0.0, 0.2, 0.4, 1.0], "b": [0.1, 0.3, 0.6, 0.8]}
    # IQM: the 8 scores sorted 0 .1 .2 .3 .4 .6 .8 1; trim 2 per side -> mean(.2 .3 .4 .6) = .375
    assert runs.estimate(scores, runs.iqm).value == pytest.approx(0.375)
    assert runs.estimate(scores, runs.mean).value == pytest.approx(3.4 / 8)
    # median over tasks of the task means (0.4, 0.45): with two tasks, their mean
    assert runs.estimate(scores, runs.median).value == pytest.approx(0.425)
    # gap: 1 - mean(min(score, 1)) = 1 - 3.4 / 8
    assert runs.estimate(scores, runs.optimality_gap).value == pytest.approx(1 - 3.4 / 8)
    assert runs.estimate(scores, runs.fraction_above(0.5)).value == pytest.approx(3 / 8)


def test_the_bootstrap_resamples_within_each_task_never_across():
    """Task a's runs all score 0, task b's all 1: every stratified resample has mean 0.5, so the
    interval is the point. A bootstrap that pooled the runs would draw means from 0 to 1."""
    found = runs.estimate({"a": [0.0, 0.0, 0.0], "b": [1.0, 1.0, 1.0]}, runs.mean)
    assert (found.value, found.low, found.high) == (0.5, 0.5, 0.5)


def test_the_bootstrap_distribution_matches_exhaustive_enumeration():
    """Two tasks of two runs: a task's resample mean is a, (a + b) / 2 or b with probability
    1/4, 1/2, 1/4; the 9 combinations give the exact distribution of the mean of means. Its
    2.5% and 97.5% quantiles are the smallest and largest values (each has probability 1/16)."""
    scores = {"a": [0.0, 0.4], "b": [0.2, 1.0]}
    exact = {}
    for ma, pa in ((0.0, 0.25), (0.2, 0.5), (0.4, 0.25)):
        for mb, pb in ((0.2, 0.25), (0.6, 0.5), (1.0, 0.25)):
            exact[(ma + mb) / 2] = exact.get((ma + mb) / 2, 0.0) + pa * pb
    found = runs.estimate(scores, runs.mean, reps=20000)
    assert found.low == pytest.approx(min(exact)) and found.high == pytest.approx(max(exact))
    # and its mean is the point estimate: the exact distribution's mean
    assert sum(v * p for v, p in exact.items()) == pytest.approx(found.value)


def test_probability_of_improvement_by_hand():
    # per task P(X > Y) + P(X = Y) / 2 over the 2 x 2 run pairs, averaged over the tasks
    x = {"a": [1.0, 0.0], "b": [0.5, 0.5]}
    y = {"a": [0.0, 0.0], "b": [0.5, 1.0]}
    # a: pairs (1,0) (1,0) (0,0) (0,0) -> 2 wins + 2 ties -> (2 + 1) / 4; b: 2 ties, 2 losses -> 1/4
    assert runs.probability_of_improvement(x, y).value == pytest.approx((3 / 4 + 1 / 4) / 2)
    better = runs.probability_of_improvement({"a": [1.0, 0.9]}, {"a": [0.1, 0.2]})
    assert (better.value, better.low, better.high) == (1.0, 1.0, 1.0)


def test_tasks_may_have_different_numbers_of_runs_and_need_at_least_one():
    found = runs.estimate({"a": [0.0, 1.0, 1.0], "b": [0.5]}, runs.mean)
    assert found.value == pytest.approx(2.5 / 4)
    with pytest.raises(ValueError, match=r"^every task needs at least one run$"):
        runs.estimate({"a": [0.5], "b": []}, runs.mean)


def test_compare_columns_reads_names_that_contain_commas():
    from tscl.foundation.errors import UsageError
    from tscl.reports.comparisons import split_columns
    from tscl.reports.tables import TableSpec

    spec = TableSpec(
        "t",
        "tab:t",
        "T",
        columns=(("teacher=lp, transfer=policy", {}), ("A", {}), ("B", {})),
        rows=("total",),
    )
    assert split_columns(spec, "teacher=lp, transfer=policy,B") == [
        "teacher=lp, transfer=policy",
        "B",
    ]
    assert split_columns(spec, "A,B") == ["A", "B"]
    with pytest.raises(UsageError, match="unknown: 'C'"):
        split_columns(spec, "A,C")
    with pytest.raises(UsageError, match="two or more"):
        split_columns(spec, "A")
    # case does not matter; each unknown name is named, beside the valid ones
    assert split_columns(spec, "a,TEACHER=LP, transfer=policy") == [
        "A",
        "teacher=lp, transfer=policy",
    ]
    with pytest.raises(UsageError, match=r"unknown: 'C', 'D'; its columns: teacher=lp, "):
        split_columns(spec, "C,A,D")


def _bootstrap_by_hand(tasks_runs, reps, seed, statistic):
    """The documented procedure (docs/reports.md): one generator seeded with `seed`; per task,
    in order, `reps` resamples of its n runs drawn as n indices with replacement; the
    statistic of each resample; the 2.5th and 97.5th percentiles."""
    rng = np.random.default_rng(seed)
    resampled = []
    for task_runs in tasks_runs:
        task_runs = np.asarray(task_runs, dtype=float)
        resampled.append(task_runs[rng.integers(len(task_runs), size=(reps, len(task_runs)))])
    return tuple(np.percentile(statistic(resampled), [2.5, 97.5]))


def test_the_interval_is_the_95_percent_percentile_interval_of_the_seeded_bootstrap():
    scores = by_task(X)
    for name, statistic in runs.RUN_STATISTICS.items():
        found = runs.estimate(scores, statistic, reps=500)
        expected = _bootstrap_by_hand(scores.values(), 500, 0, statistic)
        assert (found.low, found.high) == pytest.approx(expected, abs=1e-12), name
    seeded = runs.estimate(scores, runs.mean, reps=500, seed=7)
    assert (seeded.low, seeded.high) == pytest.approx(
        _bootstrap_by_hand(scores.values(), 500, 7, runs.mean), abs=1e-12
    )


def test_the_improvement_interval_resamples_x_then_y_from_one_generator():
    """X's tasks first, then Y's, from the same seeded generator; ties count one half in
    every resample (Y's runs tie X's often here: both are 0 or 1)."""
    x = {"a": [1.0, 0.0, 1.0], "b": [0.0, 1.0, 1.0]}
    y = {"a": [1.0, 0.0, 0.0], "b": [1.0, 1.0, 0.0]}
    found = runs.probability_of_improvement(x, y, reps=400, seed=3)
    rng = np.random.default_rng(3)
    draws = [np.asarray(v)[rng.integers(3, size=(400, 3))] for v in (*x.values(), *y.values())]
    per_task = [
        (a[:, :, None] > b[:, None, :]).mean(axis=(1, 2))
        + 0.5 * (a[:, :, None] == b[:, None, :]).mean(axis=(1, 2))
        for a, b in zip(draws[:2], draws[2:], strict=True)
    ]
    expected = np.percentile(np.mean(per_task, axis=0), [2.5, 97.5])
    assert (found.low, found.high) == pytest.approx(tuple(expected), abs=1e-12)
    with pytest.raises(ValueError, match=r"^the two columns share no task$"):
        runs.probability_of_improvement({"a": [1.0]}, {"b": [1.0]})
    # without a seed: generator seed 0, so that a report is reproducible (scores with many
    # distinct values, so that another seed gives another interval)
    x, y = by_task(X), by_task(Y)
    unseeded = runs.probability_of_improvement(x, y, reps=400)
    assert unseeded == runs.probability_of_improvement(x, y, reps=400, seed=0)
    assert unseeded != runs.probability_of_improvement(x, y, reps=400, seed=1)


def test_the_profile_counts_scores_strictly_above_each_threshold_with_a_seeded_interval():
    """The fraction of runs x tasks scoring above tau (a score equal to tau is not above it, as
    in rliable), its interval the 2.5 and 97.5 percentiles over one stratified resample shared
    by every threshold, from generator seed 0 unless another is given."""
    scores = {"a": [0.0, 0.5, 1.0], "b": [0.5, 0.25]}
    thresholds = np.array([0.25, 0.5])
    value, low, high = runs.performance_profile(scores, thresholds, reps=300)
    np.testing.assert_array_equal(value, [3 / 5, 1 / 5])  # above 0.25: 0.5, 1.0, 0.5
    rng = np.random.default_rng(0)
    draws = np.concatenate(
        [np.asarray(v)[rng.integers(len(v), size=(300, len(v)))] for v in scores.values()], axis=1
    )
    above = (draws[:, None, :] > thresholds[None, :, None]).mean(axis=2)
    np.testing.assert_allclose(low, np.percentile(above, 2.5, axis=0), atol=1e-12)
    np.testing.assert_allclose(high, np.percentile(above, 97.5, axis=0), atol=1e-12)
    again = runs.performance_profile(scores, thresholds, reps=300, seed=0)
    np.testing.assert_array_equal(np.stack(again), np.stack((value, low, high)))
    many, levels = by_task(X), np.array([0.25, 0.5, 0.75])
    unseeded = np.stack(runs.performance_profile(many, levels, reps=300))
    np.testing.assert_array_equal(
        unseeded, np.stack(runs.performance_profile(many, levels, reps=300, seed=0))
    )
    assert not np.array_equal(
        unseeded, np.stack(runs.performance_profile(many, levels, reps=300, seed=1))
    )


def test_an_improvement_interval_needs_two_runs_of_each_column_on_every_shared_task():
    two, one = {"a": [1.0, 0.0], "b": [0.5, 0.2]}, {"a": [1.0], "b": [0.3, 0.1]}
    assert runs.resamples_both(two, two)
    assert not runs.resamples_both(two, one) and not runs.resamples_both(one, two)
    assert runs.resamples_both(two, {"b": [0.3, 0.1], "c": [1.0]})  # c is not shared


@pytest.mark.parametrize(
    ("low", "high", "shown"),
    [
        (0.33, 0.4951, "[0.33, 0.495]"),  # excludes 0.5: the text must not say 0.50
        (0.5049, 0.61, "[0.505, 0.61]"),
        (0.33, 0.49996, "[0.33, 0.5000]"),  # 4 decimals at most
        (0.41, 0.5, "[0.41, 0.50]"),  # 0.5 itself: the interval holds it
        (0.371, 0.512, "[0.37, 0.51]"),
    ],
)
def test_an_interval_endpoint_never_rounds_onto_one_half(low, high, shown):
    assert runs.probability_interval(runs.Estimate(0.4, low, high)) == shown


def test_no_seeds_and_no_runs_give_nan_of_the_right_shape_not_an_error():
    """A cell whose every seed is missing: NaN with no interval (not an IndexError); an IQM
    over no runs: NaN for each resample (one per row), as over any number of runs."""
    import math

    from tscl.reports.statistics import iqm, seed_iqm, seed_mean

    for aggregate in (seed_mean(np.array([])), seed_iqm(np.array([]))):
        assert math.isnan(aggregate.value) and aggregate.low is None and aggregate.high is None
    empty = iqm([np.zeros((5, 0))])
    assert empty.shape == (5,) and np.isnan(empty).all()
