"""The thesis's reference tables, published numbers only: tab:prevwork_results (the previous
work's manual curricula on 11 vs 11 hard) and tab:ScenariosVsBaselineScor (the previous work vs
the Google Research Football baseline per scenario)."""

from __future__ import annotations

import json
from pathlib import Path

TITLES = {
    "prevwork-results": "Previous work: curricula on 11 vs 11 hard (reference numbers)",
    "scenarios-vs-baseline": "Previous work vs the Google baseline per scenario (reference numbers)",
}


def reference_table(name: str) -> dict:
    return json.loads((Path(__file__).parent / "thesis_numbers.json").read_text())["reference"][
        name
    ]


def render_reference(name: str, fmt: str) -> str:
    """The thesis's own table `name` as md, latex or csv (tscl.reports.render.plain_table)."""
    from tscl.reports.render import plain_table

    table = reference_table(name)
    label = table["label"]
    footer = f"{label} (thesis numbers)" if fmt == "latex" else ""
    return plain_table(
        f"{TITLES[name]} ({label})", "", table["columns"], table["rows"], fmt, footer
    )
