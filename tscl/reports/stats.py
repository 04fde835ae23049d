"""Aggregates over seeds: plain `values -> Aggregate` functions, chosen by name (`--stat`).

`max` is the thesis's convention ("maximum ± standard deviation" over the three seeds; the
sample standard deviation, ddof=1). `mean` and `iqm` (interquartile mean, rliable's recommended
point estimate) come with 95% percentile-bootstrap confidence intervals over the seeds
(scipy.stats.bootstrap, 2,000 resamples, a fixed random_state so reports are reproducible).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy import stats


@dataclass(frozen=True)
class Aggregate:
    value: float
    spread: float | None = None  # the standard deviation (stat "max")
    low: float | None = None  # the confidence interval (stats "mean", "iqm")
    high: float | None = None


def _interval(
    values: np.ndarray, statistic: Callable[[np.ndarray], float]
) -> tuple[float | None, float | None]:
    if len(values) < 2 or np.all(values == values[0]):
        return (float(values[0]), float(values[0])) if len(values) else (None, None)
    result = stats.bootstrap(
        (values,), statistic, n_resamples=2000, confidence_level=0.95, method="percentile",
        random_state=np.random.default_rng(0), vectorized=True,
    )  # fmt: skip
    return float(result.confidence_interval.low), float(result.confidence_interval.high)


def maximum(values: np.ndarray) -> Aggregate:
    spread = float(np.std(values, ddof=1)) if len(values) > 1 else 0.0
    return Aggregate(float(np.max(values)), spread=spread)


def mean(values: np.ndarray) -> Aggregate:
    low, high = _interval(values, np.mean)
    return Aggregate(float(np.mean(values)), low=low, high=high)


def _iqm(x: np.ndarray, axis: int = -1) -> np.ndarray:
    # rliable's IQM: scipy's trim_mean cutting 25% at each end (int(0.25 n) runs per side)
    return stats.trim_mean(x, 0.25, axis=axis)


def interquartile_mean(values: np.ndarray) -> Aggregate:
    low, high = _interval(values, _iqm)
    return Aggregate(float(_iqm(values)), low=low, high=high)


STATISTICS: dict[str, Callable[[np.ndarray], Aggregate]] = {
    "max": maximum,
    "mean": mean,
    "iqm": interquartile_mean,
}
