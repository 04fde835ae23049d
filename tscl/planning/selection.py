"""What a grid holds and where each job stands: `--only` selection and job status."""

from __future__ import annotations

import functools
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from tscl.experiments.parser import parameter_names
from tscl.experiments.spec import JobSpec, PlannedJob
from tscl.foundation.errors import UsageError, did_you_mean
from tscl.job.store import JobStore

STATUSES = ("done", "running", "partial", "failed", "pending")


def parse_only(only: Sequence[str]) -> dict[str, set[str]]:
    """`KEY=VALUE` filters: the same key repeated means any of the values, different keys all."""
    allowed = {"experiment", "job", *parameter_names()}
    filters: dict[str, set[str]] = {}
    for item in only:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key:
            raise UsageError(f"--only {item!r}: expected KEY=VALUE, e.g. --only task=Empty-5x5")
        if key not in allowed and not key.startswith("teacher_params."):
            raise UsageError(
                f"--only {item!r}: unknown key {key!r}{did_you_mean(key, allowed)}; allowed: "
                f"{', '.join(sorted(allowed))}, teacher_params.NAME"
            )
        filters.setdefault(key, set()).add(value.strip())
    return filters


@functools.cache
def _spec_dict(spec: JobSpec) -> dict:
    # the stored layout: a thesis teacher's parameter is also a top-level key (`alpha=0.5`),
    # at its default for a teacher that has no such parameter, as it always matched
    return spec.stored_dict()


def _value(job: PlannedJob, key: str) -> set[str]:
    if key == "experiment":
        return set(job.experiments)
    if key == "job":
        return {job.job_id}
    if key.startswith("teacher_params."):  # a teacher's parameter; None where it has none
        node = dict(job.spec.teacher_params).get(key.split(".", 1)[1])
        return {str(node)}
    node = _spec_dict(job.spec)
    for part in key.split("."):
        node = node[part]
    return {str(node), str(node).lower()} if isinstance(node, bool) else {str(node)}


def _matches(key: str, value: set[str], wanted: set[str]) -> bool:
    # Job ids match by prefix (at least 4 characters); numbers by value (alpha=0.5 matches 0.50).
    for w in wanted:
        for v in value:
            if v == w or (key == "job" and len(w) >= 4 and v.startswith(w)):
                return True
            try:
                if float(v) == float(w):
                    return True
            except ValueError:
                pass
    return False


def select(
    jobs: Sequence[PlannedJob], only: Sequence[str], option: str = "--only"
) -> list[PlannedJob]:
    """The jobs that match every KEY=VALUE of `only` (one key's values: any of them); none
    matching is a UsageError naming `option`, the command-line option the filters came from."""
    filters = parse_only(only)
    chosen = [j for j in jobs if all(_matches(k, _value(j, k), w) for k, w in filters.items())]
    if filters and not chosen:
        # say, for each filter that alone matches nothing, which values the grid has
        hints = []
        for key, wanted in filters.items():
            if not any(_matches(key, _value(j, key), wanted) for j in jobs):
                present = sorted({v for j in jobs for v in _value(j, key)} - {"None"})
                close = did_you_mean(next(iter(wanted)), present)
                shown = ", ".join(present[:20]) + (", ..." if len(present) > 20 else "")
                hints.append(f"{key}{close}: the jobs have {shown or 'none'}")
        among = "" if option == "--only" else " of those --only selects"
        raise UsageError(
            f"no job{among} matches {option} {f' {option} '.join(only)}"
            + (f" ({'; '.join(hints)})" if hints else "")
        )
    return chosen


@dataclass(frozen=True)
class JobStatus:
    status: str  # one of STATUSES
    steps_done: int
    error: str | None = None


def job_status(results: Path | str, job: PlannedJob) -> JobStatus:
    store = JobStore(results, job.job_id)
    row = store.job_row()
    if row and row["status"] == "done":
        return JobStatus("done", row["steps_done"])
    steps = row["steps_done"] if row else 0
    if store.is_locked():
        return JobStatus("running", steps)
    if row and row["status"] == "failed":
        return JobStatus("failed", steps, row["error"])
    if row or store.checkpoint_path.exists():
        return JobStatus("partial", steps)
    return JobStatus("pending", 0)


def matches(job: PlannedJob, filters: dict) -> bool:
    """Whether `job` has every KEY=VALUE of `filters` (the `--only` comparison rules)."""
    return all(_matches(key, _value(job, key), {str(value)}) for key, value in filters.items())


def shortest_selection(wanted: Sequence[PlannedJob], jobs: Sequence[PlannedJob],
                       statuses: dict[str, str]) -> list[str]:  # fmt: skip
    """The fewest `--only` filters that select every job of `wanted` out of `jobs`, for a hint
    such as "to fill them: tscl run ... --only experiment=gridworld-transfer".

    Experiments are chosen to cover `wanted` (greedily: most wanted jobs first, then fewest other
    unfinished jobs); then a parameter all wanted jobs share (a seed, a task) is added when it
    leaves out unfinished jobs that are not wanted. Finished jobs cost nothing: `tscl run` skips
    them. Falls back to `--only job=ID` for each job when that is shorter.
    """
    wanted_ids = {j.job_id for j in wanted}
    if not wanted_ids:
        return []

    def extra(selection: Sequence[PlannedJob]) -> int:
        return sum(
            j.job_id not in wanted_ids and statuses.get(j.job_id) != "done" for j in selection
        )

    uncovered, chosen = set(wanted_ids), []
    candidates = sorted({e for j in wanted for e in j.experiments})
    members = {name: [j for j in jobs if name in j.experiments] for name in candidates}
    while uncovered:
        covered = {name: uncovered & {j.job_id for j in members[name]} for name in candidates}
        best = min(candidates, key=lambda name: (-len(covered[name]), extra(members[name])))
        chosen.append(best)
        uncovered -= covered[best]
    filters = [f"experiment={name}" for name in chosen]
    selected = [j for j in jobs if set(j.experiments) & set(chosen)]
    for key in ("seed", "task", "teacher", "observation", "transfer", "reward"):
        values = {str(getattr(j.spec, key)) for j in wanted}
        if len(values) != 1:
            continue
        (value,) = values
        narrowed = [j for j in selected if str(getattr(j.spec, key)) == value]
        if extra(narrowed) < extra(selected):
            filters.append(f"{key}={value}")
            selected = narrowed
    by_id = [f"job={job_id}" for job_id in sorted(wanted_ids)]
    return by_id if len(" ".join(by_id)) < len(" ".join(filters)) else filters
