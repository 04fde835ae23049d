"""Progress of a grid run on stderr: a Rich display on a terminal, plain lines otherwise.

Both count CMDP steps across all jobs and jobs by outcome (done, running, failed). The ETA is
the cost model's remaining core-seconds (tscl/planning/cost.py) scaled by this run's own pace: the wall
time so far over the modelled cost of the steps this process ran (a resumed job's steps from
before its checkpoint are no progress of this run), shrunk toward the model's own pace by
PRIOR_CORE_SECONDS of modelled work (before the first step, the modelled cost shared by the
workers). Where no job left has a modelled cost (a suite of one's own), the
pace of the CMDP steps this process ran.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

from rich.console import Console
from rich.progress import (
    BarColumn,
    Progress,
    TextColumn,
    TimeElapsedColumn,
)

from tscl.experiments.spec import LABEL_KEYS, PlannedJob, differing_keys, job_labels
from tscl.job.runner import DONE_ELSEWHERE
from tscl.planning.cost import job_core_seconds

# How much modelled work the ETA's pace trusts the cost model for before this run's own pace
# takes over (tscl/planning/cost.py's core-seconds): a minute of a thesis job's CMDP steps.
PRIOR_CORE_SECONDS = 60.0

# The terminal width from which the live display draws a bar (below, the numbers alone fit 80
# columns for grids of thousands of jobs).
WIDE_TERMINAL = 100


class Reporter(Protocol):
    def progress(self, job_id: str, done: int, total: int) -> None: ...

    def finished(self, job_id: str, status: str) -> None: ...

    def close(self) -> None: ...


class _Counts:
    def __init__(
        self,
        jobs: Sequence[PlannedJob],
        steps_done: dict[str, int],
        workers: int = 1,
        results: Path | None = None,
    ):
        self.jobs = {j.job_id: j for j in jobs}
        self.results = results  # where finished jobs' rows are read for their done line
        self.workers = max(1, min(workers, len(jobs)))
        self.total_steps = sum(j.spec.teacher_steps for j in jobs)
        self.steps = dict(steps_done)
        self.initial_steps = sum(self.steps.values())
        # each job's step count when this process began running it: its first report is the
        # first step it ran here (a resumed job's checkpoint may lie before the store's rows)
        self.base: dict[str, int] = {}
        self.running: set[str] = set()
        self.outcomes: dict[str, str] = {}
        self.start = time.monotonic()
        self.varying = set(differing_keys([j.spec for j in jobs], LABEL_KEYS))
        self._label_counts: dict[str, int] | None = None  # how many jobs each label reads for
        self.elsewhere: set[str] = set()  # done jobs another run finished

    def remaining_cost(self) -> float:
        """Modelled core-seconds left (jobs of unknown cost count as none)."""
        return sum(
            job_core_seconds(job.spec, self.steps.get(job_id, 0)) or 0.0
            for job_id, job in self.jobs.items()
            if self.outcomes.get(job_id) not in ("done", "failed")
        )

    def _shown_labels(self, job_id: str) -> str:
        values = job_labels(self.jobs[job_id])
        shown = [key for key in values if key in self.varying] or [
            key for key in ("teacher", "task", "seed") if key in values
        ]
        return " ".join(f"{key}={values[key]}" for key in shown)

    def describe(self, job_id: str) -> str:
        """The job's id and the parameters that tell it apart from the other jobs of this run
        (not its first experiment's name or default task, which may say nothing about it); for
        jobs whose parameters read the same (they differ in a key the labels leave out), their
        experiment as well."""
        if self._label_counts is None:
            self._label_counts = {}
            for other in self.jobs:
                shown = self._shown_labels(other)
                self._label_counts[shown] = self._label_counts.get(shown, 0) + 1
        shown = self._shown_labels(job_id)
        if self._label_counts[shown] > 1:
            shown = f"experiment={self.jobs[job_id].experiments[0]} {shown}"
        return " ".join(part for part in (job_id, shown) if part)

    def done_line(self, job_id: str, status: str) -> str:
        """'done   <id> <labels>[: notes]', or 'done   <id> <labels> (another run on this
        folder finished it)': what this run did, not only the job's state."""
        if status == DONE_ELSEWHERE:
            return f"done   {self.describe(job_id)} (another run on this folder finished it)"
        note = self.collapse_note(job_id, status)
        return f"{status:6} {self.describe(job_id)}" + (f": {note}" if note else "")

    def collapse_note(self, job_id: str, status: str) -> str:
        """For a done job whose teacher stayed on one task for COLLAPSE_STEPS steps or more,
        where and how long, and whether a learned teacher stopped learning (tscl/planning/collapse.py);
        "" otherwise or without a results folder."""
        if status != "done":
            return ""
        from tscl.rl.config import rounding_note, trained_steps

        spec = self.jobs[job_id].spec
        notes = []
        # the plan's rule (more than a few percent): the thesis's 10,000 (10,240) says nothing
        if rounding_note(spec.student_steps, spec.student):
            trained = trained_steps(spec.student_steps, spec.student)
            notes.append(
                f"trained {trained:,} student steps per CMDP step ({spec.student_steps:,} written)"
            )
        if self.results is not None:
            from tscl.planning.collapse import teacher_notes

            notes += teacher_notes(self.results, self.jobs[job_id])
        return "; ".join(notes)

    def update(self, job_id: str, done: int) -> None:
        self.running.add(job_id)
        self.base.setdefault(job_id, done - 1)
        self.steps[job_id] = done

    def finish(self, job_id: str, status: str) -> None:
        self.running.discard(job_id)
        if status == DONE_ELSEWHERE:  # done, by another run on the same folder
            self.elsewhere.add(job_id)
            status = "done"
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

    def advanced_cost(self) -> float:
        """Modelled core-seconds of the steps this process ran."""
        advanced = 0.0
        for job_id, base in self.base.items():
            spec = self.jobs[job_id].spec
            before, now = job_core_seconds(spec, base), job_core_seconds(spec, self.steps[job_id])
            advanced += (before or 0.0) - (now or 0.0)
        return advanced

    def eta_seconds(self) -> float | None:
        remaining = self.remaining_cost()
        if not remaining:
            return self._eta_from_steps()
        # wall seconds per modelled core-second: this run's, shrunk toward the model's own
        # (1 / workers) by PRIOR_CORE_SECONDS of modelled work, so that the first steps, which
        # also pay the workers' start (a few seconds each), do not make a one-minute run read
        # as a quarter of an hour
        elapsed = time.monotonic() - self.start
        pace = (elapsed + PRIOR_CORE_SECONDS / self.workers) / (
            self.advanced_cost() + PRIOR_CORE_SECONDS
        )
        return remaining * pace

    def _eta_from_steps(self) -> float | None:
        """Without a cost model for any job left (a suite of one's own): the pace of the CMDP
        steps this process ran, over the steps left (None before the first)."""
        advanced = sum(self.steps[job_id] - base for job_id, base in self.base.items())
        left = sum(
            job.spec.teacher_steps - self.steps.get(job_id, 0)
            for job_id, job in self.jobs.items()
            if self.outcomes.get(job_id) not in ("done", "failed")
        )
        if left <= 0:
            return 0.0  # nothing left to run
        if advanced <= 0:
            return None
        return left * (time.monotonic() - self.start) / advanced


class RichReporter:
    def __init__(
        self,
        jobs: Sequence[PlannedJob],
        steps_done: dict[str, int],
        console: Console,
        workers: int = 1,
        results: Path | None = None,
    ):
        self.counts = _Counts(jobs, steps_done, workers, results)
        # On a narrow terminal the bar goes: with it, an 80-column line cut the step count and
        # the elapsed time short ("620/…", "0:00:…"); the numbers say everything it says.
        wide = console.width >= WIDE_TERMINAL
        self.display = Progress(
            TextColumn("{task.description}"),
            *([BarColumn(bar_width=None)] if wide else []),
            TextColumn("{task.completed}/{task.total} " + ("CMDP steps" if wide else "steps")),
            TimeElapsedColumn(),
            TextColumn("ETA {task.fields[eta]}"),
            console=console,
        )
        self.task = self.display.add_task(
            self.counts.summary(),
            total=self.counts.total_steps,
            completed=self.counts.done_steps,
            eta=self._eta(),
        )
        self.display.start()

    def _eta(self) -> str:
        eta = self.counts.eta_seconds()
        return "unknown" if eta is None else _duration(eta)

    def _refresh(self) -> None:
        self.display.update(
            self.task,
            completed=self.counts.done_steps,
            description=self.counts.summary(),
            eta=self._eta(),
        )

    def progress(self, job_id: str, done: int, total: int) -> None:
        self.counts.update(job_id, done)
        self._refresh()

    def finished(self, job_id: str, status: str) -> None:
        self.counts.finish(job_id, status)
        if status == "failed":
            self.display.console.print(
                f"[red]failed[/red] {self.counts.describe(job_id)}", highlight=False, markup=True
            )
        elif status == DONE_ELSEWHERE or self.counts.collapse_note(job_id, status):
            self.display.console.print(
                self.counts.done_line(job_id, status), highlight=False, markup=False
            )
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
        workers: int = 1,
        results: Path | None = None,
    ):
        self.counts = _Counts(jobs, steps_done, workers, results)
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
        line = self.counts.done_line(job_id, status)  # before finish: it reads the status
        self.counts.finish(job_id, status)
        self._line(f"{line}  [{self._status()}]")

    def close(self) -> None:
        pass


def _duration(seconds: float) -> str:
    seconds = int(seconds)
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}h{minutes:02d}m" if hours else f"{minutes}m{secs:02d}s"


def make_reporter(
    jobs: Sequence[PlannedJob],
    steps_done: dict[str, int],
    workers: int = 1,
    results: Path | None = None,
) -> Reporter:
    """A live bar on a terminal, plain lines otherwise. `results`: the store, from which a
    finished job's done line says whether its teacher stayed on one task (tscl/planning/collapse.py)."""
    console = Console(stderr=True)
    if console.is_terminal:
        return RichReporter(jobs, steps_done, console, workers=workers, results=results)
    return PlainReporter(jobs, steps_done, workers=workers, results=results)
