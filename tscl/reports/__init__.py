"""Reports: the thesis's tables regenerated from the store (docs/reports.md)."""

from tscl.reports.build import TableResult, build_table
from tscl.reports.tables import TABLES

__all__ = ["TABLES", "TableResult", "build_table"]
