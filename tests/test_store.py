"""The Parquet store. Rows here are synthetic (made up in the tests), not results."""

import multiprocessing as mp

import pyarrow.parquet as pq
import pytest

from tscl.job.rows import SCHEMAS
from tscl.job.store import JobStore, connect, table_files


def eval_rows(job_id, step, n=2):
    return [
        {"job_id": job_id, "step": step, "total_student_steps": 10 * (step + 1), "task": f"t{i}",
         "mean_return": 0.1 * i, "std_return": 0.0, "episodes": 3, "solved": i > 0}
        for i in range(n)
    ]  # fmt: skip


def test_parts_are_visible_then_compacted_into_one_file(tmp_path):
    store = JobStore(tmp_path, "job1")
    for step in range(3):
        store.write_part("evals", step, eval_rows("job1", step))
    assert connect(tmp_path).execute("SELECT count(*) FROM evals").fetchone() == (6,)
    store.compact()
    assert table_files(tmp_path, "evals") == [tmp_path / "jobs" / "job1" / "evals.parquet"]
    assert not (tmp_path / "jobs" / "job1" / "parts" / "evals").exists()
    rows = connect(tmp_path).execute("SELECT step, task FROM evals ORDER BY step, task").fetchall()
    assert rows == [(s, f"t{i}") for s in range(3) for i in range(2)]
    store.compact()  # idempotent
    assert connect(tmp_path).execute("SELECT count(*) FROM evals").fetchone() == (6,)


def test_resume_drops_parts_after_the_checkpoint_so_no_row_appears_twice(tmp_path):
    store = JobStore(tmp_path, "job1")
    for step in range(4):
        store.write_part("evals", step, eval_rows("job1", step))
    store.drop_parts_from(2)
    for step in range(2, 4):  # the resumed run writes steps 2 and 3 again
        store.write_part("evals", step, eval_rows("job1", step))
    counts = (
        connect(tmp_path)
        .execute("SELECT step, count(*) FROM evals GROUP BY step ORDER BY step")
        .fetchall()
    )
    assert counts == [(0, 2), (1, 2), (2, 2), (3, 2)]


def test_every_table_has_a_view_even_when_empty(tmp_path):
    connection = connect(tmp_path)
    for table in ("jobs", "steps", "evals", "train", "final"):
        assert connection.execute(f"SELECT count(*) FROM {table}").fetchone() == (0,)
    assert "mean_return" in [d[0] for d in connection.execute("SELECT * FROM evals").description]


def test_no_temporary_files_are_left_and_files_are_valid_parquet(tmp_path):
    store = JobStore(tmp_path, "j")
    store.write_part("evals", 0, eval_rows("j", 0))
    files = list((tmp_path / "jobs" / "j").rglob("*"))
    assert not [f for f in files if f.name.endswith(".tmp")]
    assert (
        pq.read_table(tmp_path / "jobs" / "j" / "parts" / "evals" / "0000000.parquet").num_rows == 2
    )


def _hold_lock(root, ready, release):
    with JobStore(root, "j").lock() as acquired:
        assert acquired
        ready.set()
        release.wait(10)


def test_a_job_lock_is_exclusive_across_processes_and_freed_when_released(tmp_path):
    context = mp.get_context("spawn")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_hold_lock, args=(tmp_path, ready, release))
    holder.start()
    assert ready.wait(30)
    store = JobStore(tmp_path, "j")
    assert store.is_locked()
    with store.lock() as acquired:
        assert not acquired
    release.set()
    holder.join(10)
    assert not store.is_locked()
    with store.lock() as acquired:
        assert acquired


def test_a_killed_holder_frees_the_lock(tmp_path):
    context = mp.get_context("spawn")
    ready, release = context.Event(), context.Event()
    holder = context.Process(target=_hold_lock, args=(tmp_path, ready, release))
    holder.start()
    assert ready.wait(30)
    holder.kill()
    holder.join(10)
    assert not JobStore(tmp_path, "j").is_locked()


def test_files_left_by_a_writer_killed_mid_write_do_not_break_compaction(tmp_path):
    store = JobStore(tmp_path, "j")
    store.write_part("evals", 0, eval_rows("j", 0))
    stray = tmp_path / "jobs" / "j" / "parts" / "evals" / ".0000001.parquet.999.tmp"
    stray.write_bytes(b"half a file")  # what SIGKILL during atomic_write_bytes leaves
    (tmp_path / "jobs" / "j" / ".checkpoint.pt.999.tmp").write_bytes(b"half")
    assert connect(tmp_path).execute("SELECT count(*) FROM evals").fetchone() == (2,)  # not read
    store.compact()
    assert connect(tmp_path).execute("SELECT count(*) FROM evals").fetchone() == (2,)
    assert not (tmp_path / "jobs" / "j" / "parts" / "evals").exists()
    store.remove_temporary_files()
    assert not list((tmp_path / "jobs" / "j").rglob("*.tmp"))


def _old_eval_rows(job_id, step):
    """Rows as tscl wrote them before the cumulative count was renamed (`student_steps`)."""
    renamed = {"total_student_steps": "student_steps"}
    return [{renamed.get(k, k): v for k, v in row.items()} for row in eval_rows(job_id, step)]


def _write_old_part(store, step):
    import pyarrow as pa

    old = pa.Table.from_pylist(_old_eval_rows(store.job_id, step))
    path = store.dir / "parts" / "evals" / f"{step:07d}.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(old, path)


