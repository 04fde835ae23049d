"""A job's folder between a local scratch copy and the bucket, and the bucket's rows for readers.

The writer (JobMirror) makes the bucket's copy of a job's folder equal to the local one at
every commit point of the job (each CMDP step's job row, the done row): the changed files
first, the checkpoint after them, the job row last, and the files the job deleted after that.
So the bucket passes through states of the local folder's own order (a step's rows before its
checkpoint, its checkpoint before its row, a job's tables before its done row), each of which
resumes to the rows of a straight run (docs/store.md, "Crash consistency"). The job row is put
conditionally on the ETag this writer last saw: a writer whose lease was taken over cannot
overwrite the new holder's row.

Readers (plan, query, report, prune) read a local cache of the bucket's Parquet and JSON
files, fetched by ETag so that only what changed is downloaded.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from tscl.foundation.atomic import atomic_write_bytes
from tscl.remote.bucket import Bucket
from tscl.remote.lease import LeaseLost

JOB_ROW = "job.parquet"
CHECKPOINT = "checkpoint.pt"
LOCK_FILE = "lock"
# What readers need of a job: its rows and spec (not its models, checkpoint or log).
READABLE_SUFFIXES = (".parquet", ".json")


def _files(job_dir: Path) -> dict[str, tuple[int, int]]:
    """{path relative to the job folder: (size, mtime_ns)} of the files worth mirroring: not
    the lock, a temporary file being written, or parts being retired (JobStore's dot names)."""
    found: dict[str, tuple[int, int]] = {}
    if not job_dir.is_dir():
        return found
    for path in job_dir.rglob("*"):
        relative = path.relative_to(job_dir).as_posix()
        if (
            not path.is_file()
            or relative == LOCK_FILE
            or ".tmp" in path.name
            or any(part.startswith(".") for part in path.relative_to(job_dir).parts)
        ):
            continue
        stat = path.stat()
        found[relative] = (stat.st_size, stat.st_mtime_ns)
    return found


@dataclass
class _Mirrored:
    etag: str
    stat: tuple[int, int] | None  # the local file's when it was uploaded or downloaded


class JobMirror:
    """One job's folder in the bucket (`jobs/<id>/`) and its local scratch copy."""

    def __init__(self, bucket: Bucket, job_id: str, job_dir: Path):
        self.bucket, self.job_id, self.job_dir = bucket, job_id, job_dir
        self.remote = f"jobs/{job_id}/"
        self.mirrored: dict[str, _Mirrored] = {}

    def pull(self) -> None:
        """Replace the local copy with the bucket's (the bucket is the truth: the scratch
        folder may hold an older attempt's files, or another job's on a reused node)."""
        shutil.rmtree(self.job_dir, ignore_errors=True)
        self.job_dir.mkdir(parents=True)
        self.mirrored = {}
        for key in self.bucket.listing(self.remote):
            got = self.bucket.get(key)
            if got is None:  # deleted since the listing (another writer's clean-up)
                continue
            relative = key[len(self.remote) :]
            atomic_write_bytes(self.job_dir / relative, got.data)
            self.mirrored[relative] = _Mirrored(got.etag, _files_stat(self.job_dir / relative))

    def push(self, lease_check: Callable[[], None] | None = None) -> None:
        """Make the bucket's copy equal to the local folder, in the order of the module's
        docstring. `lease_check`: called first (Lease.check raises LeaseLost)."""
        if lease_check is not None:
            lease_check()
        local = _files(self.job_dir)
        changed = [r for r, stat in local.items() if self._changed(r, stat)]
        # the rest, then the checkpoint, then the job row (False sorts before True)
        ordered = sorted(changed, key=lambda r: (r == JOB_ROW, r == CHECKPOINT, r))
        for relative in ordered:
            data = (self.job_dir / relative).read_bytes()
            key = self.remote + relative
            if relative == JOB_ROW:
                known = self.mirrored.get(relative)
                etag = (
                    self.bucket.put(key, data, if_etag=known.etag)
                    if known
                    else self.bucket.put(key, data, if_absent=True)
                )
                if etag is None:
                    raise LeaseLost(f"job {self.job_id}: another process wrote its row")
            else:
                etag = self.bucket.put(key, data)
            self.mirrored[relative] = _Mirrored(etag or "", local[relative])
        for relative in [r for r in self.mirrored if r not in local]:
            self.bucket.delete(self.remote + relative)
            del self.mirrored[relative]

    def _changed(self, relative: str, stat: tuple[int, int]) -> bool:
        known = self.mirrored.get(relative)
        return known is None or known.stat != stat


def _files_stat(path: Path) -> tuple[int, int]:
    stat = path.stat()
    return (stat.st_size, stat.st_mtime_ns)


def _scratch_base() -> Path:
    return Path(os.environ.get("TSCL_SCRATCH") or Path(tempfile.gettempdir()) / "tscl-scratch")


def scratch_root(bucket: Bucket) -> Path:
    """This process's working copy of the bucket's jobs, under `TSCL_SCRATCH`, else the
    temporary folder (node-local disk on a cluster). One per process, so that no two workers
    share a folder even on one machine: a job's copy is pulled whole from the bucket when it
    starts and removed when it ends (the bucket is the only store)."""
    base = _scratch_base()
    return base / f"{socket.gethostname()}-{os.getpid()}" / bucket.name / (bucket.prefix or "_")


def remove_dead_scratch() -> None:
    """Remove the scratch folders of this host's processes that are gone (a killed worker's
    copy of its job: the bucket holds everything it uploaded, and nothing else is worth
    keeping), so that a node's disk does not fill with them."""
    base = _scratch_base()
    host = socket.gethostname()
    for folder in base.glob(f"{host}-*"):
        pid = folder.name[len(host) + 1 :]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(folder, ignore_errors=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True


def cache_root(bucket: Bucket) -> Path:
    """Where readers keep the bucket's rows: `TSCL_CACHE`, else ~/.cache/tscl/s3."""
    default = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "tscl" / "s3"
    base = Path(os.environ.get("TSCL_CACHE") or default)
    return base / bucket.name / (bucket.prefix or "_")


MANIFEST = ".bucket-etags.json"


def pull_rows(bucket: Bucket) -> Path:
    """The bucket's rows in the local cache (downloading what changed since the last pull),
    as a results folder every reader of a folder reads. A job's done row is put after its
    tables, so the folder of a job whose row reads done is listed again after that row was read:
    its tables are in that listing (S3's listings are strongly consistent)."""
    cache = cache_root(bucket)
    cache.mkdir(parents=True, exist_ok=True)
    manifest_path = cache / MANIFEST
    known: dict[str, str] = json.loads(manifest_path.read_text()) if manifest_path.exists() else {}
    fresh: dict[str, str] = {}

    def fetch(key: str, etag: str) -> None:
        if known.get(key) == etag and (cache / key).exists():
            fresh[key] = etag
            return
        got = bucket.get(key)
        if got is not None:  # else deleted since the listing
            atomic_write_bytes(cache / key, got.data)
            fresh[key] = got.etag

    listed = _readable(bucket.listing("jobs/"))
    job_rows = sorted(k for k in listed if k.endswith("/" + JOB_ROW))
    for key in job_rows:
        fetch(key, listed[key])
        if key in fresh and _is_done(cache / key):
            listed.update(_readable(bucket.listing(key[: -len(JOB_ROW)])))
    for key in sorted(set(listed) - set(job_rows)):
        fetch(key, listed[key])
    for key in set(known) - set(fresh):
        (cache / key).unlink(missing_ok=True)
    _drop_parts_of_compacted(cache, fresh)
    atomic_write_bytes(manifest_path, json.dumps(fresh, sort_keys=True).encode())
    return cache


def _readable(listing: dict[str, str]) -> dict[str, str]:
    return {k: e for k, e in listing.items() if k.endswith(READABLE_SUFFIXES)}


def _is_done(job_row: Path) -> bool:
    import pyarrow.parquet as pq

    from tscl.job.rows import DONE

    return pq.read_table(job_row, columns=["status"]).column("status")[0].as_py() == DONE


def _drop_parts_of_compacted(cache: Path, fresh: dict[str, str]) -> None:
    """Parts the bucket deleted after a listing saw them are gone from the cache once their
    table's compacted file is there (readers take the compacted file first anyway)."""
    for key in list(fresh):
        parts = key.split("/")
        if (
            len(parts) == 5
            and parts[2] == "parts"
            and f"jobs/{parts[1]}/{parts[3]}.parquet" in fresh
        ):
            (cache / key).unlink(missing_ok=True)
            del fresh[key]
