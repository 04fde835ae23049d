"""Copy the finished jobs of a store into a compact, row-only store (no checkpoints, logs or
locks), e.g. the published results under results/published/ that the repository ships.

    .venv/bin/python scripts/maintenance/publish_rows.py results/thesis results/published

A store given as both source and target is rewritten in place (compacted again, e.g.
results/published/previous after a change of the writer).

Only jobs whose status is "done" are copied (a job's compacted tables and its spec.json), each
table rewritten in today's schema (tscl/job/rows.py; columns renamed or added since are
migrated) at zstd level 19 and without column statistics: the same rows in fewer bytes (the
repository's store must stay under 50 MB). Copying again replaces them. The target is a store
like any other: `tscl report`, `tscl query` and `tscl plan --results TARGET` read it.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from tscl.foundation.atomic import atomic_write_table
from tscl.job.rows import STORE_TABLES
from tscl.job.store import JobStore, job_dirs, read_rows

PUBLISHED_LEVEL = 19  # written once, read often: zstd's slow, small end


def publish(source: Path, target: Path) -> list[str]:
    copied = []
    for folder in job_dirs(source):
        row = JobStore(source, folder.name).job_row()
        if not row or row["status"] != "done":
            continue
        destination = target / "jobs" / folder.name
        destination.mkdir(parents=True, exist_ok=True)
        if destination.resolve() != folder.resolve():
            shutil.copy2(folder / "spec.json", destination / "spec.json")
        for table in STORE_TABLES:
            name = "job.parquet" if table == "jobs" else f"{table}.parquet"
            if (folder / name).exists():
                rows = read_rows(folder / name, table)
                atomic_write_table(
                    destination / name, rows, compression_level=PUBLISHED_LEVEL, statistics=False
                )
        copied.append(folder.name)
    return copied


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("source", type=Path)
    parser.add_argument("target", type=Path)
    args = parser.parse_args()
    copied = publish(args.source, args.target)
    print(f"{len(copied)} finished jobs copied to {args.target}: {', '.join(copied)}")


if __name__ == "__main__":
    main()
