"""Time the reports on a SYNTHETIC thesis-scale store (random numbers, written through the real
store API into a temporary folder; never mixed with real results).

    .venv/bin/python scripts/benchmarks/report_bench.py [--steps 240]

Every thesis-scale job of experiments.toml gets `--steps` evaluated CMDP steps x 18 tasks of
random returns (255 jobs x 240 steps x 18 tasks = about 1.1 million evaluation rows), then each
table is built and its wall time printed.
"""

from __future__ import annotations

import argparse
import tempfile
import time

import numpy as np
import pyarrow as pa

from tscl.experiments.parser import load_jobs
from tscl.foundation.atomic import atomic_write_table
from tscl.job.rows import SCHEMAS, JobRowBuilder
from tscl.job.store import JobStore, connect
from tscl.reports import TABLES, build_table
from tscl.reports.tables import TASKS


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=240)
    args = parser.parse_args()
    jobs = load_jobs("experiments.toml", "thesis")
    rng = np.random.default_rng(0)
    with tempfile.TemporaryDirectory() as root:
        start = time.perf_counter()
        for job in jobs:
            store = JobStore(root, job.job_id)
            steps = np.repeat(
                np.arange(job.spec.teacher_steps - args.steps, job.spec.teacher_steps), len(TASKS)
            )
            values = rng.random(len(steps)) * 0.5
            table = pa.table(
                {
                    "job_id": [job.job_id] * len(steps), "step": steps, "total_student_steps": steps * 10240,
                    "task": list(TASKS) * args.steps, "mean_return": values, "std_return": values / 2,
                    "episodes": np.full(len(steps), 100), "solved": values > 0.25,
                },
                schema=SCHEMAS["evals"],
            )  # fmt: skip
            atomic_write_table(store.dir / "evals.parquet", table)
            store.write_job_row(
                JobRowBuilder(job.spec, job.experiments, None).make("done", job.spec.teacher_steps)
            )
        rows = connect(root).execute("SELECT count(*) FROM evals").fetchone()[0]
        print(
            f"synthetic store: {len(jobs)} jobs, {rows:,} evaluation rows, written in {time.perf_counter() - start:.1f} s"
        )
        for name, spec in TABLES.items():
            start = time.perf_counter()
            build_table(spec, jobs, root, "thesis")
            print(f"  {name:30} {time.perf_counter() - start:6.2f} s")


if __name__ == "__main__":
    main()
