"""Atomic file writes: a reader (or a job killed mid-write) never sees a partial file.

Every file tscl writes into a result store or a report folder goes through here: the bytes are
written to `.NAME.PID.tmp` beside the target, flushed to disk, renamed over the target (atomic
on POSIX) and the folder's entry is flushed too, so the rename survives a power cut. A writer
killed before the rename leaves only its `.tmp` file, which the job's next lock holder deletes
(tscl.job.store.JobStore.remove_temporary_files).
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Write `data` to `path` (creating its folder) so that it appears whole or not at all."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        with open(tmp, "wb") as handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, path)
    except BaseException as error:
        # a full disk, a write refused, an interrupt: no temporary file stays behind (a kill
        # leaves one, which the job's next lock holder deletes)
        with contextlib.suppress(OSError):
            tmp.unlink()
        if isinstance(error, OSError) and error.filename in (str(tmp), tmp):
            error.filename = str(path)  # the file the user knows, not its temporary name
        raise
    _fsync_dir(path.parent)


def _is_float_column(field: pa.Field) -> bool:
    kind = field.type.value_type if pa.types.is_list(field.type) else field.type
    return pa.types.is_floating(kind)


def atomic_write_table(
    path: Path, table: pa.Table, compression_level: int | None = None, statistics: bool = True
) -> None:
    """Write `table` to `path` as zstd-compressed Parquet, atomically.

    Only columns that repeat (names, ids, counts, flags) are dictionary-encoded: measured
    returns, losses and probabilities rarely repeat a value, and a dictionary of them made the
    files a fifth larger (the published store's Parquet: 17.1 MB against 14.1 MB). zstd's
    default level and per-column statistics (which let DuckDB skip files a filter rules out)
    suit a running store; scripts/maintenance/publish_rows.py writes its small, read-only store
    at level 19 without statistics (its size: docs/results.md). The rows are the same either
    way.
    """
    repeating = [field.name for field in table.schema if not _is_float_column(field)]
    sink = pa.BufferOutputStream()
    pq.write_table(
        table,
        sink,
        compression="zstd",
        compression_level=compression_level,
        use_dictionary=repeating or False,
        write_statistics=statistics,
    )
    atomic_write_bytes(path, sink.getvalue().to_pybytes())
