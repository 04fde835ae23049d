"""The local executor: N worker processes on this machine, one torch thread each.

Workers are long-lived (torch is imported once per worker, not once per job) and take jobs from
a queue. Each reports back on a pipe of its own, written synchronously: a worker killed at any
moment loses none of the events it sent before and cannot leave a lock of a shared queue held
(a `multiprocessing.Queue` writes from a feeder thread, so a SIGKILL right after "job done"
could drop that event or deadlock the other workers). A job's failure is recorded by the job
itself (tscl/runner.py); a worker that dies outright (a segfault, the OOM killer) is noticed
here, its job recorded as failed, and a new worker takes its place, so one crash never stops the
other jobs. A worker exits when the `tscl run` process that started it dies (even by SIGKILL),
leaving its job to be resumed from the last checkpoint by the next `tscl run`.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
from collections.abc import Sequence
from multiprocessing.connection import Connection, wait
from pathlib import Path

from tscl.fault_injection import fault_point
from tscl.interrupt import exit_on_sigterm, sigint_ignored
from tscl.lifetime import exit_with_parent
from tscl.progress import Reporter
from tscl.rows import FAILED
from tscl.runner import BUSY, record_crash, run_job
from tscl.spec import JobSpec, PlannedJob
from tscl.store import wait_until_one_is_free

_THREAD_VARIABLES = ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS")


def _worker(
    worker_id: int, jobs: mp.Queue, events: Connection, results: str, parent_pid: int
) -> None:
    exit_with_parent(parent_pid)
    import torch

    torch.set_num_threads(1)

    def report(job_id: str, done: int, total: int) -> None:
        events.send(("progress", worker_id, job_id, done, total))

    with exit_on_sigterm():
        while (item := jobs.get()) is not None:
            spec_json, experiments, eval_processes = item
            spec = JobSpec.from_dict(json.loads(spec_json))
            fault_point("taken", spec.job_id)
            events.send(("take", worker_id, spec.job_id))
            status = run_job(spec, results, tuple(experiments), report, eval_processes)
            events.send(("end", worker_id, spec.job_id, status))


def eval_processes(job: PlannedJob, workers: int) -> int:
    """The cores a job's evaluations use: its `resources.cpus`, or its share of this machine's
    cores when that is more (`--jobs 1` on an idle machine evaluates on every core), within
    its `resources.eval_processes` and `memory_gb` (PlannedJob.evaluation_processes)."""
    cores = os.cpu_count() or 1
    offered = max(1, min(cores, max(int(job.resources.cpus), cores // max(workers, 1))))
    return min(cores, job.evaluation_processes(offered))


def _run_batch(
    jobs: Sequence[PlannedJob], results: Path, workers: int, reporter: Reporter
) -> dict[str, str]:
    for variable in _THREAD_VARIABLES:  # inherited by the spawned workers
        os.environ.setdefault(variable, "1")
    context = mp.get_context("spawn")
    job_queue: mp.Queue = context.Queue()
    readers: dict[int, Connection] = {}  # each worker's event pipe
    by_id = {j.job_id: j for j in jobs}
    running = min(workers, len(jobs))
    for job in jobs:
        processes = eval_processes(job, running)
        job_queue.put((job.spec.canonical_json(), list(job.experiments), processes))

    def start(worker_id: int) -> mp.Process:
        job_queue.put(None)  # one stop signal per worker
        reader, writer = context.Pipe(duplex=False)
        process = context.Process(
            target=_worker,
            args=(worker_id, job_queue, writer, str(results), os.getpid()),
            # not a daemon: a job may start its own evaluation processes (tscl/rl/eval_shards.py);
            # exit_with_parent still ends a worker whose parent died
            daemon=False,
        )
        with (
            sigint_ignored()
        ):  # Ctrl-C is for `tscl run`, which ends the workers (tscl/interrupt.py)
            process.start()
        writer.close()  # the worker's copy is its own: its death closes the pipe
        readers[worker_id] = reader
        return process

    def receive(worker_id: int) -> bool:
        """Handle one event from the worker's pipe; False once the pipe is closed."""
        try:
            handle(readers[worker_id].recv())
            return True
        except (EOFError, OSError):
            readers.pop(worker_id).close()
            return False

    processes = {i: start(i) for i in range(running)}
    current: dict[int, str] = {}
    outcomes: dict[str, str] = {}

    def handle(event: tuple) -> None:
        kind, worker_id, job_id = event[:3]
        if kind == "take":
            current[worker_id] = job_id
        elif kind == "progress":
            reporter.progress(job_id, event[3], event[4])
        elif kind == "end":
            current.pop(worker_id, None)
            outcomes[job_id] = event[3]
            if event[3] != BUSY:
                reporter.finished(job_id, event[3])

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
                job_id = current.pop(worker_id, None)
                if job_id is not None and job_id not in outcomes:
                    message = f"worker process died with exit code {process.exitcode}"
                    job = by_id[job_id]
                    record_crash(results, job.spec, job.experiments, message)
                    outcomes[job_id] = FAILED
                    reporter.finished(job_id, FAILED)
                if process.exitcode != 0 and len(outcomes) < len(jobs):
                    processes[worker_id] = start(worker_id)
            if not processes and len(outcomes) < len(jobs):
                for job_id in by_id.keys() - outcomes.keys():  # taken by a worker that died at once
                    outcomes[job_id] = FAILED
                    job = by_id[job_id]
                    message = "lost: its worker died before starting it"
                    record_crash(results, job.spec, job.experiments, message)
                    reporter.finished(job_id, FAILED)
        finished = True
    finally:
        # On an interrupt (tscl/interrupt.py) or any error: end the workers (their evaluation
        # shards follow them, tscl/lifetime.py) and do not wait for jobs still in the queue's
        # pipe, which would block the exit (the queue's feeder thread joins at exit). When every
        # job is done, the workers are taking their stop signals: let them exit by themselves.
        job_queue.cancel_join_thread()
        for reader in readers.values():
            reader.close()
        for process in processes.values():
            if finished:
                process.join(timeout=10)
            if process.is_alive():
                process.terminate()
        for process in processes.values():
            process.join(timeout=5)
            if process.is_alive():
                process.kill()
                process.join()
    return outcomes


def run_local(
    jobs: Sequence[PlannedJob],
    results: Path | str,
    workers: int,
    reporter: Reporter,
    poll: float = 2.0,
) -> dict[str, str]:
    """Run `jobs` with `workers` processes; returns {job_id: "done" | "failed"}.

    Jobs that another `tscl run` process holds ("busy") are waited for and then taken again:
    they are done by then, or resumed here if that process died.
    """
    results = Path(results)
    outcomes: dict[str, str] = {}
    todo = list(jobs)
    while todo:
        batch = _run_batch(todo, results, workers, reporter)
        outcomes.update(batch)
        todo = [j for j in todo if batch.get(j.job_id) == BUSY]
        wait_until_one_is_free(results, [j.job_id for j in todo], poll)
    return outcomes