def test_a_store_written_before_the_rename_reads_under_the_new_name(tmp_path):
    old, new = JobStore(tmp_path, "old"), JobStore(tmp_path, "new")
    _write_old_part(old, 0)
    query = "SELECT job_id, step, total_student_steps FROM evals ORDER BY ALL"
    assert connect(tmp_path).execute(query).fetchall() == [("old", 0, 10), ("old", 0, 10)]
    assert "student_steps" not in connect(tmp_path).execute("SELECT * FROM evals").description[0]
    new.write_part("evals", 1, eval_rows("new", 1))  # old and new files side by side
    assert connect(tmp_path).execute(query).fetchall() == [
        ("new", 1, 20), ("new", 1, 20), ("old", 0, 10), ("old", 0, 10),
    ]  # fmt: skip
    names = [d[0] for d in connect(tmp_path).execute("SELECT * FROM evals").description]
    assert names == SCHEMAS["evals"].names


def test_a_job_started_before_the_rename_compacts_its_old_parts_under_the_new_name(tmp_path):
    store = JobStore(tmp_path, "job")
    _write_old_part(store, 0)  # written by the older tscl before it was stopped
    store.write_part("evals", 1, eval_rows("job", 1))  # written by this one after the resume
    store.compact()
    table = pq.read_table(store.dir / "evals.parquet")
    assert table.schema == SCHEMAS["evals"]
    assert table.column("total_student_steps").to_pylist() == [10, 10, 20, 20]


def test_a_row_with_a_missing_or_unknown_column_is_refused_not_written_as_nulls(tmp_path):
    store = JobStore(tmp_path, "job")
    with pytest.raises(
        ValueError, match=r"missing \['total_student_steps'\], unknown \['student_steps'\]"
    ):
        store.write_part("evals", 0, _old_eval_rows("job", 0))
    assert not (store.dir / "parts").exists()


# -- columns added to `steps` since stores were first written (tscl.job.migrations.ADDED_COLUMNS)
ADDED = ("teacher_entropy", "teacher_max_probability", "teacher_value", "teacher_approx_kl",
         "teacher_clip_fraction")  # fmt: skip


def _old_step_rows(job_id, step, probabilities):
    return [{"job_id": job_id, "step": step, "task": "t0", "task_index": 0,
             "teacher_reward": 1.0, "teacher_observation": [], "action_probabilities": p,
             "total_student_steps": 10 * (step + 1)} for p in probabilities]  # fmt: skip


def _write_old_steps(store, step, probabilities):
    import pyarrow as pa

    path = store.dir / "parts" / "steps" / f"{step:07d}.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(_old_step_rows(store.job_id, step, probabilities)), path)


DISTRIBUTIONS = [[0.25, 0.25, 0.25, 0.25], [1.0, 0.0, 0.0, 0.0], [0.7, 0.2, 0.1, 0.0],
                 [0.97, 0.01, 0.01, 0.01]]  # fmt: skip


def test_steps_written_before_the_teacher_columns_read_with_them(tmp_path):
    """Entropy and largest probability are functions of the stored distribution: the view
    computes them in SQL for old files, compaction in Python (`fill_added_columns`), and both
    equal what a new row stores (`distribution_summary`); the PPO teacher's diagnostics were
    never recorded, so they read as NULL."""
    import math

    import numpy as np

    from tscl.job.rows import distribution_summary

    old = JobStore(tmp_path, "old")
    _write_old_steps(old, 0, DISTRIBUTIONS)
    query = ("SELECT teacher_entropy, teacher_max_probability, teacher_value, teacher_approx_kl, "
             "teacher_clip_fraction FROM steps ORDER BY teacher_entropy")  # fmt: skip
    expected = sorted(distribution_summary(p) for p in DISTRIBUTIONS)
    found = connect(tmp_path).execute(query).fetchall()
    assert [row[2:] for row in found] == [(None, None, None)] * 4
    np.testing.assert_allclose([row[:2] for row in found], expected, rtol=1e-12)
    assert expected[0] == (0.0, 1.0) and math.isclose(expected[-1][0], math.log(4))
    names = [d[0] for d in connect(tmp_path).execute("SELECT * FROM steps").description]
    assert names == SCHEMAS["steps"].names
    old.compact()  # a job started before, finished by this tscl
    table = pq.read_table(old.dir / "steps.parquet")
    assert table.schema == SCHEMAS["steps"]
    pairs = sorted(zip(table.column("teacher_entropy").to_pylist(),
                       table.column("teacher_max_probability").to_pylist(), strict=True))  # fmt: skip
    assert pairs == expected  # bit for bit: the same Python function
    for name in ADDED[2:]:
        assert table.column(name).null_count == 4


def test_old_and_new_steps_side_by_side_keep_the_new_values(tmp_path):
    from tscl.job.rows import distribution_summary

    _write_old_steps(JobStore(tmp_path, "old"), 0, DISTRIBUTIONS[:1])
    new_row = {**_old_step_rows("new", 0, DISTRIBUTIONS[2:3])[0], "teacher_entropy": 0.8,
               "teacher_max_probability": 0.7, "teacher_value": 2.5, "teacher_approx_kl": 0.01,
               "teacher_clip_fraction": 0.25}  # fmt: skip
    JobStore(tmp_path, "new").write_part("steps", 0, [new_row])
    found = dict((r[0], r[1:]) for r in connect(tmp_path).execute(
        "SELECT job_id, " + ", ".join(ADDED) + " FROM steps").fetchall())  # fmt: skip
    assert found["new"] == (0.8, 0.7, 2.5, 0.01, 0.25)  # stored values win over computed ones
    assert found["old"] == (*distribution_summary(DISTRIBUTIONS[0]), None, None, None)
