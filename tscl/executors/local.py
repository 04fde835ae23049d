"""The local executor: N worker processes on this machine, one torch thread each.

Workers are long-lived (torch is imported once per worker, not once per job). The `tscl run`
process hands each worker its next job over a pipe of its own when the worker has finished the
last one, and each worker reports back on a second pipe, both written synchronously: a worker
killed at any moment loses none of the events it sent before, and the run always knows which
job each worker holds (no `multiprocessing.Queue`, whose feeder thread can drop an event at a
SIGKILL; docs/design.md, "Measured facts"). A job's failure is recorded by the job
itself (tscl/job/runner.py); a worker that dies outright (a segfault, the OOM killer) is noticed
here, its job recorded as failed, and a new worker takes its place, so one crash never stops the
other jobs. A worker exits when the `tscl run` process that started it dies (even by SIGKILL),
leaving its job to be resumed from the last checkpoint by the next `tscl run`.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import time
from collections import deque
from collections.abc import Sequence
from multiprocessing.connection import Connection, wait

from tscl.experiments.spec import JobSpec, PlannedJob
from tscl.foundation.cpus import usable_cpus
from tscl.foundation.errors import StoreUnwritable, is_unwritable
from tscl.foundation.fault_injection import fault_point
from tscl.foundation.interrupt import exit_on_sigterm, sigint_ignored
from tscl.foundation.lifetime import exit_with_parent
from tscl.job.rows import DONE, FAILED
from tscl.job.runner import BUSY, DONE_ELSEWHERE
from tscl.planning.display import Reporter
from tscl.remote.location import Results, record_crash_at, run_job_at

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")
# How long terminated workers have, all together, to exit by themselves before SIGKILL: a worker
# that numba is compiling for waits for the compilation to end (tscl/foundation/interrupt.py), which on a
# busy machine can take longer than a Ctrl-C should.
_EXIT_GRACE_S = 5.0

# What a worker receives for one job: the spec's JSON, the experiments that declare the job,
# and the processes its evaluations use.
WorkItem = tuple[str, list[str], int]


def _next_job(jobs: Connection) -> WorkItem | None:
    """The worker's next job; None when told to stop or when the run's end of the pipe closed."""
    try:
        return jobs.recv()
    except EOFError:
        return None


def _worker(
    worker_id: int, jobs: Connection, events: Connection, results: str, parent_pid: int
) -> None:
    exit_with_parent(parent_pid)
    import torch

    torch.set_num_threads(1)

    def report(job_id: str, done: int, total: int) -> None:
        events.send(("progress", worker_id, job_id, done, total))

    with exit_on_sigterm():
        while (item := _next_job(jobs)) is not None:
            spec_json, experiments, eval_processes = item
            spec = JobSpec.from_dict(json.loads(spec_json))
            fault_point("taken", spec.job_id)
            events.send(("take", worker_id, spec.job_id))
            try:
                status = run_job_at(results, spec, tuple(experiments), report, eval_processes)
            except StoreUnwritable as error:  # the run stops: every job would hit the same
                events.send(("unwritable", worker_id, spec.job_id, error))
                continue
            events.send(("end", worker_id, spec.job_id, status))


def eval_processes(job: PlannedJob, workers: int) -> int:
    """The cores a job's evaluations use: its `resources.cpus`, or its share of this machine's
    cores when that is more (`--jobs 1` on an idle machine evaluates on every core), within
    its `resources.eval_processes` and `memory_gb` (PlannedJob.evaluation_processes)."""
    cores = usable_cpus()
    offered = max(1, min(cores, max(int(job.resources.cpus), cores // max(workers, 1))))
    return min(cores, job.evaluation_processes(offered))


def _run_batch(
    jobs: Sequence[PlannedJob], results: Results, workers: int, reporter: Reporter
) -> dict[str, str]:
    for variable in _THREAD_VARIABLES:  # inherited by the spawned workers
        os.environ.setdefault(variable, "1")
    context = mp.get_context("spawn")
    by_id = {j.job_id: j for j in jobs}
    running = min(workers, len(jobs))
    pending: deque[tuple[str, WorkItem]] = deque(
        (
            job.job_id,
            (json.dumps(job.spec.to_dict()), list(job.experiments), eval_processes(job, running)),
        )
        for job in jobs
    )
    senders: dict[int, Connection] = {}  # each worker's job pipe
    readers: dict[int, Connection] = {}  # each worker's event pipe
    given: dict[int, str] = {}  # the job each worker holds
    taken: set[str] = set()  # jobs whose worker said it started them
    outcomes: dict[str, str] = {}
    unwritable: list[StoreUnwritable] = []  # the results folder refused a write

    def start(worker_id: int) -> mp.Process:
        job_reader, job_writer = context.Pipe(duplex=False)
        event_reader, event_writer = context.Pipe(duplex=False)
        process = context.Process(
            target=_worker,
            args=(worker_id, job_reader, event_writer, str(results), os.getpid()),
            # not a daemon: a job may start its own evaluation processes (tscl/rl/eval_shards.py);
            # exit_with_parent still ends a worker whose parent died
            daemon=False,
        )
        with (
            sigint_ignored()
        ):  # Ctrl-C is for `tscl run`, which ends the workers (tscl/foundation/interrupt.py)
            process.start()
        job_reader.close()  # the worker's copies are its own: its death closes the pipes
        event_writer.close()
        senders[worker_id] = job_writer
        readers[worker_id] = event_reader
        give_next(worker_id)
        return process

    def give_next(worker_id: int) -> None:
        """Send the worker its next job, or its stop signal (None) when none is left."""
        item = pending.popleft() if pending else None
        try:
            senders[worker_id].send(None if item is None else item[1])
        except OSError:  # the worker is gone; the loop below notices it
            if item is not None:
                pending.appendleft(item)
            return
        if item is not None:
            given[worker_id] = item[0]

    def receive(worker_id: int) -> bool:
        """Handle one event from the worker's pipe; False once the pipe is closed."""
        try:
            handle(readers[worker_id].recv())
            return True
        except (EOFError, OSError):
            readers.pop(worker_id).close()
            return False

    def handle(event: tuple) -> None:
        kind, worker_id, job_id = event[:3]
        if kind == "take":
            taken.add(job_id)
        elif kind == "progress":
            reporter.progress(job_id, event[3], event[4])
        elif kind == "end":
            given.pop(worker_id, None)
            outcomes[job_id] = DONE if event[3] == DONE_ELSEWHERE else event[3]
            if event[3] != BUSY:
                reporter.finished(job_id, event[3])  # "done elsewhere" said as such
            give_next(worker_id)
        elif kind == "unwritable":  # no new job starts; those running end by themselves
            given.pop(worker_id, None)
            unwritable.append(event[3])
            outcomes[job_id] = FAILED
            while pending:
                outcomes[pending.popleft()[0]] = FAILED
            give_next(worker_id)

    processes = {i: start(i) for i in range(running)}
    finished = False
    try:
        while len(outcomes) < len(jobs):
            ready = wait(list(readers.values()), timeout=0.2)
            for worker_id, reader in list(readers.items()):
                if reader in ready:
                    receive(worker_id)
            if ready:
                continue
            for worker_id, process in list(processes.items()):
                if process.is_alive():
                    continue
                while worker_id in readers and receive(worker_id):
                    pass  # every event the dead worker sent, up to its pipe's end
                del processes[worker_id]
                senders.pop(worker_id).close()
                job_id = given.pop(worker_id, None)
                if job_id is not None and job_id not in outcomes:
                    message = (
                        f"worker process died with exit code {process.exitcode}"
                        if job_id in taken
                        else "lost: its worker died before starting it"
                    )
                    job = by_id[job_id]
                    try:
                        status = record_crash_at(
                            results, job.spec, job.experiments, message, process.pid
                        )
                    except OSError as error:
                        if not is_unwritable(error):
                            raise
                        raise StoreUnwritable.from_os_error(error, results) from None
                    outcomes[job_id] = status  # DONE where it died after its done row
                    reporter.finished(job_id, status)
                if pending:  # every start hands out a job, so crashing workers use them up
                    processes[worker_id] = start(worker_id)
        finished = True
    finally:
        # On an interrupt (tscl/foundation/interrupt.py) or any error: end the workers (their evaluation
        # shards follow them, tscl/foundation/lifetime.py). When every job is done, the workers have their
        # stop signals: let them exit by themselves.
        for connection in (*senders.values(), *readers.values()):
            connection.close()
        end_workers(list(processes.values()), finished)
    if unwritable:
        raise unwritable[0]
    return outcomes


def end_workers(
    processes: Sequence[mp.process.BaseProcess], finished: bool, grace: float = _EXIT_GRACE_S
) -> None:
    """Workers that finished every job get 10 s to exit by themselves; then each one still
    alive gets SIGTERM, and those alive `grace` seconds later (one grace for all of them, not
    one each) SIGKILL."""
    for process in processes:
        if finished:
            process.join(timeout=10)
        if process.is_alive():
            process.terminate()
    deadline = time.monotonic() + grace
    for process in processes:
        process.join(timeout=max(0.0, deadline - time.monotonic()))
    for process in processes:
        if process.is_alive():
            process.kill()
            process.join()


class LocalExecutor:
    """`workers` processes on this machine (tscl/executors/batch.py's Executor): each batch
    starts its workers, hands them the jobs and ends them."""

    def __init__(self, results: Results, reporter: Reporter, workers: int):
        self.results, self.reporter, self.workers = results, reporter, workers

    def run_batch(self, jobs: Sequence[PlannedJob]) -> dict[str, str]:
        return _run_batch(list(jobs), self.results, self.workers, self.reporter)

    def close(self) -> None:
        pass
