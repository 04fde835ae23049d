"""The store's tables (docs/store.md), each defined once: a row dataclass per table, whose fields
are the table's columns in order, and the functions that turn what a job did into rows.

    jobs    one row per job           JobsRow   built by JobRowBuilder as the run goes
    steps   one row per CMDP step     StepsRow  built by step_rows from a StepRecord
    evals   one row per (step, task)  EvalsRow  built by step_rows
    train   one row per CMDP step     TrainRow  built by step_rows
    final   one row per (seed, task)  FinalRow  built by final_rows

The Parquet schemas (SCHEMAS) are derived from the dataclasses' annotations, so a column added to
a dataclass is in the schema, and a builder that forgets it fails at construction instead of
writing nulls. tscl.job.store writes and reads the rows; it never names a column.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import functools
import json
import math
import platform
import socket
import time
import types
import typing
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pyarrow as pa

from tscl import ALGORITHM_VERSION, __version__
from tscl.experiments.spec import JobSpec

if TYPE_CHECKING:  # the job loop imports torch; building rows does not need it
    from tscl.job.loop import StepRecord
    from tscl.rl.evaluate import TaskEval

# Job statuses in the `jobs` table's `status` column ("running" while a worker holds the job).
DONE, FAILED, RUNNING = "done", "failed", "running"


@dataclass(frozen=True)
class JobsRow:
    job_id: str
    experiment: str  # the first experiment that declares the job
    experiments: str  # all of them, comma-separated
    scale: str
    status: str  # running, done or failed
    suite: str
    teacher: str
    observation: str
    reward: str
    transfer: str
    task: str
    target: str
    alpha: float  # the EMA observation's alpha (its default, 0.5, for teachers without one)
    seed: int
    network: str
    teacher_steps: int
    student_steps: int  # the per-CMDP-step budget of the spec (not a running count)
    eval_episodes: int
    steps_done: int
    spec: str
    started_at: dt.datetime
    finished_at: dt.datetime | None
    wall_s: float  # summed over attempts
    # the runs that worked on the job: 1 straight through, +1 per resume (NULL in rows written
    # before the column existed, and in a job resumed from such a row)
    attempts: int | None
    error: str | None
    tscl_version: str
    algorithm_version: int
    versions: str
    host: str


@dataclass(frozen=True)
class StepsRow:
    job_id: str
    step: int
    task: str
    task_index: int
    teacher_reward: float | None  # None when the step was not evaluated
    teacher_observation: list[float]
    action_probabilities: list[float]
    total_student_steps: int  # student environment steps since the job began, after this step
    # the distribution's entropy (nats) and largest probability: how close it is to collapse
    teacher_entropy: float
    teacher_max_probability: float
    # the PPO teacher's value estimate of the step, and the approximate KL and clip fraction of
    # the PPO update the step completed (None: another teacher, or no update on this step)
    teacher_value: float | None
    teacher_approx_kl: float | None
    teacher_clip_fraction: float | None


@dataclass(frozen=True)
class EvalsRow:
    job_id: str
    step: int
    total_student_steps: int
    task: str
    mean_return: float
    std_return: float
    episodes: int
    solved: bool


@dataclass(frozen=True)
class TrainRow:
    job_id: str
    step: int
    task: str
    env_steps: int  # this step's, rounded up to whole rollouts
    updates: int
    episodes: int
    mean_episode_return: float | None
    policy_loss: float
    value_loss: float
    entropy: float
    approx_kl: float
    clip_fraction: float
    grad_norm: float
    explained_variance: float | None


@dataclass(frozen=True)
class FinalRow:
    job_id: str
    eval_seed: int
    task: str
    mean_return: float
    std_return: float
    episodes: int
    solved: bool


ROW_TYPES: dict[str, type] = {
    "jobs": JobsRow,
    "steps": StepsRow,
    "evals": EvalsRow,
    "train": TrainRow,
    "final": FinalRow,
}
STORE_TABLES = tuple(ROW_TYPES)  # the store's tables (the reports' are tscl.reports.tables.TABLES)
ROW_TABLES = STORE_TABLES[1:]  # the tables of per-step and final rows (all but `jobs`)

_ARROW_TYPES: dict[Any, pa.DataType] = {
    str: pa.string(),
    int: pa.int64(),
    float: pa.float64(),
    bool: pa.bool_(),
    list[float]: pa.list_(pa.float64()),
    dt.datetime: pa.timestamp("s", tz="UTC"),
}


def _arrow_type(annotation: Any) -> pa.DataType:
    if isinstance(annotation, types.UnionType):  # `X | None`: every column is nullable
        (annotation,) = (a for a in typing.get_args(annotation) if a is not type(None))
    return _ARROW_TYPES[annotation]


def _schema(row_type: type) -> pa.Schema:
    hints = typing.get_type_hints(row_type)
    return pa.schema([(f.name, _arrow_type(hints[f.name])) for f in dataclasses.fields(row_type)])


SCHEMAS: dict[str, pa.Schema] = {table: _schema(row) for table, row in ROW_TYPES.items()}


def distribution_summary(probabilities: Any) -> tuple[float, float]:
    """(entropy in nats, largest probability) of a distribution over the tasks."""
    p = np.asarray(probabilities, dtype=float)
    positive = p[p > 0]
    return 0.0 - float((positive * np.log(positive)).sum()), float(p.max())  # 0, never -0


def as_dicts(rows: Iterable[Any]) -> list[dict[str, Any]]:
    return [dataclasses.asdict(row) for row in rows]


def _nan_to_none(value: float) -> float | None:
    return None if math.isnan(value) else value


def step_rows(job_id: str, record: StepRecord) -> dict[str, list[Any]]:
    """The `steps`, `train` and `evals` rows of one CMDP step (no evals when not evaluated)."""
    stats = record.train
    entropy, largest = distribution_summary(record.action_probabilities)
    diagnostics = record.teacher_diagnostics
    return {
        "steps": [
            StepsRow(
                job_id=job_id, step=record.step, task=record.task, task_index=record.task_index,
                teacher_reward=_nan_to_none(record.teacher_reward),
                teacher_observation=np.asarray(record.teacher_observation, dtype=float).tolist(),
                action_probabilities=np.asarray(record.action_probabilities, dtype=float).tolist(),
                total_student_steps=record.total_student_steps,
                teacher_entropy=entropy, teacher_max_probability=largest,
                teacher_value=_nan_to_none(diagnostics.get("value", math.nan)),
                teacher_approx_kl=_nan_to_none(diagnostics.get("approx_kl", math.nan)),
                teacher_clip_fraction=_nan_to_none(diagnostics.get("clip_fraction", math.nan)),
            )
        ],
        "train": [
            TrainRow(
                job_id=job_id, step=record.step, task=record.task, env_steps=stats.env_steps,
                updates=stats.updates, episodes=stats.episodes,
                mean_episode_return=_nan_to_none(stats.mean_episode_return),
                policy_loss=stats.policy_loss, value_loss=stats.value_loss, entropy=stats.entropy,
                approx_kl=stats.approx_kl, clip_fraction=stats.clip_fraction,
                grad_norm=stats.grad_norm,
                explained_variance=_nan_to_none(stats.explained_variance),
            )
        ],
        "evals": [
            EvalsRow(
                job_id=job_id, step=record.step, total_student_steps=record.total_student_steps,
                task=e.task, mean_return=e.mean_return, std_return=e.std_return,
                episodes=e.episodes, solved=e.solved,
            )
            for e in record.evals or []
        ],
    }  # fmt: skip


def final_rows(job_id: str, evaluations: Iterable[tuple[int, TaskEval]]) -> list[FinalRow]:
    """The `final` rows: one per (evaluation seed, task) of the final evaluation."""
    return [
        FinalRow(
            job_id=job_id, eval_seed=seed, task=e.task, mean_return=e.mean_return,
            std_return=e.std_return, episodes=e.episodes, solved=e.solved,
        )
        for seed, e in evaluations
    ]  # fmt: skip


@functools.cache  # a process's loaded libraries do not change while it runs
def package_versions() -> str:
    """The `versions` column: the Python and library versions the job ran with, as JSON."""
    import importlib.metadata as md

    packages = ("torch", "numpy", "gymnasium", "minigrid", "pyarrow")
    found = {"python": platform.python_version()}
    for name in packages:
        with contextlib.suppress(md.PackageNotFoundError):
            found[name] = md.version(name)
    return json.dumps(found, sort_keys=True)


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC).replace(microsecond=0)


def _next_attempt(previous: int | None) -> int | None:
    """The attempt after one whose row says `previous` (None: unknown, an older row's)."""
    return None if previous is None else previous + 1


class JobRowBuilder:
    """Builds the job's row of the `jobs` table as the run goes."""

    def __init__(self, spec: JobSpec, experiments: tuple[str, ...], previous: dict | None):
        self.spec = spec
        self.experiments = experiments
        self.versions = package_versions()
        self.host = socket.gethostname()
        # Wall time accumulates over resumed attempts; started_at is the first attempt's.
        self.started_at = (previous or {}).get("started_at") or _now()
        self.previous_wall = (previous or {}).get("wall_s") or 0.0
        self.attempts = 1 if previous is None else _next_attempt(previous.get("attempts"))
        self.attempt_start = time.monotonic()

    def make(self, status: str, steps_done: int, error: str | None = None) -> dict[str, Any]:
        spec = self.spec
        return dataclasses.asdict(
            JobsRow(
                job_id=spec.job_id, experiment=self.experiments[0],
                experiments=",".join(self.experiments), scale=spec.scale, status=status,
                suite=spec.suite, teacher=spec.teacher, observation=spec.observation,
                reward=spec.reward, transfer=spec.transfer, task=spec.task, target=spec.target,
                alpha=spec.stored_dict()["alpha"], seed=spec.seed, network=spec.student.network,
                teacher_steps=spec.teacher_steps, student_steps=spec.student_steps,
                eval_episodes=spec.eval_episodes, steps_done=steps_done,
                spec=spec.canonical_json(), started_at=self.started_at,
                finished_at=_now() if status in (DONE, FAILED) else None,
                wall_s=self.previous_wall + time.monotonic() - self.attempt_start,
                attempts=self.attempts, error=error,
                tscl_version=__version__, algorithm_version=ALGORITHM_VERSION,
                versions=self.versions, host=self.host,
            )
        )  # fmt: skip
