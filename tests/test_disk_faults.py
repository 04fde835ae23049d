"""A sick disk ends a run with one line and exit code 3, leaves no temporary file, and loses
nothing: the next run, on a disk that has room again, resumes to a straight run's rows
(docs/store.md, "A sick disk"). The faults are raised by the change hook of
tscl/foundation/fault_injection.py (`errno=`) in the job's process: a real read-only mount or a full disk
needs privileges a test run does not have. The driver's own check is faulted in this process."""

import errno
from pathlib import Path

import pytest
from helpers import FAULT_VARIABLE, tscl

from tscl.foundation.atomic import atomic_write_bytes
from tscl.foundation.errors import StoreUnwritable
from tscl.job.store import check_writable

ONE_JOB = """
[scale.tiny]
teacher_steps = 3
student_steps = 128
eval_episodes = 1
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 64
hidden_sizes = [64]

[experiment.alone]
teacher = "none"
task = "Empty-5x5"
seed = 1
"""


def leftovers(results: Path) -> list[Path]:
    return [p for p in results.rglob("*") if p.name.endswith(".tmp")]


def assert_one_line_exit_3(run, reason: str) -> str:
    assert run.returncode == 3, run.stderr
    assert "Traceback" not in run.stderr and "Logging error" not in run.stderr, run.stderr
    [line] = [line for line in run.stderr.splitlines() if line.startswith("error:")]
    assert reason in line and "run the same command again" in line, line
    return line


@pytest.mark.slow
def test_a_disk_that_fills_up_mid_job_leaves_nothing_and_the_job_resumes_to_the_straight_rows(
    tmp_path, monkeypatch
):
    """In this process (the command's line for it: the read-only test below, and under Ray in
    tests/test_ray.py): the disk fills up during step 1, its rows half written, its checkpoint
    not. run_job raises StoreUnwritable, records nothing, leaves no temporary file and the job
    row says running; once the disk has room the job resumes to a straight run's rows."""
    from crash_sweep import outcome, same

    from tscl.experiments.parser import Document, expand
    from tscl.foundation.fault_injection import watch_changes
    from tscl.job.runner import run_job
    from tscl.job.store import JobStore

    (job,) = expand(Document.parse(ONE_JOB), "tiny")
    assert run_job(job.spec, tmp_path / "straight") == "done"
    results = tmp_path / "r"
    monkeypatch.setenv(FAULT_VARIABLE, "at=change n=40 errno=28")
    try:
        with pytest.raises(StoreUnwritable, match=r"\[Errno 28\] No space left on device"):
            run_job(job.spec, results)
    finally:
        monkeypatch.delenv(FAULT_VARIABLE)
        watch_changes(tmp_path, "")  # this process's hook off again
    assert leftovers(results) == []
    assert JobStore(results, job.job_id).job_row()["status"] == "running"
    assert run_job(job.spec, results) == "done"
    assert same(outcome(results, job.job_id), outcome(tmp_path / "straight", job.job_id))
    assert leftovers(results) == []


@pytest.mark.slow
def test_a_read_only_folder_gives_one_line_and_leaves_nothing(tmp_path):
    """The job cannot even make its folder. (Running again once the folder takes writes is a
    run from scratch, as the full disk's test shows for a resume.)"""
    grid = tmp_path / "grid.toml"
    grid.write_text(ONE_JOB)
    results = tmp_path / "r"
    refused = tscl("run", str(grid), "--scale", "tiny", "-r", str(results),
                   env={FAULT_VARIABLE: "at=change n=1 errno=30"})  # fmt: skip
    line = assert_one_line_exit_3(refused, "[Errno 30] Read-only file system")
    assert str(results / "jobs") in line
    assert leftovers(results) == [] and list((results / "jobs").iterdir()) == []


def test_a_job_refused_permission_raises_store_unwritable_and_records_nothing(
    tmp_path, monkeypatch
):
    """In this process: the job's first write is refused (EACCES); run_job raises
    StoreUnwritable (what the command turns into its line, as above) instead of recording a
    failure, and nothing is left."""
    from tscl.experiments.parser import Document, expand
    from tscl.foundation.fault_injection import watch_changes
    from tscl.job.runner import run_job

    (job,) = expand(Document.parse(ONE_JOB), "tiny")
    monkeypatch.setenv(FAULT_VARIABLE, "at=change n=1 errno=13")
    try:
        with pytest.raises(StoreUnwritable, match=r"\[Errno 13\] Permission denied") as caught:
            run_job(job.spec, tmp_path / "r")
    finally:
        monkeypatch.delenv(FAULT_VARIABLE)
        watch_changes(tmp_path, "")  # this process's hook off again
    assert caught.value.path == str(tmp_path / "r" / "jobs" / job.job_id)
    assert not (tmp_path / "r").exists() or leftovers(tmp_path / "r") == []


def test_a_folder_that_refuses_the_probe_is_reported_before_any_worker_starts(
    tmp_path, monkeypatch
):
    from tscl.job import store

    def full(_fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(store.os, "fsync", full)
    with pytest.raises(StoreUnwritable, match=r"No space left on device") as caught:
        check_writable(tmp_path / "r")
    assert caught.value.path.startswith(str(tmp_path / "r" / "jobs"))
    assert leftovers(tmp_path) == []  # the probe is removed


def test_a_failed_atomic_write_leaves_no_temporary_file_and_names_the_target(tmp_path, monkeypatch):
    from tscl.foundation import atomic

    def full(_fd):
        raise OSError(errno.ENOSPC, "No space left on device")

    target = tmp_path / "checkpoint.pt"
    target.write_bytes(b"the last good checkpoint")
    monkeypatch.setattr(atomic.os, "fsync", full)
    with pytest.raises(OSError) as caught:
        atomic_write_bytes(target, b"x" * 100_000)
    assert caught.value.errno == errno.ENOSPC
    assert list(tmp_path.iterdir()) == [target]  # no `.checkpoint.pt.PID.tmp`
    assert target.read_bytes() == b"the last good checkpoint"


def test_the_command_turns_a_refused_write_into_one_line_and_exit_3(tmp_path, monkeypatch, capsys):
    """The app's own handler (tscl/cli/common.py), in this process: `tscl run` into a folder whose
    probe the disk refuses, before any worker starts."""
    import tscl.job.store
    from tscl.cli import common as cli

    def refuse(root):
        raise OSError(errno.EROFS, "Read-only file system", str(Path(root) / "jobs"))

    monkeypatch.setattr(tscl.job.store, "check_writable", refuse)
    grid = tmp_path / "grid.toml"
    grid.write_text(ONE_JOB)
    with pytest.raises(SystemExit) as ended:
        cli.app(["run", str(grid), "--scale", "tiny", "-r", str(tmp_path / "r")], prog_name="tscl")
    assert ended.value.code == 3
    errors = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert errors == [
        f"error: cannot write {tmp_path / 'r' / 'jobs'}: [Errno 30] Read-only file system. "
        + cli._UNWRITABLE_ADVICE
    ]
