"""Every statistic of a report, one bootstrap (Agarwal et al. 2021, "Deep Reinforcement Learning
at the Edge of the Statistical Precipice": the methods of the rliable library, computed here with
numpy).

Over the runs x tasks scores of a report column (`--stat iqm-runs` and the others, the
probability of improvement, the performance profiles). A column's scores are, per task, the
scores of its runs (seeds): after the last CMDP step, each run's mean evaluation return on the
task. MiniGrid returns are already normalised (1 is the best possible, 0 a failure), so they
are used as they are. Runs of different tasks need not be related (the None column's are
separate single-task jobs) and tasks may have different numbers of runs: the stratified
bootstrap resamples runs with replacement within each task, never across tasks, which is what
makes it right for both.

    iqm-runs        interquartile mean of all runs x tasks scores (trims 25% at each end)
    mean-runs       mean of all scores
    median-runs     median over tasks of each task's mean score
    optimality-gap  gamma - mean(min(score, gamma)), gamma = 1: how far below perfect (lower is better)

Over the seeds of one report cell (`--stat max`, `mean`, `iqm`): `max` is the thesis's
convention ("maximum ± standard deviation" over the three seeds; the sample standard deviation,
ddof=1); `mean` and `iqm` come with the same bootstrap's interval, the seeds as one stratum.

Intervals are 95% percentile intervals of `REPS` stratified-bootstrap resamples from a fixed
generator, so a report is reproducible. `probability_of_improvement` is the Mann-Whitney
estimate P(X > Y) + P(X = Y) / 2 per task, averaged over tasks, with an interval from resampling
both columns' runs within each task.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np

from tscl.reports.statistic_names import RUNS, SEEDS, STATISTIC_RECORDS

REPS = 2000
CONFIDENCE = 0.95
GAMMA = 1.0  # the optimality gap's target score

# scores: per task, an array of shape (reps, runs of that task); -> (reps,) values
Statistic = Callable[[Sequence[np.ndarray]], np.ndarray]


def _flat(scores: Sequence[np.ndarray]) -> np.ndarray:
    return np.concatenate(scores, axis=-1)


def iqm(scores: Sequence[np.ndarray]) -> np.ndarray:
    """The mean of the middle half: int(n / 4) runs cut from each end, as scipy's and
    rliable's trim_mean(x, 0.25) cut them (the same partition and mean, so the same bits)."""
    flat = _flat(scores)
    runs = flat.shape[-1]
    if runs == 0:
        return np.full(flat.shape[:-1], np.nan)
    cut = int(0.25 * runs)
    middle = np.partition(flat, (cut, runs - cut - 1), axis=-1)[..., cut : runs - cut]
    return middle.mean(axis=-1)


def mean(scores: Sequence[np.ndarray]) -> np.ndarray:
    return _flat(scores).mean(axis=-1)


def median(scores: Sequence[np.ndarray]) -> np.ndarray:
    return np.median(np.stack([s.mean(axis=-1) for s in scores], axis=-1), axis=-1)


def optimality_gap(scores: Sequence[np.ndarray]) -> np.ndarray:
    return GAMMA - np.minimum(_flat(scores), GAMMA).mean(axis=-1)


def fraction_above(threshold: float) -> Statistic:
    """The performance profile at `threshold`: the fraction of runs x tasks scoring above it."""
    return lambda scores: (_flat(scores) > threshold).mean(axis=-1)


@dataclass(frozen=True)
class Estimate:
    value: float
    low: float
    high: float


def probability_interval(found: Estimate) -> str:
    """`found`'s interval as "[low, high]" to 2 decimals, with more (up to 4) for an endpoint
    that 2 would round onto 0.5 without being 0.5: whether the interval holds 0.5 (the
    verdict) reads off the text (0.497 shows as 0.497, not 0.50)."""

    def shown(end: float) -> str:
        for digits in (2, 3, 4):
            text = f"{end:.{digits}f}"
            if float(text) != 0.5 or end == 0.5:
                break
        return text

    return f"[{shown(found.low)}, {shown(found.high)}]"


