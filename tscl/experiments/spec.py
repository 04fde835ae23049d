"""The fully resolved, frozen specification of one job, and its identity.

A job is a pure function of its JobSpec (docs/design.md, "The pipeline"). The job id is a
hash of the canonical spec: every field that can change results is in it, including
`algorithm_version`, and nothing else is (the experiment's name is not: two experiments that
declare the same job share it, and it runs once).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

from tscl import ALGORITHM_VERSION
from tscl.envs.suite import (
    Suite,
    TaskDefinition,
    backends_give_same_results,
    get_suite,
    job_defaults,
)
from tscl.experiments import published_layout
from tscl.foundation.errors import ConfigError, check_range
from tscl.rl.config import StudentConfig, TeacherPPOConfig
from tscl.teachers.observations import per_task_network_problem
from tscl.teachers.registry import LIST_PARAMETERS

# The keys of a job that are its axes in reports and `--only` (teachers and observations are
# checked against tscl.teachers' registries by tscl.experiments.parser, rewards and transfers against these).
AXIS_KEYS = ("suite", "teacher", "observation", "reward", "transfer", "task", "target", "seed")
# The teacher's reward (thesis "Reward Signal") and the transfer methods ("Transfer Method"),
# implemented by the job loop (tscl/job/loop.py).
# `progress` is not the thesis's: the return gain of the task just trained (tscl/teachers/
# progress.py), the learning-progress signal of Matiisen et al. and Graves et al.
REWARDS = ("source", "target", "progress")
TRANSFERS = ("policy", "reward", "both")


@dataclass(frozen=True)
class Resources:
    """What one job asks of the executor (`resources = {cpus = 1, gpus = 0, memory_gb = 0}` in
    experiments.toml).

    Not part of the job's identity: it changes where a job runs, not its results. The Ray
    executor reserves these per job (`memory_gb` > 0 becomes Ray's `memory`, so a node runs only
    as many jobs as fit); a job's evaluations run on `cpus` processes or more on an idle
    machine (tscl/rl/eval_shards.py), never more than `eval_processes` when it is set, nor than
    fit in `memory_gb` (PlannedJob.evaluation_processes).
    """

    cpus: float = 1.0
    gpus: float = 0.0
    memory_gb: float = 0.0
    # the processes a job's evaluations use (0: the executor's choice, within memory_gb)
    eval_processes: int = 0


# The scale label of a job planned without a `[scale.NAME]` preset (tscl.experiments.parser).
NO_SCALE_LABEL = "none"


@dataclass(frozen=True)
class JobSpec:
    """One job. Defaults are the thesis's ("Experimental Setup", tab:studentGWPPO, tab:teacherPPO).

    teacher_steps: CMDP steps (thesis: 1,000). student_steps: student environment steps per
    CMDP step (thesis: 10,000; rounded up to whole rollouts). eval_episodes: evaluation episodes
    per task after a CMDP step (thesis: 100). eval_every: evaluate after every k-th CMDP step
    (and always after the last). final_eval_seeds: evaluation seeds of the final evaluation
    (thesis "Generality of Agents": 5), each with eval_episodes episodes per task.
    task: the task of a single-task ("none") job; target: the target task of the target reward.
    tasks: the tasks the teacher chooses among, in this order (() = every task of the suite, the
    thesis); eval_tasks: the tasks evaluated after a CMDP step and at the end (() = `tasks`);
    they include `tasks`, whose observations and rewards come from their evaluations.
    backend: the suite's engine ("" = its default; minigrid: "arrays" or "minigrid", which give
    identical rows and so are not part of the job id; football: "envpool" or "gfootball").
    task_definitions: the tasks of a suite that takes them from the experiment (gymnasium, a
    plugin suite; tscl/envs/suite.py TaskDefinition), in the suite's order: part of the id, so
    a changed environment id or keyword argument is another job; suite_version: a plugin
    suite's declared version (docs/suites.md).
    scale: the `[scale.NAME]` preset the job was planned with ("none" when no preset: the
    store's `scale` column and every title say so); a label, but part of the id, so that
    results of different scales never mix (an unscaled job hashes it as "", as published).
    episode_limit: truncate every episode (training and evaluation) after this many steps;
    0 (the thesis) keeps each task's own limit. The smoke scale sets it so that CPU tests need
    not play football's 3,000-frame full games.

    teacher: a built-in teacher's name, an installed plugin's entry-point name (group
    `tscl.teachers`) or a plugin class as "package.module:ClassName"; teacher_params: the
    teacher's own constructor parameters (docs/teachers.md), sorted (name, value) pairs, the
    one home of every teacher's parameters: those of a thesis teacher are completed at their
    defaults here (from its constructor), a plugin's by tscl.experiments.parser from its constructor;
    teacher_version: a plugin class's `version` (or a built-in teacher's, registry.py).
    """

    suite: str = "minigrid"
    backend: str = ""
    task_definitions: tuple[TaskDefinition, ...] = ()
    suite_version: str = ""
    teacher: str = "none"
    teacher_params: tuple[tuple[str, Any], ...] = ()
    teacher_version: str = ""
    observation: str = "ptr"
    reward: str = "source"
    transfer: str = "policy"
    task: str = "Empty-5x5"
    target: str = "KeyCorridor-S3R3"
    tasks: tuple[str, ...] = ()
    eval_tasks: tuple[str, ...] = ()
    seed: int = 0
    teacher_steps: int = 1000
    student_steps: int = 10000
    eval_episodes: int = 100
    eval_every: int = 1
    final_eval_seeds: int = 5
    episode_limit: int = 0
    student: StudentConfig = field(default_factory=StudentConfig)
    teacher_ppo: TeacherPPOConfig = field(default_factory=TeacherPPOConfig)
    scale: str = NO_SCALE_LABEL
    algorithm_version: int = ALGORITHM_VERSION

    def __post_init__(self) -> None:
        # One normal form per job: a thesis teacher's parameters completed at their defaults
        # (a plugin's are completed from its constructor by tscl.experiments.parser), sorted, lists as tuples.
        # A mapping is accepted too: JobSpec(teacher="lp", teacher_params={"epsilon": 0.1}).
        params = dict(
            self.teacher_params.items()
            if isinstance(self.teacher_params, dict)
            else self.teacher_params
        )
        if self.teacher in published_layout.PUBLISHED_LAYOUT_TEACHERS:
            own = published_layout.teacher_defaults(self.teacher)  # its constructor's
            if unknown := sorted(set(params) - set(own)):
                raise ValueError(
                    f"teacher {self.teacher!r} takes no parameter {unknown[0]!r}; its "
                    f"parameters: {', '.join(own) or 'none'}"
                )
            params = {name: params.get(name, default) for name, default in own.items()}
        for name in LIST_PARAMETERS:
            if isinstance(params.get(name), list):
                params[name] = tuple(params[name])
        object.__setattr__(self, "teacher_params", tuple(sorted(params.items())))
        self._check()
        if self.scale == "":  # the label older tscl wrote for "no preset"
            object.__setattr__(self, "scale", NO_SCALE_LABEL)

    def _check(self) -> None:
        """The rules a job keeps however it is built (a ConfigError names the key; the parser
        reports it at the file's line). Its configs check their own (tscl/rl/config.py)."""
        check_range(self, ("teacher_steps", "student_steps", "eval_episodes", "eval_every"), 1)
        check_range(self, ("final_eval_seeds", "episode_limit"), 0)
        per_task = self.teacher == "ppo" and self.teacher_ppo.network == "per-task"
        if per_task and (problem := per_task_network_problem(self.observation)):
            raise ConfigError("teacher_ppo.network", problem)

    def resolved(self) -> ResolvedJob:
        """The suite object and the teacher's and evaluated tasks of this job (`resolve`): for
        the teachers' layer below this one, which takes a spec by what it reads."""
        return resolve(self)

    def teacher_parameter(self, name: str) -> Any:
        """The value of the teacher's parameter `name` (a KeyError if it has none)."""
        return dict(self.teacher_params)[name]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able form (tuples become lists), teacher parameters in `teacher_params`."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def stored_dict(self) -> dict[str, Any]:
        """The spec as the store keeps it (tscl/experiments/published_layout.py)."""
        return published_layout.stored_layout(self.to_dict())

    def canonical_json(self) -> str:
        return json.dumps(self.stored_dict(), sort_keys=True, separators=(",", ":"))

    def identity_json(self) -> str:
        """What the job id hashes (tscl/experiments/published_layout.py, `identity_layout`)."""
        return published_layout.identity_layout(
            self.to_dict(), _default_plain(), backends_give_same_results(self.suite)
        )

    # Cached: the spec and its sub-tables are frozen, and a report asks for thousands of ids,
    # each a JSON dump and a hash (a runs x tasks table of the test store: 3.4 s before, 0.2 s).
    @cached_property
    def job_id(self) -> str:
        return hashlib.sha256(self.identity_json().encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JobSpec:
        """The spec of its plain form (`to_dict`) or of the store's layout (`stored_dict`)."""
        data = published_layout.plain(data)
        student = dict(data.pop("student", {}))
        teacher = dict(data.pop("teacher_ppo", {}))
        for sub in (student, teacher):
            if "hidden_sizes" in sub:
                sub["hidden_sizes"] = tuple(sub["hidden_sizes"])
        for key in ("tasks", "eval_tasks"):
            if key in data:
                data[key] = tuple(data[key])
        if "task_definitions" in data:
            data["task_definitions"] = tuple(
                TaskDefinition.from_dict(d) for d in data["task_definitions"]
            )
        return cls(
            student=StudentConfig(**student), teacher_ppo=TeacherPPOConfig(**teacher), **data
        )

    def axis_values(self) -> dict[str, Any]:
        return {key: getattr(self, key) for key in AXIS_KEYS}

    def flat(self) -> dict[str, Any]:
        """Every key of the spec, sub-tables and a plugin's teacher_params as dotted keys
        (`student.learning_rate`, `teacher_params.explore`), JSON values."""
        flat: dict[str, Any] = {}
        for key, value in self.to_dict().items():
            if key == "teacher_params":  # one dotted key per parameter
                flat.update({f"{key}.{name}": v for name, v in value})
            elif isinstance(value, dict):
                flat.update({f"{key}.{sub}": v for sub, v in value.items()})
            else:
                flat[key] = value
        return flat


@functools.cache
def _default_plain() -> dict[str, Any]:
    return JobSpec().to_dict()


# What names a job in `tscl plan`'s columns and the progress lines: its axes and its network.
LABEL_KEYS = (*AXIS_KEYS, "student.network")


def job_labels(job: PlannedJob) -> dict[str, Any]:
    """The parameters a job is named by (those of `tscl plan`'s columns), less those its
    teacher and reward do not use: a curriculum job's `task` (the single-task default) and the
    `target` of a job without the target reward."""
    flat = job.spec.flat()
    unused = {"task"} if job.spec.teacher != "none" else set()
    unused |= {"target"} if job.spec.reward != "target" else set()
    return {key: flat[key] for key in LABEL_KEYS if key not in unused}


def labels_telling_apart(jobs: Sequence[PlannedJob]) -> list[str]:
    """The label keys (job_labels) whose values differ between `jobs`, the seed left out."""
    labels = [job_labels(job) for job in jobs]
    keys = dict.fromkeys(key for values in labels for key in values if key != "seed")
    return [k for k in keys if len({str(values.get(k, "")) for values in labels}) > 1]


def differing_keys(specs: Sequence[JobSpec], among: Sequence[str] | None = None) -> list[str]:
    """The dotted keys whose values differ between `specs`, in the spec's order (or `among`'s):
    what tells the jobs apart, for `tscl plan`'s columns, the progress lines, an experiment's
    report columns and the error about two jobs in one report cell."""
    flats = [spec.flat() for spec in specs]
    keys = among if among is not None else list(dict.fromkeys(k for f in flats for k in f))

    def differ(rows: Sequence[dict[str, Any]], key: str) -> bool:
        return len({json.dumps(f.get(key), sort_keys=True) for f in rows}) > 1

    def told_apart(key: str) -> bool:
        if not key.startswith("teacher_params."):
            return differ(flats, key)
        # a teacher's parameters are recorded with their defaults: different teachers have
        # different ones, which says nothing the teacher's name does not; a parameter tells
        # jobs apart only where two jobs of one teacher differ in it
        by_teacher: dict[str, list[dict[str, Any]]] = {}
        for flat in flats:
            by_teacher.setdefault(flat["teacher"], []).append(flat)
        return any(differ(rows, key) for rows in by_teacher.values())

    return [k for k in keys if told_apart(k)]


@dataclass(frozen=True)
class PlannedJob:
    """A job of the grid. `experiments`: every experiment that declares this exact spec."""

    experiments: tuple[str, ...]
    spec: JobSpec
    resources: Resources = field(default_factory=Resources)

    @property
    def experiment(self) -> str:
        return self.experiments[0]

    @property
    def job_id(self) -> str:
        return self.spec.job_id

    def evaluation_processes(self, offered: int) -> int:
        """The processes this job's evaluations use when an executor offers `offered`: its
        `resources.eval_processes` if set, else `offered`, cut to what fits in a declared
        `resources.memory_gb` by its suite's memory per evaluation process (a football
        evaluation process holds 3.4 GB of engines); at least 1. The rows never depend on it."""
        if self.resources.eval_processes:
            return self.resources.eval_processes
        suite = resolve(self.spec).suite
        if self.resources.memory_gb > 0 and suite.eval_process_memory_gb > 0:
            room = self.resources.memory_gb - suite.job_memory_gb
            offered = min(offered, 1 + max(0, int(room // suite.eval_process_memory_gb)))
        return max(1, offered)


def teacher_tasks(spec: JobSpec) -> tuple[str, ...]:
    """The tasks the teacher of `spec` chooses among (its action i is the i-th)."""
    return resolve(spec).teacher_tasks


def evaluation_tasks(spec: JobSpec) -> tuple[str, ...]:
    """The tasks `spec` evaluates its student on (the teacher's, unless `eval_tasks` says)."""
    return resolve(spec).evaluation_tasks


@dataclass(frozen=True)
class ResolvedJob:
    """A job's spec with what it refers to looked up once: its suite object (backend and
    episode limit applied), the tasks its teacher chooses among and the tasks it evaluates."""

    spec: JobSpec
    suite: Suite
    teacher_tasks: tuple[str, ...]
    evaluation_tasks: tuple[str, ...]


@functools.lru_cache(maxsize=256)
def resolve(spec: JobSpec) -> ResolvedJob:
    """The resolved job of `spec` (cached: every CMDP step of a job asks for it)."""
    suite = get_suite(spec.suite, spec.backend, spec.episode_limit, spec.task_definitions)
    tasks = spec.tasks or suite.tasks
    return ResolvedJob(spec, suite, tuple(tasks), tuple(spec.eval_tasks or tasks))


def suite_student(suite: str, **overrides: Any) -> StudentConfig:
    """The suite's own student (its class's `defaults`: tab:FixedHyperparameters for football;
    tab:studentGWPPO where it has none), with `overrides`."""
    declared = job_defaults(suite).get("student", {})
    return StudentConfig(**{**declared, **overrides})
