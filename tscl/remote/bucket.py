"""An S3 bucket prefix as a results location (docs/cluster.md, "Results on object storage").

A results location is a folder (`results/`) or a URL `s3://BUCKET/PREFIX`. The client is boto3,
configured the way every AWS tool is (credentials and region from the environment, the
profile or the instance; `AWS_ENDPOINT_URL` for an S3-compatible server such as MinIO, Ceph's
gateway or moto). What tscl needs beyond get and put is the conditional put (`If-None-Match: *`
and `If-Match: ETAG`, which S3 has had since 2024): the leases and the job rows are written with
it, so two writers never both believe they won.
"""

from __future__ import annotations

import email.utils
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tscl.foundation.errors import StoreUnwritable, UsageError
from tscl.foundation.fault_injection import request_point

SCHEME = "s3://"
# What the CLI's line says after a bucket's error.
BUCKET_ADVICE = (
    "Check the bucket's name, the credentials (AWS_ACCESS_KEY_ID, AWS_PROFILE, ...) and, for an "
    "S3-compatible server, AWS_ENDPOINT_URL. Nothing finished was lost: run the same command "
    "again and every unfinished job resumes from its last uploaded checkpoint"
)


def is_bucket_url(results: str | Path) -> bool:
    """Whether `results` names object storage rather than a folder."""
    return isinstance(results, str) and results.startswith(SCHEME)


@dataclass(frozen=True)
class Got:
    """An object read back: its bytes, its ETag, and the server's clock when it was written and
    when it was read (seconds since the epoch; leases compare these, never a client's clock)."""

    data: bytes
    etag: str
    modified_at: float
    server_now: float


class BucketUnreachable(StoreUnwritable):
    """The bucket refused a request or could not be reached: the CLI's one line and exit 3, as
    for a full or read-only folder; nothing finished is lost and the job is resumable."""

    def __init__(self, path: str, reason: str):
        super().__init__(path, reason)
        self.args = (f"cannot use {path}: {reason}",)

    def __str__(self) -> str:
        return self.args[0]

    def __reduce__(self):
        return (BucketUnreachable, (self.path, self.reason))


class Bucket:
    """`s3://BUCKET/PREFIX`: keys are PREFIX/<the store's relative path>."""

    def __init__(self, url: str):
        if not is_bucket_url(url):
            raise UsageError(f"--results {url}: expected a folder or s3://BUCKET/PREFIX")
        name, _, prefix = url[len(SCHEME) :].partition("/")
        if not name:
            raise UsageError(f"--results {url}: no bucket named (expected s3://BUCKET/PREFIX)")
        self.url, self.name, self.prefix = url.rstrip("/"), name, prefix.strip("/")
        self._client: Any = None

    @property
    def client(self) -> Any:
        if self._client is None:  # made on first use: a Bucket crosses to workers as a value
            try:
                import boto3
                from botocore.config import Config
            except ImportError:
                raise UsageError(
                    f"--results {self.url}: object storage needs boto3; install tscl[s3]"
                ) from None
            retries = {"max_attempts": 5, "mode": "standard"}
            self._client = boto3.client("s3", config=Config(retries=retries))
        return self._client

    def __getstate__(self) -> dict:
        return {"url": self.url}

    def __setstate__(self, state: dict) -> None:
        self.__init__(state["url"])

    def key(self, relative: str) -> str:
        return f"{self.prefix}/{relative}" if self.prefix else relative

    def relative(self, key: str) -> str:
        return key[len(self.prefix) + 1 :] if self.prefix else key

    # -- requests; every failure but "absent" and "precondition failed" is BucketUnreachable
    def get(self, relative: str) -> Got | None:
        """The object at `relative`, or None where there is none."""
        try:
            answer = self.client.get_object(Bucket=self.name, Key=self.key(relative))
        except Exception as error:
            if _code(error) in ("NoSuchKey", "404"):
                return None
            raise self._unreachable(error, relative) from None
        return Got(
            answer["Body"].read(),
            answer["ETag"],
            answer["LastModified"].timestamp(),
            _server_time(answer),
        )

    def put(
        self, relative: str, data: bytes, *, if_absent: bool = False, if_etag: str | None = None
    ) -> str | None:
        """Write `data`; returns the new ETag, or None where the condition failed (`if_absent`:
        no object there yet; `if_etag`: the object there is still the one of that ETag)."""
        request_point("put", relative)
        conditions: dict[str, str] = {}
        if if_absent:
            conditions["IfNoneMatch"] = "*"
        if if_etag is not None:
            conditions["IfMatch"] = if_etag
        try:
            answer = self.client.put_object(
                Bucket=self.name, Key=self.key(relative), Body=data, **conditions
            )
        except Exception as error:
            # 409 ConditionalRequestConflict: a concurrent conditional write won the race
            if _code(error) in ("PreconditionFailed", "412", "ConditionalRequestConflict"):
                return None
            if _code(error) in ("NoSuchKey", "404") and if_etag is not None:
                return None  # the object conditioned on is gone
            raise self._unreachable(error, relative) from None
        return answer["ETag"]

    def delete(self, relative: str) -> None:
        request_point("delete", relative)
        try:
            self.client.delete_object(Bucket=self.name, Key=self.key(relative))
        except Exception as error:
            if _code(error) not in ("NoSuchKey", "404"):
                raise self._unreachable(error, relative) from None

    def listing(self, relative_prefix: str) -> dict[str, str]:
        """{relative path: ETag} of every object under `relative_prefix`."""
        return {key: etag for key, etag, _ in self._list(relative_prefix)}

    def sizes(self, relative_prefix: str) -> dict[str, int]:
        """{relative path: bytes} of every object under `relative_prefix`."""
        return {key: size for key, _, size in self._list(relative_prefix)}

    def _list(self, relative_prefix: str) -> Iterator[tuple[str, str, int]]:
        try:
            pages = self.client.get_paginator("list_objects_v2").paginate(
                Bucket=self.name, Prefix=self.key(relative_prefix)
            )
            for page in pages:
                for entry in page.get("Contents", ()):
                    yield self.relative(entry["Key"]), entry["ETag"], entry["Size"]
        except Exception as error:
            raise self._unreachable(error, relative_prefix) from None

    def check_writable(self) -> None:
        """One probe object written and removed: a bucket that refuses writes (no credentials,
        no such bucket, a read-only policy) fails before any worker starts."""
        probe = ".tscl-write-check"
        self.put(probe, b"")
        self.delete(probe)

    def _unreachable(self, error: Exception, relative: str) -> BucketUnreachable:
        reason = str(error).splitlines()[0] if str(error) else type(error).__name__
        return BucketUnreachable(f"{self.url}/{relative}", reason)


def _code(error: Exception) -> str:
    response = getattr(error, "response", None) or {}
    return str(response.get("Error", {}).get("Code", ""))


def _server_time(answer: dict) -> float:
    date = answer.get("ResponseMetadata", {}).get("HTTPHeaders", {}).get("date")
    if date is None:  # every S3 server sends Date (RFC 9110 requires it of an origin server)
        raise BucketUnreachable("the bucket", "its answer carries no Date header")
    return email.utils.parsedate_to_datetime(date).timestamp()
