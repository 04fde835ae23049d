"""The Parquet result store (schema: docs/store.md) and DuckDB views over it.

Layout under the results folder, one folder per job:

    jobs/<job_id>/job.parquet            the job's row of the `jobs` table (rewritten atomically)
    jobs/<job_id>/spec.json              the canonical spec
    jobs/<job_id>/checkpoint.pt          the fold's state after the last finished CMDP step
                                         (an unfinished job only)
    jobs/<job_id>/pca.npz                the PCA observation's basis (unfinished PCA jobs only)
    jobs/<job_id>/final_student.pt       a finished job's final student (and v_prev)
    jobs/<job_id>/log.txt                the job's log
    jobs/<job_id>/parts/<table>/<step>.parquet   rows of an unfinished job, one file per CMDP step
    jobs/<job_id>/<table>.parquet        rows of a finished job, compacted: one file per table
    jobs/<job_id>/parts/.<table>.retired/  parts already merged, being deleted (JobStore.compact)

Every file is written to a temporary name and renamed into place, so readers never see a partial
file; docs/store.md ("Crash consistency") gives the invariants that make a kill anywhere safe. A resumed job first deletes the parts of steps after its checkpoint and rewrites them, so no
row appears twice. Views read a job's compacted file when it exists and its parts otherwise.
A job is run only by the process that holds its `lock` (fcntl.flock, released by the kernel when
the process dies, so a killed run never leaves a stale lock).
"""

from __future__ import annotations

import contextlib
import fcntl
import json
import os
import shutil
import time
from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import duckdb
import pyarrow as pa
import pyarrow.parquet as pq

from tscl.foundation.atomic import atomic_write_bytes, atomic_write_table
from tscl.job.migrations import (
    ADDED_COLUMNS,
    RENAMED_COLUMNS,
    REWRITTEN_VALUES,
    migrate_checkpoint,
    migrate_final_models,
    migrate_table,
)
from tscl.job.rows import ROW_TABLES, SCHEMAS, STORE_TABLES

# A finished job keeps its rows, spec, log and final models; these only serve a resume.
FINAL_MODELS = "final_student.pt"
RESUME_ONLY = ("checkpoint.pt", "pca.npz")


def _table(table: str, rows: list[dict[str, Any]]) -> pa.Table:
    """`rows` as an Arrow table of `table`'s schema; a row whose keys are not exactly the
    table's columns is an error (pyarrow would silently write nulls for a missing one)."""
    schema = SCHEMAS[table]
    for row in rows:
        if list(row) != schema.names:
            missing = [n for n in schema.names if n not in row]
            extra = [k for k in row if k not in schema.names]
            raise ValueError(
                f"a row of table {table!r} must have its columns in order {schema.names}; "
                f"missing {missing}, unknown {extra}"
            )
    return pa.Table.from_pylist(rows, schema=schema)


