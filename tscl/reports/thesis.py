"""The thesis's published numbers for each table (transcribed from its LaTeX source by
scripts/maintenance/transcribe_thesis.py into thesis_numbers.json, shipped with the package)."""

from __future__ import annotations

import functools
import json
from pathlib import Path

Key = tuple[str, str, str]  # (block, row, column), as in tscl/reports/build.py


@functools.cache
def thesis_cells(table: str) -> dict[Key, tuple[float | None, float | None]]:
    """{(block, row, column): (value, std)}; empty for a table the thesis does not have."""
    data = json.loads((Path(__file__).parent / "thesis_numbers.json").read_text())
    if table not in data:
        return {}
    return {(b, r, c): (v, s) for b, r, c, v, s in data[table]["cells"]}
