"""The per-seed aggregates of a report cell (tscl/reports/statistics.py: the seeds are one
stratum of its bootstrap) on values whose answers are known: by hand, by enumerating every
resample, or by the normal approximation."""

import numpy as np
import pytest

from tscl.reports.statistics import STATISTICS, maximum
from tscl.reports.statistics import seed_iqm as interquartile_mean
from tscl.reports.statistics import seed_mean as mean


def test_max_is_the_best_seed_with_the_sample_standard_deviation():
    result = maximum(np.array([0.2, 0.5, 0.8]))
    assert result.value == 0.8
    assert result.spread == pytest.approx(0.3)  # sqrt(((-.3)^2 + 0 + .3^2) / (3 - 1))
    assert maximum(np.array([0.4])).spread is None  # one seed has no spread (not 0)
    # two seeds (a partial cell of the thesis's three) already have a spread: |a - b| / sqrt(2)
    assert maximum(np.array([0.2, 0.6])).spread == pytest.approx(0.4 / np.sqrt(2))


def test_one_seed_or_identical_seeds_give_a_point_interval():
    for aggregate in (mean, interquartile_mean):
        one = aggregate(np.array([0.3]))
        assert (one.value, one.low, one.high) == (0.3, 0.3, 0.3)
        same = aggregate(np.array([0.5, 0.5, 0.5]))
        assert (same.value, same.low, same.high) == (0.5, 0.5, 0.5)


def test_two_seeds_bootstrap_to_their_extremes():
    # resampling [0, 1]: means 0, 0.5, 1 with probabilities 1/4, 1/2, 1/4, so the 2.5th and
    # 97.5th percentiles of 2,000 resampled means are 0 and 1
    result = mean(np.array([0.0, 1.0]))
    assert (result.value, result.low, result.high) == (0.5, 0.0, 1.0)


def test_the_mean_interval_is_the_95_percent_one():
    values = np.random.default_rng(7).normal(0.5, 0.1, size=40)
    result = mean(values)
    half_width = 1.96 * values.std(ddof=1) / np.sqrt(len(values))
    assert result.low < result.value < result.high
    assert result.value == pytest.approx(values.mean())
    # the percentile bootstrap agrees with the normal approximation to within 15%
    assert (result.high - result.low) / 2 == pytest.approx(half_width, rel=0.15)
    assert (result.low + result.high) / 2 == pytest.approx(values.mean(), abs=0.2 * half_width)
    assert mean(values) == result  # a fixed generator: the same report every time


def test_iqm_drops_a_quarter_at_each_end():
    # 8 values: the IQM is the mean of the middle four, whatever the outliers
    values = np.array([-100.0, 0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 100.0])
    result = interquartile_mean(values)
    assert result.value == pytest.approx(np.mean([0.1, 0.2, 0.3, 0.4]))
    assert -100 < result.low <= result.value <= result.high < 100


@pytest.mark.parametrize("runs", [1, 2, 3, 4, 5, 8, 13, 54])
def test_the_iqm_is_scipys_trim_mean_bit_for_bit(runs):
    # scipy (the stats extra, in dev) is the reference; tscl computes it with numpy alone
    from scipy import stats

    from tscl.reports.statistics import iqm

    rng = np.random.default_rng(runs)
    per_task = [rng.normal(size=(50, runs)), rng.normal(size=(50, 2 * runs))]
    expected = stats.trim_mean(np.concatenate(per_task, axis=-1), 0.25, axis=-1)
    assert np.array_equal(iqm(per_task), expected)


def test_every_statistic_is_registered_by_its_cli_name():
    assert {"max": maximum, "mean": mean, "iqm": interquartile_mean} == STATISTICS
    from tscl.cli.report_command import StatisticName
    from tscl.reports.statistic_names import STATISTIC_RECORDS
    from tscl.reports.statistics import RUN_STATISTICS, iqm, optimality_gap

    # the CLI lists its --stat choices without importing the statistics; they must be the registries'
    assert [s.value for s in StatisticName] == [*STATISTICS, *RUN_STATISTICS]
    assert RUN_STATISTICS["iqm-runs"] is iqm and RUN_STATISTICS["optimality-gap"] is optimality_gap
    # a runs x tasks statistic names its total row; only the gap is better low
    assert all(r.label for r in STATISTIC_RECORDS if r.name in RUN_STATISTICS)
    assert [r.name for r in STATISTIC_RECORDS if r.lower_is_better] == ["optimality-gap"]


def test_the_mean_interval_is_the_percentile_bootstrap_by_enumeration():
    """All 5^5 = 3,125 equally likely resamples of five seeds, enumerated: the 2.5th and 97.5th
    percentiles of their means are 0.08 and 0.56, which 2,000 random resamples reproduce here
    (a bias-corrected (BCa) interval would be 0.10 to 0.60, a basic one 0.04 to 0.52)."""
    import itertools

    values = np.array([0.0, 0.1, 0.2, 0.4, 0.8])
    means = [np.mean(resample) for resample in itertools.product(values, repeat=len(values))]
    exact_low, exact_high = np.quantile(means, [0.025, 0.975])
    result = mean(values)
    assert (exact_low, exact_high) == pytest.approx((0.08, 0.56))
    assert (result.low, result.high) == pytest.approx((exact_low, exact_high), abs=1e-9)
