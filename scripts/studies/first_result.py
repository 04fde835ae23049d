"""Uniform teacher vs PPO teacher (PTR observation, source reward, policy transfer), 3 seeds.

Runs the `first-result` experiment of experiments.toml through the engine (resumable: run it
again to continue) and prints, per teacher and seed, the total mean return and the fraction of
tasks solved after the last CMDP step, then the mean and max over seeds.

    .venv/bin/python scripts/studies/first_result.py [--scale mini] [--results results] [--jobs 2]
"""

from __future__ import annotations

import argparse
import sys

from tscl.executors.batch import plan_run, run_planned
from tscl.experiments.parser import load_jobs
from tscl.foundation.cpus import usable_cpus
from tscl.job.store import connect
from tscl.planning.selection import select

QUERY = """
WITH last AS (
    SELECT j.teacher, j.seed, e.job_id, e.task, e.mean_return
    FROM evals e JOIN jobs j USING (job_id)
    WHERE e.step = j.teacher_steps - 1 AND j.job_id IN ({ids})
)
SELECT teacher, seed, round(sum(mean_return), 3) AS total_mean_return,
       round(avg(CASE WHEN mean_return > 0 THEN 1 ELSE 0 END), 3) AS fraction_solved
FROM last GROUP BY teacher, seed ORDER BY teacher, seed
"""
# over the seeds of each teacher (`per_seed` is the query above, as a relation)
SUMMARY = """
SELECT teacher, round(avg(total_mean_return), 3) AS mean_total,
       max(total_mean_return) AS max_total, round(stddev(total_mean_return), 3) AS std_total,
       round(avg(fraction_solved), 3) AS mean_solved
FROM per_seed GROUP BY teacher ORDER BY teacher
"""


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--scale", default="mini")
    parser.add_argument("--results", default="results")
    parser.add_argument("--jobs", type=int, default=usable_cpus())
    args = parser.parse_args()
    jobs = select(load_jobs("experiments.toml", args.scale), ["experiment=first-result"])
    outcomes = run_planned(plan_run(jobs, args.results), args.results, args.jobs)
    if any(status != "done" for status in outcomes.values()):
        sys.exit(f"some jobs failed: {outcomes}")
    ids = ", ".join(f"'{j.job_id}'" for j in jobs)
    connection = connect(args.results)
    per_seed = connection.sql(QUERY.format(ids=ids))
    print(f"scale {args.scale}: total mean return and fraction solved after the last CMDP step")
    per_seed.show()
    connection.sql(SUMMARY).show()


if __name__ == "__main__":
    main()