def _resample(runs: np.ndarray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """(reps, n) resamples of one task's n runs, with replacement."""
    return runs[rng.integers(len(runs), size=(reps, len(runs)))]


def _interval(values: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The `CONFIDENCE` percentile interval over the resamples (axis 0 of `values`)."""
    tail = (1 - CONFIDENCE) / 2 * 100
    low, high = np.percentile(values, [tail, 100 - tail], axis=0)
    return low, high


def _estimate(value: float, resampled: np.ndarray) -> Estimate:
    low, high = _interval(resampled)
    return Estimate(value, float(low), float(high))


def _as_runs(scores: Mapping[str, Sequence[float]]) -> list[np.ndarray]:
    runs = [np.asarray(v, dtype=float) for v in scores.values()]
    if not runs or any(len(r) == 0 for r in runs):
        raise ValueError("every task needs at least one run")
    return runs


def estimate(
    scores: Mapping[str, Sequence[float]],
    statistic: Statistic,
    reps: int = REPS,
    seed: int = 0,
) -> Estimate:
    """`statistic` of the runs x tasks `scores` ({task: runs' scores}) with its 95%
    stratified-bootstrap interval."""
    runs = _as_runs(scores)
    value = float(statistic([r[None] for r in runs])[0])
    rng = np.random.default_rng(seed)
    resampled = [_resample(r, reps, rng) for r in runs]
    return _estimate(value, statistic(resampled))


def _improvement(x: Sequence[np.ndarray], y: Sequence[np.ndarray]) -> np.ndarray:
    """(reps,) average over tasks of P(X > Y) + P(X = Y) / 2 from each task's (reps, n) runs."""
    per_task = []
    for a, b in zip(x, y, strict=True):
        greater = (a[:, :, None] > b[:, None, :]).mean(axis=(1, 2))
        ties = (a[:, :, None] == b[:, None, :]).mean(axis=(1, 2))
        per_task.append(greater + 0.5 * ties)
    return np.mean(per_task, axis=0)


def probability_of_improvement(
    x: Mapping[str, Sequence[float]],
    y: Mapping[str, Sequence[float]],
    reps: int = REPS,
    seed: int = 0,
) -> Estimate:
    """P(X > Y): the probability that a run of X beats a run of Y on a task drawn uniformly,
    over the tasks both have, with its 95% stratified-bootstrap interval (the runs of X and of
    Y resampled within each task, independently)."""
    tasks = [t for t in x if t in y]
    if not tasks:
        raise ValueError("the two columns share no task")
    xs, ys = _as_runs({t: x[t] for t in tasks}), _as_runs({t: y[t] for t in tasks})
    value = float(_improvement([a[None] for a in xs], [b[None] for b in ys])[0])
    rng = np.random.default_rng(seed)
    resampled_x = [_resample(a, reps, rng) for a in xs]
    resampled_y = [_resample(b, reps, rng) for b in ys]
    return _estimate(value, _improvement(resampled_x, resampled_y))


def resamples_both(x: Mapping[str, Sequence[float]], y: Mapping[str, Sequence[float]]) -> bool:
    """Whether the interval of P(X > Y) has something to resample on both sides: 2 or more runs
    of X and of Y on every task both have. With one run of either on a task, that column's
    variability is missing from the interval, which then claims more than its runs show; tscl
    gives no interval then (a verdict needs 2 or more seeds of each)."""
    return all(len(x[t]) >= 2 and len(y[t]) >= 2 for t in x if t in y)


def performance_profile(
    scores: Mapping[str, Sequence[float]],
    thresholds: np.ndarray,
    reps: int = REPS,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(fraction above each threshold, its 95% interval's low, high): the score distribution
    of the runs x tasks, one bootstrap resample shared by every threshold."""
    runs = _as_runs(scores)
    flat = _flat([r[None] for r in runs])[0]
    value = (flat[None, :] > thresholds[:, None]).mean(axis=1)
    rng = np.random.default_rng(seed)
    resampled = _flat([_resample(r, reps, rng) for r in runs])  # (reps, runs x tasks)
    above = (resampled[:, None, :] > thresholds[None, :, None]).mean(axis=2)  # (reps, T)
    low, high = _interval(above)
    return value, low, high


# ---------------------------------------------------------------- over the seeds of one cell


@dataclass(frozen=True)
class Aggregate:
    value: float
    spread: float | None = None  # the standard deviation (stat "max")
    low: float | None = None  # the confidence interval (stats "mean", "iqm")
    high: float | None = None


def _over_seeds(values: np.ndarray, statistic: Statistic) -> Aggregate:
    """`statistic` of one cell's per-seed values with the bootstrap's interval, the seeds as
    one stratum (one seed, or identical seeds: a point interval)."""
    values = np.asarray(values, dtype=float)
    if len(values) < 2 or np.all(values == values[0]):
        point = float(values[0]) if len(values) else None
        return Aggregate(point if point is not None else float("nan"), low=point, high=point)
    found = estimate({"seeds": values}, statistic)
    return Aggregate(found.value, low=found.low, high=found.high)


def maximum(values: np.ndarray) -> Aggregate:
    """The best seed, with the seeds' sample standard deviation (None for one seed: it has no
    spread, which "± 0.00" would misstate)."""
    spread = float(np.std(values, ddof=1)) if len(values) > 1 else None
    return Aggregate(float(np.max(values)), spread=spread)


def seed_mean(values: np.ndarray) -> Aggregate:
    return _over_seeds(values, mean)


def seed_iqm(values: np.ndarray) -> Aggregate:
    return _over_seeds(values, iqm)


# The functions of the statistics' records (tscl/reports/statistic_names.py), by name.
STATISTICS: dict[str, Callable[[np.ndarray], Aggregate]] = {
    r.name: globals()[r.function] for r in STATISTIC_RECORDS if r.over == SEEDS
}
RUN_STATISTICS: dict[str, Statistic] = {
    r.name: globals()[r.function] for r in STATISTIC_RECORDS if r.over == RUNS
}
