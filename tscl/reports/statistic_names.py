"""The report statistics (`tscl report --stat`), one record each: its name, what it runs over,
its function in tscl/reports/statistics.py (named here, imported there, so that the CLI lists
them without numpy and the bootstrap), the row label of a runs x tasks table, and whether lower
is better."""

from __future__ import annotations

from dataclasses import dataclass

SEEDS, RUNS = "seeds", "runs"


@dataclass(frozen=True)
class StatisticRecord:
    name: str  # --stat NAME
    over: str  # SEEDS: a cell's seeds; RUNS: a column's runs x tasks (stratified bootstrap)
    function: str  # its function's name in tscl/reports/statistics.py
    label: str = ""  # RUNS: what a table's total row is called under it
    lower_is_better: bool = False
    spread: bool = False  # shown as value ± standard deviation (the thesis's), not an interval


STATISTIC_RECORDS = (
    StatisticRecord("max", SEEDS, "maximum", spread=True),
    StatisticRecord("mean", SEEDS, "seed_mean"),
    StatisticRecord("iqm", SEEDS, "seed_iqm"),
    StatisticRecord("iqm-runs", RUNS, "iqm", "IQM over runs x tasks"),
    StatisticRecord("mean-runs", RUNS, "mean", "Mean over runs x tasks"),
    StatisticRecord("median-runs", RUNS, "median", "Median over tasks"),
    StatisticRecord("optimality-gap", RUNS, "optimality_gap", "Optimality gap (lower is better)",
                    lower_is_better=True),
)  # fmt: skip
RECORDS = {record.name: record for record in STATISTIC_RECORDS}
# over the seeds of a report cell, and over a column's runs x tasks scores
PER_SEED = tuple(r.name for r in STATISTIC_RECORDS if r.over == SEEDS)
PER_RUN = tuple(r.name for r in STATISTIC_RECORDS if r.over == RUNS)
