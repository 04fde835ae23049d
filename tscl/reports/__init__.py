"""Reports: the thesis's tables regenerated from the store (docs/reports.md).

The names below are loaded on first use, so that a light module of the package (the statistic
names the CLI lists, tscl/reports/statistic_names.py) imports without the report machinery.
"""

from __future__ import annotations

from typing import Any

__all__ = ["TABLES", "TableResult", "build_table"]


def __getattr__(name: str) -> Any:
    if name in ("TableResult", "build_table"):
        from tscl.reports import build

        return getattr(build, name)
    if name == "TABLES":
        from tscl.reports.tables import TABLES

        return TABLES
    raise AttributeError(f"module 'tscl.reports' has no attribute {name!r}")
