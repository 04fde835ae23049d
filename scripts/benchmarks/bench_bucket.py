"""What results on object storage cost a job: the same job run into a folder and into a bucket
(moto's S3 server on 127.0.0.1, started here), alternating, in this process; the wall time of
each, and the bucket's write requests and bytes per CMDP step.

    .venv/bin/python scripts/benchmarks/bench_bucket.py [--steps 10] [--repeats 3]

The job is a uniform curriculum over Empty-5x5 and DoorKey-5x5 with the thesis's MLP student
(its checkpoint has the thesis job's size), evaluated on those two tasks with 2 episodes each.
A server on the same machine prices tscl's own work (pulling, uploading, the leases), not a
network's latency or bandwidth: on a cloud bucket add those per request and per byte.
"""

from __future__ import annotations

import argparse
import os
import socket
import statistics
import subprocess
import sys
import tempfile
import time
import uuid
from pathlib import Path

GRID = """
[experiment.bench]
teacher = "uniform"
tasks = ["Empty-5x5", "DoorKey-5x5"]
eval_tasks = ["Empty-5x5", "DoorKey-5x5"]
eval_episodes = 2
final_eval_seeds = 1
teacher_steps = {steps}
seed = 1
"""


def start_server(folder: Path) -> subprocess.Popen:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    os.environ.update(
        AWS_ENDPOINT_URL=f"http://127.0.0.1:{port}", AWS_ACCESS_KEY_ID="bench",
        AWS_SECRET_ACCESS_KEY="bench", AWS_DEFAULT_REGION="us-east-1",
        TSCL_SCRATCH=str(folder / "scratch"), TSCL_CACHE=str(folder / "cache"),
    )  # fmt: skip
    server = subprocess.Popen(
        [sys.executable, "-m", "moto.server", "-H", "127.0.0.1", "-p", str(port)],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
    )  # fmt: skip
    for _ in range(300):
        with socket.socket() as probe:
            if probe.connect_ex(("127.0.0.1", port)) == 0:
                return server
        time.sleep(0.1)
    raise SystemExit("moto's server did not start")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--steps", type=int, default=10, help="CMDP steps of the job")
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()

    import boto3
    import torch

    from tscl.experiments.parser import Document, expand
    from tscl.job.runner import run_job
    from tscl.remote import bucket as bucket_module
    from tscl.remote.location import run_job_at

    torch.set_num_threads(1)
    (job,) = expand(Document.parse(GRID.format(steps=args.steps)), None)
    folder = Path(tempfile.mkdtemp(prefix="tscl-bench-bucket-"))
    server = start_server(folder)
    written = {"requests": 0, "bytes": 0}
    original_put = bucket_module.Bucket.put

    def counted_put(self, relative, data, **conditions):
        written["requests"] += 1
        written["bytes"] += len(data)
        return original_put(self, relative, data, **conditions)

    bucket_module.Bucket.put = counted_put
    times: dict[str, list[float]] = {"folder": [], "bucket": []}
    try:
        for repeat in range(args.repeats):
            started = time.perf_counter()
            assert run_job(job.spec, folder / f"folder{repeat}", job.experiments) == "done"
            times["folder"].append(time.perf_counter() - started)
            name = f"bench-{uuid.uuid4().hex[:12]}"
            boto3.client("s3").create_bucket(Bucket=name)
            written.update(requests=0, bytes=0)
            started = time.perf_counter()
            assert run_job_at(f"s3://{name}/r", job.spec, job.experiments) == "done"
            times["bucket"].append(time.perf_counter() - started)
    finally:
        server.terminate()
        server.wait(30)
    folder_s, bucket_s = (statistics.median(times[k]) for k in ("folder", "bucket"))
    print(
        f"job: {args.steps} CMDP steps, thesis MLP student, {args.repeats} runs each, alternating"
    )
    print(f"folder  median {folder_s:6.2f} s  ({', '.join(f'{t:.2f}' for t in times['folder'])})")
    print(f"bucket  median {bucket_s:6.2f} s  ({', '.join(f'{t:.2f}' for t in times['bucket'])})")
    print(f"bucket / folder: {bucket_s / folder_s:.3f}; "
          f"{(bucket_s - folder_s) / args.steps * 1000:.0f} ms more per CMDP step")  # fmt: skip
    print(f"puts of the last bucket run: {written['requests']} "
          f"({written['requests'] / args.steps:.1f} per CMDP step), "
          f"{written['bytes'] / 1e6:.1f} MB ({written['bytes'] / 1e6 / args.steps:.2f} MB per step)")  # fmt: skip


if __name__ == "__main__":
    main()
