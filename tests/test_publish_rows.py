"""scripts/maintenance/publish_rows.py, which copies finished jobs into the compact store the
repository ships (results/published). Rows here are synthetic (made up in the tests)."""

import math
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from helpers import load_script

from tscl.job.rows import SCHEMAS
from tscl.job.store import JobStore, connect, read_rows


def _job_row(job_id: str, status: str) -> dict:
    row = dict.fromkeys(SCHEMAS["jobs"].names)
    row.update(job_id=job_id, status=status, experiment="synthetic", scale="thesis", seed=1)
    return row


def _evals(job_id: str, step: int) -> list[dict]:
    # returns that never repeat, as measured ones do, and a NaN (an unevaluated task)
    return [
        {"job_id": job_id, "step": step, "total_student_steps": 10 * step, "task": f"t{i}",
         "mean_return": math.nan if i == 0 else 1 / (3 + step * 7 + i), "std_return": 0.1 * i,
         "episodes": 100, "solved": i > 2}
        for i in range(6)
    ]  # fmt: skip


def assert_same_rows(found: pa.Table, expected: pa.Table) -> None:
    """Column by column, floats bit for bit (NaN equal to NaN, as `Table.equals` will not)."""
    assert found.schema == expected.schema
    for name in expected.column_names:
        a, b = found.column(name), expected.column(name)
        if pa.types.is_floating(b.type):
            np.testing.assert_array_equal(a.to_numpy().view(np.int64), b.to_numpy().view(np.int64))
        else:
            assert a.to_pylist() == b.to_pylist(), name


def _source(root: Path) -> None:
    for job_id, status in (("finished", "done"), ("running", "running")):
        store = JobStore(root, job_id)
        for step in range(40):
            store.write_part("evals", step, _evals(job_id, step))
        store.compact()
        store.write_job_row(_job_row(job_id, status))
        (store.dir / "spec.json").write_text('{"synthetic": true}')
        (store.dir / "checkpoint.pt").write_bytes(b"not rows")
        (store.dir / "log.txt").write_text("a log")


def test_only_finished_jobs_are_copied_rows_only_and_row_for_row(tmp_path):
    source, target = tmp_path / "source", tmp_path / "published"
    _source(source)
    assert load_script("publish_rows").publish(source, target) == ["finished"]
    copied = target / "jobs" / "finished"
    assert sorted(p.name for p in copied.iterdir()) == ["evals.parquet", "job.parquet", "spec.json"]
    assert not (target / "jobs" / "running").exists()
    assert (copied / "spec.json").read_text() == '{"synthetic": true}'
    original = read_rows(source / "jobs" / "finished" / "evals.parquet", "evals")
    published = read_rows(copied / "evals.parquet", "evals")
    assert_same_rows(published, original)
    query = "SELECT count(*), count(mean_return) FROM evals WHERE isnan(mean_return) = false"
    assert connect(target).execute(query).fetchone() == (200, 200)


def test_the_published_files_are_smaller_for_the_same_rows(tmp_path):
    """Floats are not dictionary-encoded (they rarely repeat) and carry no statistics; names,
    ids and counts are. A store given as source and target is compacted in place."""
    source = tmp_path / "source"
    _source(source)
    evals = source / "jobs" / "finished" / "evals.parquet"
    running_store_bytes = evals.stat().st_size
    before = read_rows(evals, "evals")
    load_script("publish_rows").publish(source, source)
    assert evals.stat().st_size < running_store_bytes
    after = read_rows(evals, "evals")
    assert_same_rows(after, before)
    assert (source / "jobs" / "finished" / "checkpoint.pt").exists()  # in place: nothing removed
    metadata = pq.ParquetFile(evals).metadata.row_group(0)
    columns = {metadata.column(i).path_in_schema: metadata.column(i) for i in range(8)}
    assert "RLE_DICTIONARY" in str(columns["task"].encodings)
    assert "RLE_DICTIONARY" not in str(columns["mean_return"].encodings)
    assert not columns["mean_return"].is_stats_set


def test_the_running_store_keeps_statistics_and_dictionaries_for_repeating_columns(tmp_path):
    store = JobStore(tmp_path, "job")
    store.write_part("evals", 0, _evals("job", 0))
    metadata = pq.ParquetFile(store.dir / "parts" / "evals" / "0000000.parquet").metadata
    columns = {metadata.row_group(0).column(i).path_in_schema: metadata.row_group(0).column(i)
               for i in range(8)}  # fmt: skip
    assert columns["mean_return"].is_stats_set  # DuckDB skips files a filter rules out
    assert "RLE_DICTIONARY" in str(columns["job_id"].encodings)
    assert "RLE_DICTIONARY" not in str(columns["std_return"].encodings)