class JobStore:
    """One job's folder."""

    def __init__(self, root: Path | str, job_id: str):
        self.root = Path(root)
        self.job_id = job_id
        self.dir = self.root / "jobs" / job_id

    # -- locking
    @contextlib.contextmanager
    def lock(self) -> Iterator[bool]:
        """Yields True while this process holds the job's lock, False if another one does."""
        self.dir.mkdir(parents=True, exist_ok=True)
        with open(self.dir / "lock", "a+") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                yield False
                return
            try:
                yield True
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def discard(self) -> bool:
        """Delete everything the job's folder holds except its lock (rows, checkpoint, logs), so
        that it runs again from scratch. False (and nothing deleted) if another process holds
        the job. Nothing to discard is not an error."""
        if not self.dir.exists():
            return True
        with self.lock() as acquired:
            if not acquired:
                return False
            # What a resume would start from first, then the job row, then the rest: a kill
            # part-way leaves a job with no checkpoint and no row, which starts from step 0
            # and clears what is left (run_job, remove_rows), never one that resumes an attempt
            # meant to be discarded or reads as done.
            for name in (*RESUME_ONLY, "job.parquet"):
                (self.dir / name).unlink(missing_ok=True)
            for entry in self.dir.iterdir():
                if entry.name == "lock":
                    continue
                if entry.is_dir():
                    shutil.rmtree(entry)
                else:
                    entry.unlink()
        return True

    def is_locked(self) -> bool:
        if not (self.dir / "lock").exists():
            return False
        with self.lock() as acquired:
            return not acquired

    # -- rows
    def write_part(self, table: str, step: int, rows: list[dict[str, Any]]) -> None:
        atomic_write_table(self.dir / "parts" / table / f"{step:07d}.parquet", _table(table, rows))

    def remove_temporary_files(self) -> None:
        """Delete what writers killed mid-write left behind (`.NAME.PID.tmp`); only the lock
        holder calls this, so no live writer's file is touched."""
        for leftover in self.dir.rglob(".*.tmp"):
            leftover.unlink(missing_ok=True)

    def drop_parts_from(self, step: int) -> None:
        """Delete the parts of steps >= `step` (written after the checkpoint a resume starts from)."""
        for table in ROW_TABLES:
            for part in (self.dir / "parts" / table).glob("*.parquet"):
                if int(part.stem) >= step:
                    part.unlink()

    def compact(self) -> None:
        """Merge each table's parts into one file, then retire the parts (idempotent, and safe
        to kill at any point: docs/store.md, "Crash consistency").

        The invariant: while `parts/<table>/` exists it holds every row of the table, and the
        compacted file counts only once it is gone. The merged file is written first, then the
        parts folder leaves in one rename, and only then are its files removed; a kill between
        any two of these leaves either the whole parts folder (merged again on the resume) or
        none of it (the merged file is complete). Removing files one by one from the live
        folder instead would leave a subset that a resume merged over the complete file."""
        self.remove_retired_parts()
        for table in ROW_TABLES:
            folder = self.dir / "parts" / table
            parts = sorted(folder.glob("*.parquet"))
            if not parts:
                continue
            merged = pa.concat_tables([read_rows(p, table) for p in parts])
            atomic_write_table(self.dir / f"{table}.parquet", merged)
            retired = self._retired(table)
            os.replace(folder, retired)
            shutil.rmtree(retired)

    def _retired(self, table: str) -> Path:
        return self.dir / "parts" / f".{table}.retired"

    def remove_retired_parts(self) -> None:
        """Delete parts folders that a compaction retired but was killed before removing (their
        rows are in the compacted files already)."""
        for table in ROW_TABLES:
            if self._retired(table).exists():
                shutil.rmtree(self._retired(table))

    def remove_rows(self) -> None:
        """Delete every row file, parts and compacted, and the final models: a job starting from
        step 0 (no checkpoint) must not inherit a file of an earlier, discarded attempt that a
        kill left behind (a compacted table its own run would not rewrite)."""
        self.remove_retired_parts()
        for table in ROW_TABLES:
            shutil.rmtree(self.dir / "parts" / table, ignore_errors=True)
            (self.dir / f"{table}.parquet").unlink(missing_ok=True)
        self.final_path.unlink(missing_ok=True)

    # -- the job row, spec, checkpoint
    def rows(self, table: str) -> pa.Table:
        """The job's rows of `table` (a row table) in today's schema, its parts included."""
        files = _table_files(self.dir, table)
        if not files:
            return SCHEMAS[table].empty_table()
        return pa.concat_tables([read_rows(path, table) for path in files])

    @property
    def job_row_path(self) -> Path:
        """The job's row of the `jobs` table, rewritten after every CMDP step (its mtime says
        when the job last made progress)."""
        return self.dir / "job.parquet"

    def write_job_row(self, row: dict[str, Any]) -> None:
        atomic_write_table(self.job_row_path, _table("jobs", [row]))

    def job_row(self) -> dict[str, Any] | None:
        if not self.job_row_path.exists():
            return None
        return pq.read_table(self.job_row_path).to_pylist()[0]

    def write_spec(self, canonical_json: str) -> None:
        path = self.dir / "spec.json"
        if not path.exists():
            atomic_write_bytes(path, json.dumps(json.loads(canonical_json), indent=2).encode())

    @property
    def checkpoint_path(self) -> Path:
        return self.dir / "checkpoint.pt"

    def save_checkpoint(self, state: dict) -> None:
        import io

        import torch

        buffer = io.BytesIO()
        torch.save(state, buffer)
        atomic_write_bytes(self.checkpoint_path, buffer.getvalue())

    @property
    def final_path(self) -> Path:
        return self.dir / FINAL_MODELS

    def save_final(self, models: dict) -> None:
        import io

        import torch

        buffer = io.BytesIO()
        torch.save(models, buffer)
        atomic_write_bytes(self.final_path, buffer.getvalue())

    def load_final(self) -> dict | None:
        """The finished job's models (tscl.job.loop.final_models), or its checkpoint in a store
        written before finished jobs dropped theirs; None if it has neither."""
        if self.final_path.exists():
            import torch

            return torch.load(self.final_path, weights_only=False)
        saved = self.load_checkpoint()
        return None if saved is None else migrate_final_models(saved)

    def drop_resume_files(self) -> int:
        """Delete what only a resume needs (the checkpoint, the PCA basis: tscl/teachers/pca.py
        refits it from the spec) once the job is done and its models are saved; returns the
        bytes freed."""
        freed = 0
        for name in RESUME_ONLY:
            path = self.dir / name
            if path.exists():
                freed += path.stat().st_size
                path.unlink()
        return freed

    def load_checkpoint(self) -> dict | None:
        if not self.checkpoint_path.exists():
            return None
        import torch

        return migrate_checkpoint(torch.load(self.checkpoint_path, weights_only=False))


