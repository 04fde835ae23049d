"""How many seeds it takes to tell two columns of a table apart (`tscl report --power`).

The test: a two-sided two-sample t-test on the per-seed total mean returns of two columns
(equal seeds per column, equal variances), at significance `ALPHA` = 0.05. Its power with n
seeds per column is P(|T| > t_crit) for T noncentral-t with 2n - 2 degrees of freedom and
noncentrality d * sqrt(n / 2), where d = difference / sigma (Cohen's d); `seeds_needed` is the
smallest n reaching the target power (80% by default). The textbook values are d = 0.8 -> 26,
d = 0.5 -> 64, d = 0.2 -> 394 seeds per column (Cohen 1988, table 2.4.1).

The difference is the thesis's between the two columns' totals (the effect size it reports);
sigma is the per-seed standard deviation of the total, pooled over the two columns, from the
store where each column has two or more seeds there, else from the thesis's own "± std".
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from itertools import pairwise
from pathlib import Path

import numpy as np

from tscl.experiments.spec import PlannedJob
from tscl.foundation.errors import UsageError
from tscl.reports.build import build_table, per_job_returns, row_value
from tscl.reports.tables import TableSpec
from tscl.reports.thesis import thesis_cells

ALPHA = 0.05
POWER = 0.8
MAX_SEEDS = 10_000
INSTALL_HINT = "pip install 'tscl[stats]' (make install includes it)"


def available() -> bool:
    """Whether scipy, which the noncentral t needs, is installed (the `stats` extra: the
    MiniGrid demo's install leaves out its 140 MB)."""
    import importlib.util

    return importlib.util.find_spec("scipy") is not None


def _scipy_stats():
    try:
        from scipy import stats
    except ImportError:
        raise UsageError(f"the power analysis needs scipy: {INSTALL_HINT}") from None
    return stats


def power(effect: float, sigma: float, seeds: int, alpha: float = ALPHA) -> float:
    """The power of the two-sided two-sample t-test with `seeds` per column."""
    if seeds < 2:
        return 0.0
    if sigma == 0:
        return 1.0 if effect != 0 else 0.0
    df = 2 * seeds - 2
    noncentrality = abs(effect) / sigma * math.sqrt(seeds / 2)
    stats = _scipy_stats()
    critical = stats.t.ppf(1 - alpha / 2, df)
    # the lower tail P(T < -t_crit) as the upper tail of -T (noncentrality negated): scipy's
    # nct.cdf returns NaN this far into the left tail (scipy 1.17, e.g. 200 seeds at d = 0.93)
    return float(
        stats.nct.sf(critical, df, noncentrality) + stats.nct.sf(critical, df, -noncentrality)
    )


def seeds_needed(
    effect: float, sigma: float, target: float = POWER, alpha: float = ALPHA
) -> int | None:
    """The fewest seeds per column for the test to reach `target` power; None past MAX_SEEDS
    (no difference, or one far below the noise)."""
    if effect == 0:
        return None
    low, high = 2, 2
    while power(effect, sigma, high, alpha) < target:  # bracket, then bisect: power grows with n
        if high >= MAX_SEEDS:
            return None
        low, high = high, min(2 * high, MAX_SEEDS)
    while low < high:
        middle = (low + high) // 2
        if power(effect, sigma, middle, alpha) >= target:
            high = middle
        else:
            low = middle + 1
    return high


def seeds_text(needed: int | None) -> str:
    """`seeds_needed`'s answer as a reader sees it: the count, or past MAX_SEEDS, that."""
    return f"more than {MAX_SEEDS:,}" if needed is None else f"{needed:,}"


@dataclass(frozen=True)
class PowerRow:
    block: str
    x: str
    y: str
    difference: float  # the total of x minus y: the thesis's, or the store's own means
    sigma: float | None
    sigma_source: str  # "store (n seeds)", "thesis" or "none"
    seeds: int | None  # needed per column (None: past MAX_SEEDS, no difference or no sigma)
    seeds_declared: int  # what the experiments file runs per column

    @property
    def no_difference(self) -> bool:
        """The two totals are equal: there is nothing for any number of seeds to detect."""
        return self.difference == 0

    @property
    def too_few(self) -> bool:
        """The declared seeds cannot tell this pair apart at 80% power: fewer than it needs,
        or a difference so far below the noise that even MAX_SEEDS would not do. Not for a
        pair without a known spread (nothing to test against) or without a difference."""
        if self.sigma is None or self.no_difference:
            return False
        return self.seeds is None or self.seeds > self.seeds_declared

    def needed_text(self) -> str:
        """The "seeds needed" cell as a reader sees it."""
        if self.sigma is None:
            return "no spread known"
        return "none (no difference)" if self.no_difference else seeds_text(self.seeds)


def _spread(values: Sequence[float]) -> float | None:
    return float(np.std(values, ddof=1)) if len(values) >= 2 else None


def power_rows(
    spec: TableSpec, jobs: Sequence[PlannedJob], results: Path | str, scale: str
) -> list[PowerRow]:
    """Per block, each column against the next one in the thesis's order of total (the
    closest pairs, the hardest to separate)."""
    thesis = thesis_cells(spec.name)
    table = build_table(spec, jobs, results, scale, "max")
    data, _ = per_job_returns(Path(results), scale, spec.source)
    rows = []
    for block, _ in spec.blocks:
        totals = [
            (column, thesis[(block, "total", column)])
            for column, _ in spec.columns
            if thesis.get((block, "total", column), (None, None))[0] is not None
        ]
        totals.sort(key=lambda item: -item[1][0])
        for (x, (vx, sx)), (y, (vy, sy)) in pairwise(totals):
            cx, cy = table.cell(block, "total", x), table.cell(block, "total", y)
            store = [_spread(_per_seed_totals(c.used, data, spec.tasks)) for c in (cx, cy)]
            if all(s is not None for s in store):
                sigma = math.sqrt((store[0] ** 2 + store[1] ** 2) / 2)  # type: ignore[operator]
                source = f"store ({min(len(cx.seeds), len(cy.seeds))}+ seeds)"
            elif sx is not None and sy is not None:
                sigma, source = math.sqrt((sx**2 + sy**2) / 2), "thesis"
            else:
                sigma, source = None, "none"
            needed = None if sigma is None else seeds_needed(vx - vy, sigma)
            declared = min(len(cx.needed), len(cy.needed))
            rows.append(PowerRow(block, x, y, vx - vy, sigma, source, needed, declared))
    return rows


def own_power_rows(
    spec: TableSpec, jobs: Sequence[PlannedJob], results: Path | str, scale: str
) -> list[PowerRow]:
    """For a table without thesis numbers (an experiment's): per block, each column against
    the next in the order of its mean per-seed total in the store, at the store's own
    difference and pooled spread (both columns need 2+ seeds for a spread)."""
    table = build_table(spec, jobs, results, scale, "max")
    data, _ = per_job_returns(Path(results), scale, spec.source)
    rows = []
    for block, _ in spec.blocks:
        totals = []
        for column, _ in spec.columns:
            cell = table.cell(block, "total", column)
            seeds = _per_seed_totals(cell.used, data, spec.tasks)
            if seeds:
                totals.append((column, float(np.mean(seeds)), _spread(seeds), cell))
        totals.sort(key=lambda item: -item[1])
        for (x, mx, sx, cx), (y, my, sy, cy) in pairwise(totals):
            if sx is not None and sy is not None:
                sigma = math.sqrt((sx**2 + sy**2) / 2)
                source = f"store ({min(len(cx.seeds), len(cy.seeds))}+ seeds)"
                needed = seeds_needed(mx - my, sigma)  # None for equal totals
            else:
                sigma, source, needed = None, "none", None
            declared = min(len(cx.needed), len(cy.needed))
            rows.append(PowerRow(block, x, y, mx - my, sigma, source, needed, declared))
    return rows


@dataclass(frozen=True)
class PowerCurve:
    """One pair of columns for `power_figure`: its label, difference and pooled spread."""

    label: str
    difference: float
    sigma: float

    def seeds(self) -> int | None:
        """The seeds per column this pair needs for 80% power (None: past MAX_SEEDS, or no
        spread to test against)."""
        return seeds_needed(self.difference, self.sigma) if self.sigma > 0 else None


def power_figure(curves: Sequence[PowerCurve], title: str, seeds_run: int = 3, most: int = 1000):
    """Power against seeds per column (2 to `most`, log scale) for each pair, with the 80%
    target and the seeds actually run (`seeds_run`) marked: how far each pair's question is
    from an answer. Each curve's label gives the seeds it needs (tscl.reports.power.seeds_needed)."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    from tscl.reports.style import REFERENCE_ZORDER, legend_beside, reference_line, series_style

    fig, ax = plt.subplots(figsize=(10.0, 4.2), layout="constrained")  # the legend at its right
    counts = np.unique(np.geomspace(2, most, 120).astype(int))
    for index, curve in enumerate(curves):
        shown = seeds_text(curve.seeds())
        ax.plot(
            counts,
            [power(curve.difference, curve.sigma, int(n)) for n in counts],
            label=f"{curve.label}: {shown} seeds for {POWER:.0%}",
            **series_style(index, len(curves)),
        )
    reference_line(ax, POWER)  # the guides lie under the curves
    ax.axvline(seeds_run, color="grey", linestyle=":", linewidth=1, zorder=REFERENCE_ZORDER)
    ax.text(
        seeds_run * 1.05, 0.02, f"{seeds_run} seeds (the thesis's)", color="grey", fontsize="small"
    )
    ax.set_xscale("log")
    ax.set_xlim(2, most)
    ax.set_ylim(0, 1)
    ax.set_xlabel("seeds per column")
    ax.set_ylabel(f"power (two-sided t-test, alpha {ALPHA})")
    ax.set_title(title, fontsize="medium")
    legend_beside(ax)  # beside the panel: over it, it covered a curve where it crossed 80%
    return fig


def _per_seed_totals(job_ids: Sequence[str], data: dict, tasks: Sequence[str]) -> list[float]:
    """The per-seed totals behind a total cell (its jobs' sums over the table's tasks)."""
    totals = (row_value("total", data[job_id], tasks) for job_id in job_ids)
    return [t for t in totals if t is not None]


def markdown(
    spec: TableSpec, scale: str, rows: Sequence[PowerRow], own: bool = False, fmt: str = "md"
) -> str:
    """The power table (md, latex or csv: tscl.reports.render.plain_table); `own`: the
    differences and spreads are the store's (own_power_rows)."""
    from tscl.reports.render import plain_table

    blocks = spec.blocks[0][0] != ""
    difference = (
        "the store's mean per-seed totals; sigma: their per-seed std (pooled), where both "
        "columns have 2+ seeds" if own
        else "the thesis's totals; sigma: the per-seed std of the total (pooled), from the "
        "store where both columns have 2+ seeds, else the thesis's ± std"
    )  # fmt: skip
    intro = (
        f"Two-sided two-sample t-test on per-seed totals, alpha {ALPHA}, power {POWER:.0%}; "
        f"difference: {difference}."
    )
    header = [*(["block"] if blocks else []), "X", "Y",
              f"{'store' if own else 'thesis'} difference", "sigma (from)",
              "seeds needed per column", "declared"]  # fmt: skip
    lines = []
    for r in rows:
        sigma = "–" if r.sigma is None else f"{r.sigma:.2f} ({r.sigma_source})"
        warn = " (too few)" if r.too_few else ""
        lines.append([*([r.block] if blocks else []), r.x, r.y, f"{r.difference:+.2f}", sigma,
                      r.needed_text(), f"{r.seeds_declared}{warn}"])  # fmt: skip
    title = f"Seeds needed to tell columns apart: {spec.title} ({spec.label}, scale {scale})"
    return plain_table(title, intro, header, lines, fmt)
