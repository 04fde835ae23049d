"""Where results live, a folder or a bucket: what the executors and the commands call.

A folder is the store of tscl/job/store.py, shared by every worker (flock, atomic rename). A
bucket (`s3://BUCKET/PREFIX`) has no shared folder: a job runs in the worker's local scratch
copy, under the job's lease, and is uploaded at every commit point (tscl/remote/sync.py);
readers read a local cache of the bucket's rows.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import time
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any

from tscl.experiments.spec import JobSpec
from tscl.foundation.errors import StoreLost, UsageError
from tscl.foundation.fault_injection import watch_requests
from tscl.job import store
from tscl.job.rows import DONE, FAILED
from tscl.remote.bucket import Bucket, is_bucket_url
from tscl.remote.lease import Lease, acquire, is_held, lease_path, new_owner
from tscl.remote.sync import JobMirror, pull_rows, remove_dead_scratch, scratch_root

if TYPE_CHECKING:
    from tscl.job.runner import ProgressCallback

Results = Path | str  # a folder, or an s3:// URL (a str)

__all__ = ["Results", "is_bucket_url"]


def upload_every() -> int:
    """`TSCL_UPLOAD_EVERY` (default 1): upload a job in a bucket at every Nth commit point
    (CMDP step) only, and always at its end. Fewer requests and bytes (the checkpoint is most of
    them), at the price of redoing up to N-1 steps after a kill; the rows are the same."""
    value = os.environ.get("TSCL_UPLOAD_EVERY", "1")
    if not value.isdigit() or int(value) < 1:
        raise UsageError(f"TSCL_UPLOAD_EVERY={value}: expected a whole number of steps >= 1")
    return int(value)


def as_results(value: str | Path) -> Results:
    """A --results value: an s3:// URL stays a string (a Path would fold its `//`); another
    URL scheme is refused rather than taken for a folder named after it."""
    text = str(value)
    if is_bucket_url(text):
        return text
    if "://" in text and isinstance(value, str):
        scheme = text.split("://", 1)[0]
        raise UsageError(
            f"--results {text}: {scheme}:// is not supported; a folder or s3://BUCKET/PREFIX "
            "(an S3-compatible server through AWS_ENDPOINT_URL; docs/cluster.md)"
        )
    return Path(value)


def run_job_at(
    results: Results,
    spec: JobSpec,
    experiments: tuple[str, ...] = ("",),
    progress: ProgressCallback | None = None,
    eval_processes: int = 1,
) -> str:
    """runner.run_job at `results`: the same statuses, the same rows. In a bucket, BUSY also
    where another process took the job over while this one ran it (this one stalled past its
    lease): the executor waits for that one and then finds the job done."""
    from tscl.job import runner  # the job loop and torch: only where a job runs

    if not is_bucket_url(results):
        return runner.run_job(spec, results, experiments, progress, eval_processes)
    bucket = Bucket(str(results))
    watch_requests(spec.job_id)  # the crash tests' kill points (a no-op otherwise)
    lease = acquire(bucket, spec.job_id, new_owner())
    if lease is None:
        return runner.BUSY
    remove_dead_scratch()
    scratch = scratch_root(bucket)
    mirror = JobMirror(bucket, spec.job_id, scratch / "jobs" / spec.job_id)
    try:
        with lease.renewing():
            mirror.pull()
            every, commits = upload_every(), [0]

            def upload() -> None:
                commits[0] += 1
                if commits[0] % every == 0:
                    mirror.push(lease.check)

            try:
                status = runner.run_job(
                    spec, scratch, experiments, progress, eval_processes, upload
                )
                if status in (DONE, FAILED):
                    # the done or failed row, if skipped above, and what the job deleted after
                    # its done row (its checkpoint)
                    mirror.push(lease.check)
            except StoreLost:  # another process took the job over: it is that one's now
                return runner.BUSY
            return status
    finally:
        shutil.rmtree(mirror.job_dir, ignore_errors=True)


def record_crash_at(
    results: Results,
    spec: JobSpec,
    experiments: tuple[str, ...],
    message: str,
    worker_pid: int | None = None,
) -> str:
    """runner.record_crash at `results`, and its answer. In a bucket the dead worker's lease
    (owner `host:worker_pid:...`) is taken over at once rather than after its ttl; a lease held
    by anyone else means the job is alive elsewhere: nothing is recorded (FAILED is returned,
    for this run; the job's own row says what became of it)."""
    from tscl.job import runner

    if not is_bucket_url(results):
        return runner.record_crash(results, spec, experiments, message)
    bucket = Bucket(str(results))
    current = bucket.get(lease_path(spec.job_id))
    if current is None:  # it died before taking its lease, or after giving it back
        lease = acquire(bucket, spec.job_id, new_owner())
    else:
        owner = json.loads(current.data).get("owner", "")
        if not owner.startswith(f"{socket.gethostname()}:{worker_pid}:"):
            return FAILED
        lease = Lease(bucket, spec.job_id, owner, current.etag, 0.0)  # the dead worker's
    if lease is None:
        return FAILED
    scratch = scratch_root(bucket)
    mirror = JobMirror(bucket, spec.job_id, scratch / "jobs" / spec.job_id)
    try:
        mirror.pull()
        status = runner.record_crash(scratch, spec, experiments, message)
        mirror.push()
        lease.release()
        return status
    finally:
        shutil.rmtree(mirror.job_dir, ignore_errors=True)


def job_row_at(results: Results, job_id: str) -> dict[str, Any] | None:
    """The job's row as the store holds it now (read from the bucket, not from a cache)."""
    if not is_bucket_url(results):
        return store.JobStore(results, job_id).job_row()
    got = Bucket(str(results)).get(f"jobs/{job_id}/job.parquet")
    if got is None:
        return None
    import io

    import pyarrow.parquet as pq

    return pq.read_table(io.BytesIO(got.data)).to_pylist()[0]


def check_writable_at(results: Results) -> None:
    if is_bucket_url(results):
        Bucket(str(results)).check_writable()
    else:
        store.check_writable(results)


def wait_until_one_is_free_at(results: Results, job_ids: Sequence[str], poll: float) -> None:
    """Return once one of `job_ids` is held by no process (or at once if there are none)."""
    if not is_bucket_url(results):
        store.wait_until_one_is_free(results, job_ids, poll)
        return
    bucket = Bucket(str(results))
    while job_ids and all(is_held(bucket, job_id) for job_id in job_ids):
        time.sleep(poll)


def readable(results: Results) -> Path:
    """A folder to read `results` from: the folder itself, or the bucket's rows in the local
    cache, brought up to date now."""
    if is_bucket_url(results):
        return pull_rows(Bucket(str(results)))
    return Path(results)


def discard_at(results: Results, job_id: str) -> bool:
    """store.JobStore.discard at `results`: False (nothing touched) where another process
    holds the job. In a bucket, under the job's lease, in JobStore.discard's order: what a
    resume starts from and the job row first, then the rest."""
    if not is_bucket_url(results):
        return store.JobStore(results, job_id).discard()
    bucket = Bucket(str(results))
    lease = acquire(bucket, job_id, new_owner())
    if lease is None:
        return False
    try:
        folder = f"jobs/{job_id}/"
        held = bucket.listing(folder)
        first = [folder + name for name in (*store.RESUME_ONLY, "job.parquet")]
        for key in [k for k in first if k in held] + [k for k in held if k not in first]:
            bucket.delete(key)
    finally:
        lease.release()
    return True


def prune_bucket(url: str) -> tuple[int, int]:
    """`tscl prune` in a bucket: of each done job that kept them (its worker was stopped
    between its done row and its last upload), the resume files and the parts its compacted
    tables hold. (jobs pruned, bytes freed)."""
    bucket = Bucket(url)
    folder = readable(url)
    pruned = freed = 0
    for job_dir in store.job_dirs(folder):
        if (store.JobStore(folder, job_dir.name).job_row() or {}).get("status") != DONE:
            continue
        lease = acquire(bucket, job_dir.name, new_owner())
        if lease is None:  # a --rerun of it is running
            continue
        try:
            remote = f"jobs/{job_dir.name}/"
            sizes = bucket.sizes(remote)
            spare = [remote + n for n in store.RESUME_ONLY if remote + store.FINAL_MODELS in sizes]
            spare += [k for k in sizes if _compacted(k, remote, sizes)]
            for key in [k for k in spare if k in sizes]:
                bucket.delete(key)
                freed += sizes[key]
            pruned += any(k in sizes for k in spare)
        finally:
            lease.release()
    return pruned, freed


def _compacted(key: str, remote: str, sizes: dict[str, int]) -> bool:
    """A part whose table's compacted file is there."""
    parts = key[len(remote) :].split("/")
    return len(parts) == 3 and parts[0] == "parts" and f"{remote}{parts[1]}.parquet" in sizes
