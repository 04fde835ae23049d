"""Copy the finished jobs of a store into a compact, row-only store (no checkpoints, logs or
locks), e.g. the published results under results/published/ that the repository ships.

    .venv/bin/python scripts/publish_rows.py results/thesis results/published

Only jobs whose status is "done" are copied (a job's compacted tables and its spec.json);
copying again replaces them. The target is a store like any other: `tscl report`, `tscl query`
and `tscl plan --results TARGET` read it.
"""

from __future__ import annotations

import argparse
import shutil
from pathlib import Path

from tscl.store import ROW_TABLES, JobStore, job_dirs

FILES = ("job.parquet", "spec.json", *(f"{table}.parquet" for table in ROW_TABLES))


def publish(source: Path, target: Path) -> list[str]:
    copied = []
    for folder in job_dirs(source):
        row = JobStore(source, folder.name).job_row()
        if not row or row["status"] != "done":
            continue
        destination = target / "jobs" / folder.name
        destination.mkdir(parents=True, exist_ok=True)
        for name in FILES:
            if (folder / name).exists():
                shutil.copy2(folder / name, destination / name)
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
