"""`tscl report --all`: every report of the catalog into one folder, with an index.md that
shows them (tables in markdown with their summaries, figures as PNG and PDF)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from tscl.foundation.atomic import atomic_write_bytes
from tscl.foundation.errors import UsageError
from tscl.reports.catalog import FIGURE, REPORTS, Request
from tscl.reports.figures import save


def write_all(request: Request, out: Path) -> tuple[Path, list[str], bool]:
    """Writes the folder; returns the index, the figures that had no data to draw, and whether
    any report is incomplete (a missing cell or curve)."""
    request = replace(request, format="md", compare=False)
    out.mkdir(parents=True, exist_ok=True)
    parts = [f"# tscl reports (scale {request.scale}, stat {request.stat})", ""]
    empty, incomplete = [], False
    for report in REPORTS.values():
        try:
            built = report.build(request)
        except UsageError as error:  # e.g. a runs x tasks --stat on the generality table
            parts += [f"### {report.title} ({report.label})", "", f"Not built: {error}", ""]
            continue
        incomplete |= built.incomplete
        if report.kind == FIGURE:
            assert built.figure is not None
            save(built.figure, out / report.name)
            if built.empty:
                empty.append(report.name)
            parts += [
                f"### {report.title} ({report.label})", "",
                f"![{report.name}]({report.name}.png) ([PDF]({report.name}.pdf))", "",
            ]  # fmt: skip
            if built.missing:
                parts += ["Missing: " + "; ".join(built.missing), ""]
            continue
        atomic_write_bytes(out / f"{report.name}.md", built.text.encode())
        parts.append(built.text)
        if built.notes:
            parts += ["```", built.notes.rstrip(), "```"]
        parts.append("")
    index = out / "index.md"
    atomic_write_bytes(index, "\n".join(parts).encode())
    return index, empty, incomplete
