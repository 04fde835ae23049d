"""`tscl report --all`: every table and figure into one folder, with an index.md that shows them."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from tscl.atomic import atomic_write_bytes
from tscl.plan import job_status
from tscl.reports.build import build_table
from tscl.reports.efficiency import markdown as efficiency_markdown
from tscl.reports.efficiency import sample_efficiency
from tscl.reports.figures import FIGURES, make_figure, save
from tscl.reports.reference import TITLES as REFERENCE_TITLES
from tscl.reports.reference import render_reference
from tscl.reports.render import markdown, summary
from tscl.reports.tables import TABLES
from tscl.spec import PlannedJob


def write_all(
    jobs: Sequence[PlannedJob],
    results: Path | str,
    scale: str,
    stat: str,
    out: Path,
    experiments_file: str,
) -> tuple[Path, list[str]]:
    """Writes the folder; returns the index and the figures that had no data to draw."""
    out.mkdir(parents=True, exist_ok=True)
    statuses = {j.job_id: job_status(results, j).status for j in jobs}
    parts = [f"# tscl reports (scale {scale}, stat {stat})", ""]
    for name, spec in TABLES.items():
        result = build_table(spec, jobs, results, scale, stat)
        table = markdown(result)
        atomic_write_bytes(out / f"{name}.md", table.encode())
        parts += [
            table,
            "```",
            summary(result, statuses, experiments_file, jobs).rstrip(),
            "```",
            "",
        ]
    rows, missing = sample_efficiency(jobs, results, scale)
    efficiency = efficiency_markdown(rows, missing, scale, 0.5)
    atomic_write_bytes(out / "sample-efficiency-metrics.md", efficiency.encode())
    parts += [efficiency, ""]
    for name in REFERENCE_TITLES:
        reference = render_reference(name, "md")
        atomic_write_bytes(out / f"{name}.md", reference.encode())
        parts += [reference, ""]
    empty = []
    for name, (label, title) in FIGURES.items():
        fig, drawn = make_figure(name, jobs, results, scale)
        if drawn.empty:
            empty.append(name)
        save(fig, out / name)
        parts += [f"### {title} ({label})", "", f"![{name}]({name}.png) ([PDF]({name}.pdf))", ""]
        if drawn.missing:
            parts += ["Missing: " + "; ".join(drawn.missing), ""]
    index = out / "index.md"
    atomic_write_bytes(index, "\n".join(parts).encode())
    return index, empty
