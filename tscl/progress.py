"""Progress of a grid run on stderr: a Rich display on a terminal, plain lines otherwise.

Both count CMDP steps across all jobs (the ETA assumes the remaining steps cost what the steps
so far did) and jobs by outcome (done, running, failed).
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from typing import Protocol

from rich.console import Console
from rich.progress import (
    BarColumn,
    MofNCompleteColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
    TimeRemainingColumn,
)

from tscl.dsl import PlannedJob


class Reporter(Protocol):
    def progress(self, job_id: str, done: int, total: int) -> None: ...

    def finished(self, job_id: str, status: str) -> None: ...

    def close(self) -> None: ...


class _Counts:
    def __init__(self, jobs: Sequence[PlannedJob], steps_done: dict[str, int]):
        self.jobs = {j.job_id: j for j in jobs}
        self.total_steps = sum(j.spec.teacher_steps for j in jobs)
        self.steps = dict(steps_done)
        self.initial_steps = sum(self.steps.values())
        self.running: set[str] = set()
        self.outcomes: dict[str, str] = {}
        self.start = time.monotonic()

    def update(self, job_id: str, done: int) -> None:
        self.running.add(job_id)
        self.steps[job_id] = done

    def finish(self, job_id: str, status: str) -> None:
        self.running.discard(job_id)
        self.outcomes[job_id] = status
        if status == "done":
            self.steps[job_id] = self.jobs[job_id].spec.teacher_steps

    @property
    def done_steps(self) -> int:
        return sum(self.steps.values())

    def summary(self) -> str:
        done = sum(s == "done" for s in self.outcomes.values())
        failed = sum(s == "failed" for s in self.outcomes.values())
        return f"jobs {done}/{len(self.jobs)} done, {len(self.running)} running, {failed} failed"

    def eta_seconds(self) -> float | None:
        advanced = self.done_steps - self.initial_steps
        if advanced <= 0:
            return None
        rate = advanced / (time.monotonic() - self.start)
        return (self.total_steps - self.done_steps) / rate


class RichReporter:
    def __init__(self, jobs: Sequence[PlannedJob], steps_done: dict[str, int], console: Console):
        self.counts = _Counts(jobs, steps_done)
        self.display = Progress(
            TextColumn("{task.description}"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("CMDP steps"),
            TimeElapsedColumn(),
            TextColumn("ETA"),
            TimeRemainingColumn(),
            console=console,
        )
        self.task = self.display.add_task(
            self.counts.summary(), total=self.counts.total_steps, completed=self.counts.done_steps
        )
        self.display.start()

    def _refresh(self) -> None:
        self.display.update(
            self.task, completed=self.counts.done_steps, description=self.counts.summary()
        )

    def progress(self, job_id: str, done: int, total: int) -> None:
        self.counts.update(job_id, done)
        self._refresh()

    def finished(self, job_id: str, status: str) -> None:
        self.counts.finish(job_id, status)
        if status == "failed":
            self.display.console.print(f"[red]failed[/red] {_describe(self.counts.jobs[job_id])}")
        self._refresh()

    def close(self) -> None:
        self.display.stop()


class PlainReporter:
    """For logs and CI: a line per finished job and a status line every `interval` seconds."""

    def __init__(
        self,
        jobs: Sequence[PlannedJob],
        steps_done: dict[str, int],
        stream=None,
        interval: float = 30.0,
    ):
        self.counts = _Counts(jobs, steps_done)
        self.stream = stream or sys.stderr
        self.interval = interval
        self.last = time.monotonic()

    def _line(self, text: str) -> None:
        print(text, file=self.stream, flush=True)

    def _status(self) -> str:
        eta = self.counts.eta_seconds()
        eta_text = "ETA unknown" if eta is None else f"ETA {_duration(eta)}"
        return f"{self.counts.summary()}; CMDP steps {self.counts.done_steps}/{self.counts.total_steps}; {eta_text}"

    def progress(self, job_id: str, done: int, total: int) -> None:
        self.counts.update(job_id, done)
        if time.monotonic() - self.last >= self.interval:
            self.last = time.monotonic()
            self._line(self._status())

    def finished(self, job_id: str, status: str) -> None:
        self.counts.finish(job_id, status)
        self._line(f"{status:6} {_describe(self.counts.jobs[job_id])}  [{self._status()}]")

    def close(self) -> None:
        pass


def _describe(job: PlannedJob) -> str:
    spec = job.spec
    return f"{job.job_id} {job.experiment} teacher={spec.teacher} task={spec.task} seed={spec.seed}"


def _duration(seconds: float) -> str:
    seconds = int(seconds)
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"


def make_reporter(jobs: Sequence[PlannedJob], steps_done: dict[str, int]) -> Reporter:
    console = Console(stderr=True)
    if console.is_terminal:
        return RichReporter(jobs, steps_done, console)
    return PlainReporter(jobs, steps_done)
