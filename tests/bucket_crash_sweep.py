"""Kill one job in a bucket right before each of its write requests, resume it, and compare:
the object-storage crash sweep of docs/testing.md ("Crash tests"), after tests/crash_sweep.py.

    .venv/bin/python tests/bucket_crash_sweep.py GRID SCALE [--points all]

The S3 server and its credentials come from the environment (AWS_ENDPOINT_URL, ...;
tests/test_object_storage.py starts moto's server and runs this script). GRID must declare
exactly one job. The job runs straight through into a folder first (the reference), then once
into a bucket with the request hook of tscl/foundation/fault_injection.py listing every put and
delete it makes (its lease, its parts, checkpoints and rows, its tables, its deletions): that
count is the number of kill points. For each chosen point N, in a fresh bucket:

1. a forked child runs the job into the bucket with `TSCL_FAULT="at=request n=N"`, which ends
   it with `os._exit` right before its Nth write request;
2. this process records the death as the local executor does (`record_crash_at` with the dead
   child's pid, which takes its lease over at once);
3. a second forked child runs the job again;

and the bucket's rows of the five tables (timing columns aside) and its final model must equal
the folder's. Prints a JSON report.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import uuid
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # tests/helpers.py, crash_sweep.py

import torch
from crash_sweep import in_child, outcome, same

from tscl.experiments.parser import load_jobs
from tscl.foundation.fault_injection import FAULT_VARIABLE, KILLED_BEFORE_CHANGE_EXIT
from tscl.job.runner import run_job
from tscl.remote.bucket import Bucket
from tscl.remote.location import record_crash_at, run_job_at
from tscl.remote.sync import pull_rows
from tscl.rl.eval_shards import EvalPool


def new_bucket() -> str:
    import boto3

    name = f"tscl-sweep-{uuid.uuid4().hex[:12]}"
    boto3.client("s3").create_bucket(Bucket=name)
    return f"s3://{name}/results"


def bucket_outcome(url: str, job_id: str) -> tuple[dict, dict]:
    """The bucket's rows and final model, read as a reader reads them (the local cache)."""
    bucket = Bucket(url)
    cache = pull_rows(bucket)
    final = bucket.get(f"jobs/{job_id}/final_student.pt")
    if final is not None:
        (cache / "jobs" / job_id / "final_student.pt").write_bytes(final.data)
    return outcome(cache, job_id)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("grid", type=Path)
    parser.add_argument("scale")
    parser.add_argument("--points", default="all", help="all, or kill points as 1,5,9")
    args = parser.parse_args()
    torch.set_num_threads(1)
    EvalPool.start_method = "fork"  # as in crash_sweep.py
    (job,) = load_jobs(args.grid, args.scale)
    scratch = Path(tempfile.mkdtemp(prefix="tscl-bucket-sweep-"))
    try:
        assert run_job(job.spec, scratch / "straight", job.experiments) == "done"
        reference = outcome(scratch / "straight", job.job_id)
        log = scratch / "requests.log"

        def run(url: str):
            return lambda: run_job_at(url, job.spec, job.experiments)

        counted = in_child(run(new_bucket()), f"at=request log={log}")
        assert counted == 0, f"the counting run did not finish (exit code {counted})"
        requests = log.read_text().splitlines()
        points = (
            range(1, len(requests) + 1)
            if args.points == "all"
            else [int(n) for n in args.points.split(",")]
        )
        report: dict = {"job": job.job_id, "requests": requests, "points": []}
        for n in points:
            url = new_bucket()
            killed = in_child(run(url), f"at=request n={n}")
            if killed == KILLED_BEFORE_CHANGE_EXIT:
                message = f"killed before request {n}"
                record_crash_at(url, job.spec, job.experiments, message, in_child.last_pid)
            resumed = in_child(run(url), None)
            result = {"n": n, "killed": killed == KILLED_BEFORE_CHANGE_EXIT, "resumed": resumed}
            result["identical"] = resumed == 0 and same(bucket_outcome(url, job.job_id), reference)
            report["points"].append(result)
        print(json.dumps(report))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
        os.environ.pop(FAULT_VARIABLE, None)


if __name__ == "__main__":
    main()
