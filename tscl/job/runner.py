"""Run one job into the store: resume from its checkpoint, record every CMDP step, compact.

The same function runs in a local worker process and in a Ray task (tscl/executors/).
"""

from __future__ import annotations

import logging
import os
import socket
import traceback
from collections.abc import Callable
from pathlib import Path

from tscl.experiments.spec import JobSpec
from tscl.foundation.errors import StoreLost, StoreUnwritable, is_unwritable
from tscl.foundation.fault_injection import fault_point, keep_checkpoint, watch_changes
from tscl.job import loop as curriculum
from tscl.job.rows import DONE, FAILED, RUNNING, JobRowBuilder, as_dicts, final_rows, step_rows
from tscl.job.store import JobStore
from tscl.rl.eval_shards import EvalPool
from tscl.rl.networks import ActorCritic

# (job_id, steps done, steps total)
ProgressCallback = Callable[[str, int, int], None]
# Called after each write of the job row (each CMDP step's, the done or failed row): where the
# store is a scratch copy of object storage, this is where it is uploaded (tscl/remote/).
CommitCallback = Callable[[], None]

BUSY = "busy"  # another process holds the job (never a status in the store)
# Done by another run on the same folder (found done once its lock was free): an executor
# reports it as that, and counts it as done (never a status in the store).
DONE_ELSEWHERE = "done elsewhere"


def record_crash(
    results: Path | str, spec: JobSpec, experiments: tuple[str, ...], message: str
) -> str:
    """Record as failed a job whose process died without recording anything (a killed worker, a
    lost Ray task), at the steps its last row says were done; an executor calls this. Returns
    the job's status: FAILED, or DONE where it died after its done row (while dropping its
    resume files, which `tscl prune` finishes), which stays."""
    store = JobStore(results, spec.job_id)
    previous = store.job_row()
    if previous and previous["status"] == DONE:
        return DONE
    steps = previous["steps_done"] if previous else 0
    row = JobRowBuilder(spec, experiments, previous).make(FAILED, steps, message[:2000])
    store.write_job_row(row)
    return FAILED


def finished_models(
    results: Path | str, spec: JobSpec
) -> tuple[ActorCritic, ActorCritic | None] | None:
    """A finished job's final student and, with reward shaping, its frozen v_prev, as networks;
    None when the job is not done or kept no models (what run_job saves, read back)."""
    store = JobStore(results, spec.job_id)
    if (store.job_row() or {}).get("status") != DONE:
        return None
    saved = store.load_final()
    return None if saved is None else curriculum.load_final_models(spec, saved)


class _QuietFileHandler(logging.FileHandler):
    """The job's log, best effort: a line the disk refuses (full, read-only) is dropped instead
    of printing logging's traceback; the store's own writes report the disk's condition."""

    def handleError(self, record: logging.LogRecord) -> None:  # noqa: N802  (logging's name)
        pass


def _job_logger(store: JobStore) -> logging.Logger:
    logger = logging.getLogger(f"tscl.job.{store.job_id}")
    logger.setLevel(logging.INFO)
    logger.propagate = False
    for handler in list(logger.handlers):
        logger.removeHandler(handler)
        handler.close()
    handler = _QuietFileHandler(store.dir / "log.txt")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    logger.addHandler(handler)
    return logger


def run_job(
    spec: JobSpec,
    results: Path | str,
    experiments: tuple[str, ...] = ("",),
    progress: ProgressCallback | None = None,
    eval_processes: int = 1,
    on_commit: CommitCallback | None = None,
) -> str:
    """Run (or resume) `spec` into the store at `results`. Returns "done", "failed", "busy"
    (another process holds the job's lock) or "done elsewhere" (it was done when this process
    took its lock: another run finished it). A failure is recorded, never raised, except a
    results folder that refuses writes (full, read-only, no permission): that raises
    StoreUnwritable, records nothing (it could not) and leaves the job resumable.
    `eval_processes`: cores to spread each evaluation over (the rows do not depend on it).
    `on_commit`: called after each job row is written; what it raises ends the job unrecorded
    (it is the store's own condition: a lost lease, an unreachable bucket)."""
    store = JobStore(results, spec.job_id)
    watch_changes(store.dir, spec.job_id)  # the crash tests' kill points (a no-op otherwise)
    try:
        return _run_locked(
            store, spec, experiments, progress, eval_processes, on_commit or (lambda: None)
        )
    except OSError as error:
        if _is_the_stores(error, store):
            raise StoreUnwritable.from_os_error(error, store.dir) from None
        raise


