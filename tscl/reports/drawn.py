"""What a figure drew: the one result type of every figure builder (tscl/reports/figures.py,
tscl/reports/value_shaping.py, tscl/reports/experiment.py), kept apart so that they need not
import each other for it."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Drawn:
    """What a figure drew (for tests and the index): panel -> series labels, and what was missing."""

    series: dict[str, list[str]]
    missing: list[str]

    @property
    def empty(self) -> bool:
        return not any(self.series.values())
