"""Kill one job right before each of its filesystem changes, resume it, and compare: the crash
sweep of docs/testing.md ("Crash tests"), in the spirit of SQLite's crash tests.

    .venv/bin/python tests/crash_sweep.py GRID SCALE [--eval-processes 2] [--points all]

GRID must declare exactly one job. The job runs straight through first, in this process, with
the change hook of tscl/foundation/fault_injection.py counting every change its process makes in its
folder (a file opened for writing, a rename, an unlink, a mkdir): that count is the number of
kill points. Then, for each chosen kill point N, in a fresh results folder:

1. a forked child runs the job with `TSCL_FAULT="at=change n=N"`, which ends it with `os._exit`
   right before its Nth change (the folder is left exactly as that instant left it);
2. this process records the death as the local executor does (`record_crash`);
3. a second forked child runs the job again, as the next `tscl run`'s worker would;

and every row of the five tables (timing columns aside) and the final model must equal the
straight run's. With `--second-kill`, a first kill inside the compaction is followed by a
resume that is itself killed before each of its own changes (its final evaluation, its own
compaction, the final model, the job row), and a third run finishes the job.

Children are forked from this process after the straight run, so each kill point costs the
job's own work, not a new interpreter importing torch (what makes every point affordable in
CI); the job's evaluation processes are forked too (EvalPool.start_method), for the same
reason: they write nothing to the store. tests/test_crash_points.py runs
this script and holds the printed JSON to "every point identical"; it also kills a few points
through the real `tscl run` command, which ties this harness to the executor.
"""

from __future__ import annotations

import argparse
import contextlib
import functools
import json
import os
import shutil
import signal
import sys
import tempfile
import traceback
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))  # tests/helpers.py

import torch

from tscl.experiments.parser import load_jobs
from tscl.experiments.spec import PlannedJob
from tscl.foundation.fault_injection import FAULT_VARIABLE, KILLED_BEFORE_CHANGE_EXIT
from tscl.job.rows import ROW_TABLES
from tscl.job.runner import record_crash, run_job
from tscl.job.store import JobStore, wait_until_one_is_free
from tscl.rl.eval_shards import EvalPool


def in_child(action, fault: str | None) -> int:
    """Run `action()` in a forked child with TSCL_FAULT set to `fault`; its exit code
    (0: returned "done", 1: anything else, 86: ended by the change hook)."""
    pid = os.fork()
    if pid == 0:  # the child: never returns into the caller's code
        code = 1
        os.setpgid(0, 0)  # a group of its own, which its evaluation processes join
        try:
            if fault is None:
                os.environ.pop(FAULT_VARIABLE, None)
            else:
                os.environ[FAULT_VARIABLE] = fault
            # "done elsewhere": a resume of a job killed after its done row finds it done
            code = 0 if action() in ("done", "done elsewhere") else 1
        except BaseException:
            traceback.print_exc()
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os._exit(code)
    in_child.last_pid = pid  # the child's pid, for those that record its death by it
    _, status = os.waitpid(pid, 0)
    # what a killed job leaves running (its evaluation processes, which end by themselves
    # within half a second: tscl/foundation/lifetime.py) is ended at once, so that the next run need not
    # wait for the lock they share with it (forked, they hold the job's open lock file)
    with contextlib.suppress(ProcessLookupError):
        os.killpg(pid, signal.SIGKILL)
    return os.waitstatus_to_exitcode(status)


def attempt(job: PlannedJob, results: Path, eval_processes: int):
    """One run of the job into `results`, as a worker makes it: call it in a child."""
    return functools.partial(run_job, job.spec, results, job.experiments, None, eval_processes)


def final_model(results: Path, job_id: str) -> dict:
    return torch.load(results / "jobs" / job_id / "final_student.pt", weights_only=False)


def outcome(results: Path, job_id: str) -> tuple[dict, dict]:
    """The job's rows of the five tables (timing columns aside, as tests/helpers.py's all_rows
    has them, read here without DuckDB: a third of each point's time went to views), and its
    final model."""
    from helpers import TIMING_COLUMNS

    store = JobStore(results, job_id)
    row = store.job_row() or {}
    rows = {"jobs": {k: v for k, v in row.items() if k not in TIMING_COLUMNS}}
    for table in ROW_TABLES:
        rows[table] = store.rows(table).to_pylist()
    return rows, final_model(results, job_id)


def same(a, b) -> bool:
    from helpers import assert_same_state

    try:
        assert_same_state(a, b)
    except AssertionError:
        return False
    return True


