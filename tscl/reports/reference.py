"""The thesis's reference tables, published numbers only: tab:prevwork_results (the previous
work's manual curricula on 11 vs 11 hard) and tab:ScenariosVsBaselineScor (the previous work vs
the Google Research Football baseline per scenario)."""

from __future__ import annotations

import csv
import io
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
    table = reference_table(name)
    columns, rows = table["columns"], table["rows"]
    if fmt == "csv":
        buffer = io.StringIO()
        writer = csv.writer(buffer)
        writer.writerow(columns)
        writer.writerows(rows)
        return buffer.getvalue()
    if fmt == "latex":
        lines = [
            r"\begin{tabular}{l" + "c" * (len(columns) - 1) + "}",
            r"\hline",
            " & ".join(rf"\textbf{{{c}}}" for c in columns) + r" \\",
            r"\hline",
        ]
        lines += [" & ".join(str(v) for v in row) + r" \\" for row in rows]
        return "\n".join([*lines, r"\end{tabular}", f"% {table['label']} (thesis numbers)"]) + "\n"
    lines = [
        f"### {TITLES[name]} ({table['label']})",
        "",
        "| " + " | ".join(columns) + " |",
        "|" + "|".join(["---"] * len(columns)) + "|",
    ]
    lines += ["| " + " | ".join(str(v) for v in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"
