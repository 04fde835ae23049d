"""The thesis's published numbers for each table (transcribed from its LaTeX source by
scripts/maintenance/transcribe_thesis.py into thesis_numbers.json, shipped with the package)."""

from __future__ import annotations

import functools
import json
from dataclasses import dataclass
from pathlib import Path

Key = tuple[str, str, str]  # (block, row, column), as in tscl/reports/build.py


@functools.cache
def thesis_cells(table: str) -> dict[Key, tuple[float | None, float | None]]:
    """{(block, row, column): (value, std)}; empty for a table the thesis does not have."""
    data = json.loads((Path(__file__).parent / "thesis_numbers.json").read_text())
    if table not in data:
        return {}
    return {(b, r, c): (v, s) for b, r, c, v, s in data[table]["cells"]}


# The thesis's best-results table (tab:gridworldBestResults) takes each teacher's best
# configuration. Its configurations' own numbers are in the transfer tables, on the five hard
# tasks: (the table, the column there, or None for any of its columns).
BEST_RESULTS_SOURCES = {
    "Uniform": ("gridworld-transfer-baselines", "Uniform"),
    "LP": ("gridworld-transfer-baselines", "LP"),
    "Thompson": ("gridworld-transfer-baselines", "Thompson"),
    "Window": ("gridworld-transfer-baselines", "Window"),
    "CMDP": ("gridworld-transfer", None),  # the observation whose run the column is
}
# Two numbers the thesis rounds to two decimals are the same run's within this (its LP column:
# Empty-16x16 0.93 in the best results, 0.92 in the transfer table; its Window total 2.27
# against 2.28).
SAME_RUN_WITHIN = 0.015


@dataclass(frozen=True)
class ThesisColumnSource:
    """Which of the thesis's configurations a best-results column is (the one whose total its
    total is), and its cells that are not that configuration's: {row: the configuration whose
    number it is, or "" where none of the table's is}."""

    configuration: str  # "Policy" for a baseline's transfer block, "Policy, PTR" for CMDP
    other_runs: dict[str, str]


@functools.cache
def best_results_sources() -> dict[str, ThesisColumnSource]:
    """For each column of tab:gridworldBestResults with a configuration, where its numbers come
    from, derived from the transcribed tables (not by hand): its CMDP column's total is the PTR
    run's, but its Empty-16x16, DoorKey-16x16 and MultiRoom-N2-S4 are the EMA run's."""
    best = thesis_cells("gridworld-best")
    found = {}
    for column, (table, source_column) in BEST_RESULTS_SOURCES.items():
        cells = thesis_cells(table)
        total = best[("", "total", column)][0]
        configurations = [
            (block, other) for (block, row, other), (value, _) in cells.items()
            if row == "total" and value is not None and source_column in (None, other)
        ]  # fmt: skip
        block, own = min(configurations, key=lambda c: abs(cells[(c[0], "total", c[1])][0] - total))
        other_runs = {}
        for (_, row, best_column), (value, _) in best.items():
            mine = cells.get((block, row, own), (None, None))[0]
            if best_column != column or row == "total" or value is None or mine is None:
                continue
            if abs(value - mine) <= SAME_RUN_WITHIN:
                continue
            matching = [
                (abs(v - value), b, c) for (b, r, c), (v, _) in cells.items()
                if r == row and v is not None and abs(v - value) <= SAME_RUN_WITHIN
                and source_column in (None, c)
            ]  # fmt: skip
            other_runs[row] = _configuration(*min(matching)[1:], source_column) if matching else ""
        found[column] = ThesisColumnSource(_configuration(block, own, source_column), other_runs)
    return found


def _configuration(block: str, column: str, source_column: str | None) -> str:
    return block if source_column else f"{block}, {column}"