def check_writable(root: Path | str) -> None:
    """Raise StoreUnwritable now if the results folder cannot take a write (a read-only mount,
    no permission, a full disk), before any worker starts: a probe file is written, synced and
    removed."""
    from tscl.foundation.errors import StoreUnwritable, is_unwritable

    jobs = Path(root) / "jobs"
    probe = jobs / f".write-check.{os.getpid()}.tmp"
    try:
        jobs.mkdir(parents=True, exist_ok=True)
        try:
            with open(probe, "wb") as handle:
                handle.write(b"tscl")
                handle.flush()
                os.fsync(handle.fileno())
        finally:
            probe.unlink(missing_ok=True)
    except OSError as error:
        if not is_unwritable(error):
            raise
        raise StoreUnwritable.from_os_error(error, jobs) from None


def wait_until_one_is_free(root: Path | str, job_ids: Sequence[str], poll: float) -> None:
    """Return once any of `job_ids` is no longer held by another process (it finished there, or
    that process died and the job can be resumed here); at once when there are none. Both
    executors wait for busy jobs with this."""
    while job_ids and all(JobStore(root, job_id).is_locked() for job_id in job_ids):
        time.sleep(poll)


def _table_files(job_dir: Path, table: str) -> list[Path]:
    compacted = job_dir / f"{table}.parquet"
    if compacted.exists():
        return [compacted]
    return sorted((job_dir / "parts" / table).glob("*.parquet"))


def job_dirs(root: Path | str) -> list[Path]:
    base = Path(root) / "jobs"
    return sorted(p for p in base.iterdir() if p.is_dir()) if base.exists() else []


def table_files(root: Path | str, table: str) -> list[Path]:
    files: list[Path] = []
    for job_dir in job_dirs(root):
        if table == "jobs":
            if (job_dir / "job.parquet").exists():
                files.append(job_dir / "job.parquet")
        else:
            files += _table_files(job_dir, table)
    return files


def read_rows(path: Path, table: str) -> pa.Table:
    """A file of `table`'s rows in today's schema, renaming the columns of files written before
    a rename (a job started by an older tscl and resumed by this one, an older store copied)."""
    data = migrate_table(table, pq.read_table(path))
    return data.select(SCHEMAS[table].names).cast(SCHEMAS[table])


def _select_list(table: str, columns: list[str]) -> str:
    """The view's columns in schema order, each read from its old name where only files written
    before a rename have it (`coalesce` where a store holds both)."""
    renamed = {new: old for old, new in RENAMED_COLUMNS.get(table, {}).items()}
    added = ADDED_COLUMNS.get(table, {})
    selected = []
    for name in SCHEMAS[table].names:
        old = renamed.get(name)
        if name in added:  # absent from files written before it (NULL there, or none at all)
            kind = {pa.float64(): "DOUBLE", pa.int64(): "BIGINT"}[SCHEMAS[table].field(name).type]
            value = f"CAST({added[name]} AS {kind})"
            found = f'coalesce("{name}", {value})' if name in columns else value
            selected.append(f'{found} AS "{name}"')
        elif old in columns and name in columns:
            selected.append(f'coalesce("{name}", "{old}") AS "{name}"')
        elif old in columns:
            selected.append(f'"{old}" AS "{name}"')
        elif name in REWRITTEN_VALUES.get(table, {}):
            old_value, value = REWRITTEN_VALUES[table][name]
            selected.append(
                f'CASE WHEN "{name}" = {old_value} THEN {value} ELSE "{name}" END AS "{name}"'
            )
        else:
            selected.append(f'"{name}"')
    return ", ".join(selected)


def connect(root: Path | str = "results") -> duckdb.DuckDBPyConnection:
    """An in-memory DuckDB connection with one view per store table (jobs, steps, evals, train,
    final) over the Parquet files under `root`, as they are at the time of the call. Files
    written before a column was renamed (tscl.job.migrations.RENAMED_COLUMNS) read under the new name."""
    connection = duckdb.connect()
    for table in STORE_TABLES:
        files = table_files(root, table)
        if files:
            paths = ", ".join("'" + str(f).replace("'", "''") + "'" for f in files)
            source = f"read_parquet([{paths}], union_by_name = true)"
            selected = "*"
            if table in RENAMED_COLUMNS or table in ADDED_COLUMNS or table in REWRITTEN_VALUES:
                described = connection.execute(f"DESCRIBE SELECT * FROM {source}").fetchall()
                selected = _select_list(table, [row[0] for row in described])
            connection.execute(f"CREATE VIEW {table} AS SELECT {selected} FROM {source}")
        else:
            connection.register(f"_empty_{table}", SCHEMAS[table].empty_table())
            connection.execute(f"CREATE VIEW {table} AS SELECT * FROM _empty_{table}")
    return connection


def distinct_values(root: Path | str, column: str) -> list[Any]:
    """The distinct values of a column of the jobs table (`scale`, `algorithm_version`), sorted:
    what a store holds, for a report's choice of scale and version."""
    if column not in SCHEMAS["jobs"].names:
        raise ValueError(f"the jobs table has no column {column!r}")
    rows = connect(root).execute(f'SELECT DISTINCT "{column}" FROM jobs ORDER BY 1').fetchall()
    return [row[0] for row in rows]
