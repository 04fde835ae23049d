"""Leases: a job runs in one place at a time on object storage, where there is no flock.

A lease is the object `leases/<job id>.json` of the results prefix. It is taken with a
conditional put that succeeds only where there is none (`If-None-Match: *`), renewed with one
that succeeds only where it is still the holder's own (`If-Match: its ETag`), and given back
with a delete. A holder that dies stops renewing; once the lease is `ttl_s` old by the server's
own clock (its Last-Modified against the Date of the answer, so no two machines' clocks are
compared), the next taker replaces it, again conditionally on the ETag it read, so of two
takers one wins. docs/cluster.md, "Leases", says what that guarantees.
"""

from __future__ import annotations

import json
import os
import socket
import threading
import uuid
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field

from tscl.foundation.errors import StoreLost
from tscl.remote.bucket import Bucket

# How long a lease lives without renewal: a killed worker's job is taken over after this.
DEFAULT_TTL_S = 60.0


def lease_ttl_s() -> float:
    """`TSCL_LEASE_S` seconds, else DEFAULT_TTL_S (tests shorten it to see a takeover)."""
    return float(os.environ.get("TSCL_LEASE_S", DEFAULT_TTL_S))


def lease_path(job_id: str) -> str:
    return f"leases/{job_id}.json"


def new_owner() -> str:
    """Who holds a lease: host, process and a random part (a pid is reused across hosts)."""
    return f"{socket.gethostname()}:{os.getpid()}:{uuid.uuid4().hex[:12]}"


class LeaseLost(StoreLost):
    """Another process took this job's lease (this one stalled past its ttl)."""


@dataclass
class Lease:
    bucket: Bucket
    job_id: str
    owner: str
    etag: str
    ttl_s: float
    lost: threading.Event = field(default_factory=threading.Event)
    # the renewing thread and the job's own checks renew in turn (each needs the other's ETag)
    _turn: threading.Lock = field(default_factory=threading.Lock)

    def body(self) -> bytes:
        return json.dumps(
            {"owner": self.owner, "job_id": self.job_id, "ttl_s": self.ttl_s}
        ).encode()

    def renew(self) -> bool:
        """Write the lease again if it is still this one's; False (and `lost` set) if not."""
        with self._turn:
            if self.lost.is_set():
                return False
            etag = self.bucket.put(lease_path(self.job_id), self.body(), if_etag=self.etag)
            if etag is None:
                self.lost.set()
                return False
            self.etag = etag
            return True

    def check(self) -> None:
        """Raise LeaseLost where another process holds the job now."""
        if self.lost.is_set() or not self.renew():
            raise LeaseLost(f"job {self.job_id}: its lease was taken over")

    def release(self) -> None:
        """Give the lease back, unless it is another's by now."""
        with self._turn:
            current = self.bucket.get(lease_path(self.job_id))
            if current is not None and current.etag == self.etag:
                self.bucket.delete(lease_path(self.job_id))

    @contextmanager
    def renewing(self) -> Iterator[Lease]:
        """Renew every third of the ttl on a thread while the body runs; release at the end."""
        stop = threading.Event()

        def renew_until_stopped() -> None:
            while not stop.wait(self.ttl_s / 3):
                try:
                    if not self.renew():
                        return
                except Exception:  # an unreachable bucket: the job's own next write reports it
                    continue

        thread = threading.Thread(target=renew_until_stopped, daemon=True, name="tscl-lease")
        thread.start()
        try:
            yield self
        finally:
            stop.set()
            thread.join()
            self.release()


def acquire(bucket: Bucket, job_id: str, owner: str, ttl_s: float | None = None) -> Lease | None:
    """The job's lease for `owner`, or None while another holds it unexpired."""
    ttl = lease_ttl_s() if ttl_s is None else ttl_s
    lease = Lease(bucket, job_id, owner, "", ttl)
    etag = bucket.put(lease_path(job_id), lease.body(), if_absent=True)
    if etag is None:
        current = bucket.get(lease_path(job_id))
        if current is None:  # given back between the two requests: try once more
            etag = bucket.put(lease_path(job_id), lease.body(), if_absent=True)
        elif is_expired(current.data, current.modified_at, current.server_now):
            etag = bucket.put(lease_path(job_id), lease.body(), if_etag=current.etag)
    if etag is None:
        return None
    lease.etag = etag
    return lease


def is_expired(body: bytes, modified_at: float, server_now: float) -> bool:
    ttl = json.loads(body).get("ttl_s", DEFAULT_TTL_S)
    return server_now - modified_at > ttl


def is_held(bucket: Bucket, job_id: str) -> bool:
    """Whether some process holds the job's lease now (present and not expired)."""
    current = bucket.get(lease_path(job_id))
    return current is not None and not is_expired(
        current.data, current.modified_at, current.server_now
    )


def holder(bucket: Bucket, job_id: str) -> str | None:
    current = bucket.get(lease_path(job_id))
    return None if current is None else json.loads(current.data).get("owner")