def changes_of(job: PlannedJob, results: Path, eval_processes: int, log: Path) -> list[str]:
    """Run the job in a child with the hook's log on; the changes it made, one line each."""
    log.unlink(missing_ok=True)
    code = in_child(attempt(job, results, eval_processes), f"at=change log={log}")
    if code != 0:
        raise SystemExit(f"a counting run of {job.job_id} did not finish (exit code {code})")
    return log.read_text().splitlines() if log.exists() else []


def kill_then_resume(
    job: PlannedJob, results: Path, eval_processes: int, kill_at: int, reference: tuple
) -> dict:
    """The folder `results` as it is, killed at change `kill_at` of the next run, recorded,
    resumed; whether the rows and final model equal `reference`."""

    run = attempt(job, results, eval_processes)
    killed = in_child(run, f"at=change n={kill_at}")
    # a forked evaluation process shares the killed job's lock until it notices its parent's
    # death (within half a second, tscl/foundation/lifetime.py); a run waits for a busy job the same way
    wait_until_one_is_free(results, [job.job_id], poll=0.02)
    if killed == KILLED_BEFORE_CHANGE_EXIT:
        record_crash(results, job.spec, job.experiments, f"killed before change {kill_at}")
    resumed = in_child(run, None)
    result = {"n": kill_at, "killed": killed == KILLED_BEFORE_CHANGE_EXIT, "resumed": resumed}
    result["identical"] = resumed == 0 and same(outcome(results, job.job_id), reference)
    if not result["identical"]:  # what the job's log says, for the test's message
        log = results / "jobs" / job.job_id / "log.txt"
        result["log"] = log.read_text()[-3000:] if log.exists() else ""
    return result


def second_kill_points(changes: list[str]) -> list[int]:
    """Where the first run dies before a second kill: inside its compaction, before the first
    table's first retired part is removed (the window that lost rows before)."""
    return [next(i for i, line in enumerate(changes, 1) if ".retired/" in line)]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("grid", type=Path)
    parser.add_argument("scale")
    parser.add_argument("--eval-processes", type=int, default=1)
    parser.add_argument("--points", default="all", help="all, or kill points as 1,5,9")
    parser.add_argument("--second-kill", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    # forked, not spawned: the job's evaluation processes start in milliseconds (they write
    # nothing to the store, so the kill points and what they leave are the same)
    EvalPool.start_method = "fork"
    (job,) = load_jobs(args.grid, args.scale)
    # in memory where there is a tmpfs: hundreds of runs' fsyncs cost nothing there, and what a
    # kill leaves in a folder does not depend on the filesystem
    shm = Path("/dev/shm")
    where = shm if shm.is_dir() and os.access(shm, os.W_OK) else None
    scratch = Path(tempfile.mkdtemp(prefix="tscl-crash-sweep-", dir=where))
    try:
        straight = scratch / "straight"
        # in this process, so that every child inherits its warm state (compiled kernels)
        os.environ[FAULT_VARIABLE] = f"at=change log={scratch / 'straight.log'}"
        assert run_job(job.spec, straight, job.experiments, None, args.eval_processes) == "done"
        os.environ.pop(FAULT_VARIABLE)
        changes = (scratch / "straight.log").read_text().splitlines()
        reference = outcome(straight, job.job_id)
        points = (
            range(1, len(changes) + 1)
            if args.points == "all"
            else [int(n) for n in args.points.split(",")]
        )
        report: dict = {"job": job.job_id, "changes": changes, "points": [], "second": []}
        for n in points:
            results = scratch / f"n{n}"
            report["points"].append(
                kill_then_resume(job, results, args.eval_processes, n, reference)
            )
            shutil.rmtree(results)
        if args.second_kill:
            for n in second_kill_points(changes):
                first = scratch / f"first{n}"
                in_child(attempt(job, first, args.eval_processes), f"at=change n={n}")
                wait_until_one_is_free(first, [job.job_id], poll=0.02)
                record_crash(first, job.spec, job.experiments, f"killed before change {n}")
                probe = scratch / "probe"
                shutil.copytree(first, probe)
                resume_changes = changes_of(job, probe, args.eval_processes, scratch / "r.log")
                shutil.rmtree(probe)
                for m in range(1, len(resume_changes) + 1):
                    second = scratch / "second"
                    shutil.copytree(first, second)
                    result = kill_then_resume(job, second, args.eval_processes, m, reference)
                    report["second"].append({"first": n, **result})
                    shutil.rmtree(second)
                shutil.rmtree(first)
        print(json.dumps(report))
    finally:
        shutil.rmtree(scratch, ignore_errors=True)


if __name__ == "__main__":
    main()
