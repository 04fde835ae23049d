"""The seeds a two-sided two-sample t-test needs (tscl/reports/power.py), against Cohen's
(1988) table of sample sizes for 80% power at alpha 0.05, and against simulation."""

import math

import numpy as np
import pytest
from scipy import stats

from tscl.reports.power import power, seeds_needed


@pytest.mark.parametrize(("d", "n"), [(0.8, 26), (0.5, 64), (0.2, 394), (1.2, 12)])
def test_seeds_needed_are_the_textbook_sample_sizes(d, n):
    assert seeds_needed(effect=d * 0.3, sigma=0.3) == n  # only d = effect / sigma matters
    assert power(d * 0.3, 0.3, n) >= 0.8 > power(d * 0.3, 0.3, n - 1)


def test_the_power_is_the_rejection_rate_of_the_t_test_in_simulation():
    rng = np.random.default_rng(0)
    n, effect, sigma = 10, 0.5, 0.4
    x = rng.normal(effect, sigma, size=(20000, n))
    y = rng.normal(0.0, sigma, size=(20000, n))
    rejected = stats.ttest_ind(x, y, axis=1).pvalue < 0.05
    assert rejected.mean() == pytest.approx(power(effect, sigma, n), abs=0.01)


def test_edge_cases():
    assert seeds_needed(0.0, 1.0) is None  # no difference: no number of seeds
    assert seeds_needed(1e-4, 1.0) is None  # beyond 10,000 seeds
    assert power(1.0, 0.0, 2) == 1.0 and power(0.5, 1.0, 1) == 0.0
    assert math.isclose(power(-0.5, 1.0, 64), power(0.5, 1.0, 64))
