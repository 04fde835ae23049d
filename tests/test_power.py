"""The seeds a two-sided two-sample t-test needs (tscl/reports/power.py), against Cohen's
(1988) table of sample sizes for 80% power at alpha 0.05, and against simulation."""

import math

import numpy as np
import pytest
from scipy import stats

from tscl.reports.power import power, seeds_needed, seeds_text


@pytest.mark.parametrize(("d", "n"), [(0.8, 26), (0.5, 64), (0.2, 394), (1.2, 12)])
def test_seeds_needed_are_the_textbook_sample_sizes(d, n):
    assert seeds_needed(effect=d * 0.3, sigma=0.3) == n  # only d = effect / sigma matters
    assert power(d * 0.3, 0.3, n) >= 0.8 > power(d * 0.3, 0.3, n - 1)


@pytest.mark.parametrize(
    ("n", "effect", "sigma"),
    [
        (10, 0.5, 0.4),
        (3, 1.5, 1.0),  # few seeds: the degrees of freedom (2n - 2 = 4) matter most here
        (3, 0.1, 1.0),  # almost no effect: half the rejections are in the lower tail
    ],
)
def test_the_power_is_the_rejection_rate_of_the_t_test_in_simulation(n, effect, sigma):
    rng = np.random.default_rng(0)
    x = rng.normal(effect, sigma, size=(20000, n))
    y = rng.normal(0.0, sigma, size=(20000, n))
    rejected = stats.ttest_ind(x, y, axis=1).pvalue < 0.05
    assert rejected.mean() == pytest.approx(power(effect, sigma, n), abs=0.01)


def test_edge_cases():
    assert seeds_needed(0.0, 1.0) is None  # no difference: no number of seeds
    assert seeds_needed(1e-4, 1.0) is None  # beyond 10,000 seeds
    assert power(1.0, 0.0, 2) == 1.0 and power(0.5, 1.0, 1) == 0.0
    assert power(0.0, 0.0, 5) == 0.0  # no difference and no noise: nothing to detect
    assert seeds_needed(10.0, 1.0) == 2  # the fewest a t-test can use
    # far into the lower tail scipy's nct.cdf gives NaN; the power stays a probability
    assert all(0.99 < power(0.54, 0.58, n) <= 1.0 for n in (200, 1000, 5000))
    assert seeds_needed(1.0, 1.0) == 17  # d = 1: Cohen's table, alpha 0.05, power 0.8
    assert math.isclose(power(-0.5, 1.0, 64), power(0.5, 1.0, 64))


def test_seed_counts_read_with_thousands_separators_like_the_cap():
    # "3581 seeds" beside "more than 10,000" on one page read as two different styles
    assert seeds_text(3581) == "3,581" and seeds_text(59) == "59"
    assert seeds_text(None) == "more than 10,000"


@pytest.mark.slow  # `tscl plan` as a subprocess over a synthetic store: 3-4 s
def test_plan_warns_when_an_experiments_seeds_cannot_separate_its_columns(tmp_path):
    """gridworld-transfer declares 3 seeds per column; at the thesis's differences and spreads
    only ALP vs RH (+1.01, sigma 0.29: 3 seeds) can be told apart. The Both block's last four
    pairs (all 0.00 in the thesis) are not counted: no number of seeds detects no difference."""
    import subprocess
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parent.parent
    result = subprocess.run(
        [str(Path(sys.executable).parent / "tscl"), "plan", "experiments.toml", "--scale", "thesis",
         "--only", "experiment=gridworld-transfer", "--results", str(tmp_path / "none")],
        cwd=root, capture_output=True, text=True, check=True,
    )  # fmt: skip
    assert (
        "warning: gridworld-transfer: 13 of 18 neighbouring column pairs cannot be told apart "
        "with 3 seeds per column" in result.stderr
    )
    assert "gridworld-teacher-reward" not in result.stderr  # only the experiment asked for


def test_a_stricter_alpha_is_passed_through_and_needs_more_seeds():
    """At alpha 0.01, d = 0.8 needs more than the 26 seeds of alpha 0.05 (the noncentral t
    gives 39), and the answer is the first n whose power at alpha 0.01 reaches 80%."""
    n = seeds_needed(effect=0.8 * 0.3, sigma=0.3, alpha=0.01)
    assert n == 39
    assert power(0.24, 0.3, n, alpha=0.01) >= 0.8 > power(0.24, 0.3, n - 1, alpha=0.01)
    rng = np.random.default_rng(1)
    x = rng.normal(0.24, 0.3, size=(20000, n))
    y = rng.normal(0.0, 0.3, size=(20000, n))
    rejected = stats.ttest_ind(x, y, axis=1).pvalue < 0.01
    assert rejected.mean() == pytest.approx(power(0.24, 0.3, n, alpha=0.01), abs=0.01)


def test_the_power_figure_draws_each_pairs_power_and_names_its_seeds():
    from tscl.reports.power import PowerCurve, power_figure

    curves = [PowerCurve("A - B", 0.36, 0.79), PowerCurve("C - D", 0.54, 0.58)]
    fig = power_figure(curves, "title", most=200)
    ax = fig.axes[0]
    drawn = [
        line
        for line in ax.lines
        if line.get_label() in {t.get_text() for t in ax.get_legend().get_texts()}
    ]
    assert [line.get_label() for line in drawn] == [
        f"A - B: {seeds_needed(0.36, 0.79)} seeds for 80%",
        f"C - D: {seeds_needed(0.54, 0.58)} seeds for 80%",
    ]
    for line, curve in zip(drawn, curves, strict=True):
        seeds, values = line.get_data()
        assert seeds[0] == 2 and seeds[-1] == 200
        assert values == pytest.approx(
            [power(curve.difference, curve.sigma, int(n)) for n in seeds]
        )
    # the power crosses 80% where seeds_needed says (the curve rises through the target)
    seeds, values = drawn[1].get_data()
    needed = seeds_needed(0.54, 0.58)
    assert all(v < 0.8 for n, v in zip(seeds, values, strict=True) if n < needed)
    assert all(v >= 0.8 for n, v in zip(seeds, values, strict=True) if n >= needed)
