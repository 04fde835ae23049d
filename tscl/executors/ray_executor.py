"""The Ray executor: the same jobs, each a Ray task running `run_job`, on a local Ray cluster or
an existing one (`--address ADDR` or `auto`).

Guarantees, and what gives them:
- A job never runs twice at the same time: `run_job` takes the job's flock in the results
  folder, which every worker must see (a shared POSIX filesystem; see docs/cluster.md).
- A killed worker's job is retried by Ray (`max_retries`) and resumes from its last checkpoint;
  the kernel released the dead worker's lock.
- Killing the driver ends its tasks (Ray kills the tasks of a dead driver); running the command
  again resumes every unfinished job from its checkpoint.
- Progress: the driver polls each unfinished job's row in the store (`job.parquet`, rewritten
  after every CMDP step), so the same progress display works with no channel back from workers.
"""

from __future__ import annotations

import json
import time
from collections.abc import Sequence
from pathlib import Path

from tscl.experiments.spec import JobSpec, PlannedJob
from tscl.foundation.errors import StoreUnwritable
from tscl.job.rows import DONE, FAILED
from tscl.job.runner import BUSY, DONE_ELSEWHERE
from tscl.job.store import JobStore
from tscl.planning.display import Reporter
from tscl.remote.location import Results, is_bucket_url, job_row_at, record_crash_at, run_job_at

# A worker that dies (killed, out of memory, node lost) is retried this many times.
MAX_RETRIES = 3


def _ray_job(spec_json: str, experiments: list[str], results: str, eval_processes: int) -> str:
    import torch

    torch.set_num_threads(1)
    spec = JobSpec.from_dict(json.loads(spec_json))
    # the job's reserved CPUs evaluate in parallel (tscl/rl/eval_shards.py)
    return run_job_at(results, spec, tuple(experiments), eval_processes=eval_processes)


class _ProgressPoller:
    """Reads the steps_done of unfinished jobs from their rows: in a folder when their file
    changed, in a bucket every BUCKET_POLL_S (one request per running job)."""

    BUCKET_POLL_S = 10.0

    def __init__(self, results: Results, jobs: Sequence[PlannedJob], reporter: Reporter):
        self.results, self.reporter = results, reporter
        self.jobs = {j.job_id: j for j in jobs}
        self.seen: dict[str, float] = {}
        self.last_bucket_poll = 0.0

    def poll(self, unfinished: set[str]) -> None:
        if is_bucket_url(self.results):
            if time.monotonic() - self.last_bucket_poll < self.BUCKET_POLL_S:
                return
            self.last_bucket_poll = time.monotonic()
        for job_id in unfinished:
            if not is_bucket_url(self.results):
                try:
                    mtime = JobStore(self.results, job_id).job_row_path.stat().st_mtime
                except FileNotFoundError:
                    continue
                if self.seen.get(job_id) == mtime:
                    continue
                self.seen[job_id] = mtime
            row = job_row_at(self.results, job_id)
            if row:
                self.reporter.progress(
                    job_id, row["steps_done"], self.jobs[job_id].spec.teacher_steps
                )


def task_options(job: PlannedJob) -> dict:
    """What Ray is asked for a job's task: the job's `resources` (memory in bytes, none when
    0), retries after a lost worker, never after an exception (the job records those)."""
    return {
        "num_cpus": job.resources.cpus,
        "num_gpus": job.resources.gpus,
        "memory": int(job.resources.memory_gb * 2**30) or None,
        "max_retries": MAX_RETRIES,
        "retry_exceptions": False,
        "name": f"tscl-job-{job.job_id}",
    }


class RayExecutor:
    """Ray tasks (tscl/executors/batch.py's Executor). `address` None starts a local cluster
    (with `num_cpus` CPUs, default all); "auto" or "HOST:PORT" joins a running one. The results
    folder must be the same path on every node."""

    def __init__(
        self,
        results: Results,
        reporter: Reporter,
        address: str | None = None,
        num_cpus: int | None = None,
        poll: float = 1.0,
    ):
        import ray

        self.results = results if is_bucket_url(results) else Path(results).resolve()
        self.reporter, self.poll = reporter, poll
        self.started_here = not ray.is_initialized()
        if self.started_here:
            ray.init(
                address=address,
                num_cpus=num_cpus if address is None else None,
                include_dashboard=False,
                log_to_driver=False,
                configure_logging=False,
            )
        self.remote = ray.remote(_ray_job)

    def run_batch(self, jobs: Sequence[PlannedJob]) -> dict[str, str]:
        """One task per job; {job id: "done", "failed" or BUSY (held by another run)}. A results
        folder that refuses writes ends the batch once its running tasks end (StoreUnwritable);
        an interrupt cancels them (they resume from their checkpoints next time)."""
        import ray

        poller = _ProgressPoller(self.results, jobs, self.reporter)
        references = {
            self.remote.options(**task_options(job)).remote(
                json.dumps(job.spec.to_dict()),
                list(job.experiments),
                str(self.results),
                job.evaluation_processes(max(1, int(job.resources.cpus))),
            ): job
            for job in jobs
        }
        pending = list(references)
        outcomes: dict[str, str] = {}
        unwritable: StoreUnwritable | None = None
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=len(pending), timeout=self.poll)
                for reference in ready:
                    job = references[reference]
                    try:
                        status = ray.get(reference)
                    except StoreUnwritable as error:  # Ray's error is also an instance of it
                        # the tasks still running end by themselves (done, or at this same
                        # fault) instead of being killed mid-write; the run ends after them
                        unwritable = unwritable or StoreUnwritable(error.path, error.reason)
                        outcomes[job.job_id] = FAILED
                        continue
                    except Exception as error:  # retries exhausted, or the task could not run
                        message = f"Ray task failed: {type(error).__name__}: {error}"
                        status = record_crash_at(self.results, job.spec, job.experiments, message)
                    outcomes[job.job_id] = DONE if status == DONE_ELSEWHERE else status
                    if status != BUSY:
                        self.reporter.finished(job.job_id, status)
                poller.poll({references[r].job_id for r in pending})
        except BaseException:
            # interrupted (tscl/foundation/interrupt.py) or failed: end this run's tasks on a
            # cluster that outlives the driver; they resume from their checkpoints next time
            for reference in pending:
                ray.cancel(reference, force=True)
            raise
        if unwritable is not None:
            raise unwritable
        return outcomes

    def close(self) -> None:
        import ray

        if self.started_here:
            ray.shutdown()
