"""Transcribe the thesis's published grid-world table numbers into tscl/reports/thesis_numbers.json.

Run once from the repository, given the thesis's LaTeX source (the source is not part of the
repository; the transcribed numbers are):

    .venv/bin/python scripts/maintenance/transcribe_thesis.py path/to/thesis.tex

It reads each labelled tabular, strips the markup (bold, math, %), maps the thesis's row, block
and column names onto the report's cells, and writes value and standard deviation per cell.
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

TABLES = {
    "gridworld-best": "tab:gridworldBestResults",
    "gridworld-transfer": "tab:gridworldTransferMethod",
    "gridworld-transfer-baselines": "tab:gridworldTransferBaseline",
    "gridworld-teacher-reward": "tab:gridworldTeacherReward",
    "gridworld-alpha": "tab:gridworldAlpha",
    "teacher-mlp-vs-lstm": "tab:teacherLSTMvsMLP",
    "generality": "tab:generality",
    "football": "tab:GfootballResults",
}
# Reference tables: published numbers only (the previous work and the Google baseline).
REFERENCE = {
    "prevwork-results": "tab:prevwork_results",
    "scenarios-vs-baseline": "tab:ScenariosVsBaselineScor",
}
BLOCKS = {"Total Eval. Reward": "Source", "Target Reward": "Target"}
ROWS = {"Total mean return": "total", "% environments solved": "solved"}


def _clean(cell: str) -> str:
    cell = re.sub(r"\\(textbf|mathbf|textit)\{([^{}]*)\}", r"\2", cell)
    cell = re.sub(r"\\raggedright\{([^{}]*)\}", r"\1", cell)
    return cell.replace("$", "").replace("\\%", "%").replace("\\hline", "").strip()


def _number(text: str) -> tuple[float | None, float | None]:
    text = text.replace("\\pm", "±")
    if text in ("-", ""):
        return None, None
    percent = text.endswith("%")
    scale = 0.01 if percent else 1.0
    parts = [p.strip().rstrip("%") for p in text.split("±")]
    value = float(parts[0]) * scale
    spread = float(parts[1]) * scale if len(parts) > 1 else None
    return value, spread


def _closing_brace(text: str, opening: int) -> int:
    """The index of the brace closing the one at `opening` (column specs nest: p{3cm})."""
    depth = 0
    for i in range(opening, len(text)):
        depth += {"{": 1, "}": -1}.get(text[i], 0)
        if depth == 0:
            return i
    raise ValueError("unbalanced braces")


def _tabular_rows(tex: str, label: str) -> list[str]:
    """The rows (with at least one &) of the tabular that precedes \\label{label}."""
    end = tex.index(f"\\label{{{label}}}")
    start = tex.rindex("\\begin{tabular}", 0, end)
    body = tex[start : tex.index("\\end{tabular}", start)]
    body = body[_closing_brace(body, body.index("{", len("\\begin{tabular}"))) + 1 :]
    return [line for line in (r.strip() for r in body.split("\\\\")) if line and "&" in line]


def transcribe(tex: str, name: str, label: str) -> list[list]:
    lines = _tabular_rows(tex, label)
    header = [_clean(c) for c in lines[0].split("&")]
    columns_at = [
        i
        for i, h in enumerate(header)
        if h and h not in ("Environment / Metric", "Model", "Environment trained on")
    ]
    cells, block = [], ""
    for line in lines[1:]:
        raw = [c.strip() for c in line.split("&")]
        if match := re.search(r"\\textbf\{([^{}]*)\}\\end\{sideways\}", raw[0]):
            block = BLOCKS.get(match.group(1), match.group(1))
        raw = [_clean(re.sub(r"\\multirow.*", "", c)) for c in raw]
        label_index = 1 if len(raw) == len(header) and columns_at[0] == 2 else 0
        row = raw[label_index] if label_index < len(raw) else raw[0]
        row_key = ROWS.get(row, row)
        row_block = block
        if name == "teacher-mlp-vs-lstm":
            row_block, row_key = row, "total"
        if name == "generality":
            row_key = row if row.startswith("Curriculum") else f"trained on {row}"
        if name == "football":  # the suite's task names: "11 vs 11 lazy", "Run Pass and ..."
            row_key = row_key.replace("vs.", "vs").replace(",", "")
        for n, i in enumerate(columns_at):
            value, spread = _number(raw[i])
            column = header[i]
            if name == "football" and n >= 4:  # the PPO teacher's columns (LP appears twice)
                column = f"CMDP {column}"
            cells.append([row_block, row_key, column, value, spread])
    return cells


def reference(tex: str, label: str) -> dict:
    lines = _tabular_rows(tex, label)
    header = [_clean(c) for c in lines[0].split("&")]
    rows = []
    for line in lines[1:]:
        raw = [_clean(re.sub(r"\\textit\{([^{}]*)\}", r"\1", c)) for c in line.split("&")]
        rows.append([raw[0], *(_number(c)[0] for c in raw[1:])])
    return {"label": label, "columns": header, "rows": rows}


def main() -> None:
    if len(sys.argv) != 2:
        sys.exit("usage: scripts/maintenance/transcribe_thesis.py path/to/thesis.tex")
    tex = Path(sys.argv[1]).read_text()
    data = {
        name: {"label": label, "cells": transcribe(tex, name, label)}
        for name, label in TABLES.items()
    }
    data["reference"] = {name: reference(tex, label) for name, label in REFERENCE.items()}
    out = Path(__file__).resolve().parents[2] / "tscl" / "reports" / "thesis_numbers.json"
    out.write_text(json.dumps(data, indent=1) + "\n")
    print(
        f"wrote {out}: "
        + ", ".join(f"{n} {len(d.get('cells', d))} entries" for n, d in data.items())
    )


if __name__ == "__main__":
    main()