def _is_the_stores(error: BaseException, store: JobStore) -> bool:
    """A write the results folder refused: an unwritable errno on a path in the job's folder,
    or on none (a failed write to an open file names no path)."""
    if not is_unwritable(error):
        return False
    filename = getattr(error, "filename", None)
    if filename is None:
        return True
    return Path(os.path.abspath(os.fsdecode(filename))).is_relative_to(store.dir.absolute())


def _run_locked(
    store: JobStore,
    spec: JobSpec,
    experiments: tuple[str, ...],
    progress: ProgressCallback | None,
    eval_processes: int,
    on_commit: CommitCallback,
) -> str:
    with store.lock() as acquired:
        if not acquired:
            return BUSY
        previous = store.job_row()
        if previous and previous["status"] == DONE:
            return DONE_ELSEWHERE
        store.remove_temporary_files()
        store.write_spec(spec.canonical_json())
        log = _job_logger(store)
        row = JobRowBuilder(spec, experiments, previous)
        steps_done = 0
        pool: EvalPool | None = None
        try:
            pool = EvalPool(eval_processes)
            saved = store.load_checkpoint()
            state = (
                curriculum.load_state(spec, saved, store.dir)
                if saved
                else curriculum.initial_state(spec, store.dir)
            )
            steps_done = state.step
            if saved is None:  # from step 0: nothing of an earlier attempt may survive
                store.remove_rows()
            store.drop_parts_from(state.step)
            store.write_job_row(row.make(RUNNING, state.step))
            on_commit()
            log.info(
                "%s job %s at CMDP step %d/%d (pid %d on %s)",
                "resuming" if saved else "starting",
                spec.job_id,
                state.step,
                spec.teacher_steps,
                os.getpid(),
                socket.gethostname(),
            )
            if progress:
                progress(spec.job_id, state.step, spec.teacher_steps)
            log.info("evaluating on %d process(es)", eval_processes)
            for _, record in curriculum.run(spec, state, pool=pool):
                for table, rows in step_rows(spec.job_id, record).items():
                    if rows:
                        store.write_part(table, record.step, as_dicts(rows))
                fault_point("parts", spec.job_id, record.step)
                store.save_checkpoint(curriculum.state_dict(state))
                fault_point("checkpoint", spec.job_id, record.step)
                steps_done = state.step
                store.write_job_row(row.make(RUNNING, state.step))
                on_commit()
                log.info(
                    "step %d task=%s total_student_steps=%d teacher_reward=%s entropy=%.3f",
                    record.step, record.task, record.total_student_steps, record.teacher_reward,
                    record.train.entropy,
                )  # fmt: skip
                if progress:
                    progress(spec.job_id, state.step, spec.teacher_steps)
            final = final_rows(spec.job_id, curriculum.final_evaluation(state, spec, pool))
            if final:
                store.write_part("final", spec.teacher_steps, as_dicts(final))
            store.compact()
            store.save_final(curriculum.final_models(state))
            store.write_job_row(row.make(DONE, spec.teacher_steps))
            on_commit()
            if not keep_checkpoint():
                store.drop_resume_files()  # killed before this: `tscl prune` finishes it
            log.info("done in %.1f s", row.make(DONE, 0)["wall_s"])
            return DONE
        except Exception as error:  # recorded as the job's failure; the other jobs go on
            if _is_the_stores(error, store) or isinstance(error, (StoreUnwritable, StoreLost)):
                raise  # not the job's failure, and nothing could record it (run_job)
            message = f"{type(error).__name__}: {error}"
            log.error("failed: %s\n%s", message, traceback.format_exc())
            store.write_job_row(row.make(FAILED, steps_done, message))
            on_commit()
            return FAILED
        finally:
            if pool is not None:
                pool.close()
