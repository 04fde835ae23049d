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
from tscl.envs.suite import Suite, TaskDefinition, backends_give_same_results, get_suite
from tscl.rl.config import StudentConfig, TeacherPPOConfig

# The keys of a job that are its axes in reports and `--only` (teachers and observations are
# checked against tscl.teachers' registries by tscl.dsl, rewards and transfers against these).
AXIS_KEYS = ("suite", "teacher", "observation", "reward", "transfer", "task", "target", "seed")
# The teacher's reward (thesis "Reward Signal") and the transfer methods ("Transfer Method"),
# implemented by the job loop (tscl/curriculum.py).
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


# The scale label of a job planned without a `[scale.NAME]` preset (tscl.dsl).
NO_SCALE_LABEL = "none"

# The parameters of the thesis's teachers, each with its default (tab:teacherPPO, "Baseline
# Teachers", docs/teachers.md), and which teacher takes which. Their jobs were published with
# these as top-level keys of the spec, every key present for every job, and the stored spec and
# the job id keep that layout (`stored_dict`), so that every published id stays; in memory a
# job has one home for its teacher's parameters, `teacher_params`. tests/test_teacher_params.py
# holds these equal to the teachers' constructors.
TOP_LEVEL_TEACHER_KEYS: dict[str, Any] = {
    "alpha": 0.5,  # EMA observation
    "fast_alpha": 0.5,  # FS-EMA
    "slow_alpha": 0.1,
    "pca_components": 16,  # PCA observation
    "pca_rounds": 8,  # its weight dataset
    "window": 10,  # `window`
    "buffer_size": 10,  # `thompson`
    "epsilon": 0.0,  # exploration of `lp` and `window`
    "sequence": (),  # `sequence`
    "switch_rule": "every",
    "switch_every": 100,
    "switch_threshold": 0.5,
}
THESIS_TEACHER_PARAMETERS: dict[str, tuple[str, ...]] = {
    "none": (),
    "uniform": (),
    "lp": ("epsilon",),
    "thompson": ("buffer_size",),
    "window": ("window", "epsilon"),
    "sequence": ("sequence", "switch_rule", "switch_every", "switch_threshold"),
    "ppo": ("alpha", "fast_alpha", "slow_alpha", "pca_components", "pca_rounds"),
}
# The one teacher parameter whose value is a list (of task names); every other is a scalar.
LIST_PARAMETERS = ("sequence",)

# Keys added after the version-2 job ids were first published: at their default they are left
# out of the id, so adding them did not change the id of any job that does not use them.
_OMITTED_AT_DEFAULT = {
    # top-level keys
    "": (
        "tasks",
        "eval_tasks",
        "teacher_params",
        "teacher_version",
        "task_definitions",
        "suite_version",
    ),
    "student": ("micro_batch",),
    "teacher_ppo": ("micro_batch", "shared_torso", "value_normalization"),
}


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
    defaults here (THESIS_TEACHER_PARAMETERS), a plugin's by tscl.dsl from its constructor;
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
        # (a plugin's are completed from its constructor by tscl.dsl), sorted, lists as tuples.
        # A mapping is accepted too: JobSpec(teacher="lp", teacher_params={"epsilon": 0.1}).
        params = dict(
            self.teacher_params.items()
            if isinstance(self.teacher_params, dict)
            else self.teacher_params
        )
        if self.teacher in THESIS_TEACHER_PARAMETERS:
            own = THESIS_TEACHER_PARAMETERS[self.teacher]
            if unknown := sorted(set(params) - set(own)):
                raise ValueError(
                    f"teacher {self.teacher!r} takes no parameter {unknown[0]!r}; its "
                    f"parameters: {', '.join(own) or 'none'}"
                )
            params = {name: params.get(name, TOP_LEVEL_TEACHER_KEYS[name]) for name in own}
        for name in LIST_PARAMETERS:
            if isinstance(params.get(name), list):
                params[name] = tuple(params[name])
        object.__setattr__(self, "teacher_params", tuple(sorted(params.items())))
        if self.scale == "":  # the label older tscl wrote for "no preset"
            object.__setattr__(self, "scale", NO_SCALE_LABEL)

    def teacher_parameter(self, name: str) -> Any:
        """The value of the teacher's parameter `name` (a KeyError if it has none)."""
        return dict(self.teacher_params)[name]

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able form (tuples become lists), teacher parameters in `teacher_params`."""
        return json.loads(json.dumps(dataclasses.asdict(self)))

    def stored_dict(self) -> dict[str, Any]:
        """The spec as the store keeps it and the job id hashes it: a thesis teacher's
        parameters as top-level keys, every one of TOP_LEVEL_TEACHER_KEYS present for every job
        (at its default where the teacher has no such parameter), as published."""
        data = self.to_dict()
        params = dict(data["teacher_params"])
        thesis_layout = self.teacher in THESIS_TEACHER_PARAMETERS
        for name, default in TOP_LEVEL_TEACHER_KEYS.items():
            value = params[name] if thesis_layout and name in params else default
            data[name] = json.loads(json.dumps(value))
        if thesis_layout:
            data["teacher_params"] = []
        return data

    def canonical_json(self) -> str:
        return json.dumps(self.stored_dict(), sort_keys=True, separators=(",", ":"))

    def identity_json(self) -> str:
        """What the job id hashes: the canonical spec, with `backend` read as the default ("")
        where the suite's backends are ways of computing the same results (minigrid's numpy and
        minigrid)."""
        data = self.stored_dict()
        if data["scale"] == NO_SCALE_LABEL:  # hashed as the "" it was first published with
            data["scale"] = ""
        if backends_give_same_results(self.suite):
            data["backend"] = ""
        for table, keys in _OMITTED_AT_DEFAULT.items():
            default = type(getattr(self, table))() if table else _DEFAULT_STORED
            node = data[table] if table else data
            for key in keys:
                reference = default[key] if not table else getattr(default, key)
                if node[key] == json.loads(json.dumps(reference)):
                    del node[key]
        return json.dumps(data, sort_keys=True, separators=(",", ":"))

    # Cached: the spec and its sub-tables are frozen, and a report asks for thousands of ids,
    # each a JSON dump and a hash (a runs x tasks table of the test store: 3.4 s before, 0.2 s).
    @cached_property
    def job_id(self) -> str:
        return hashlib.sha256(self.identity_json().encode()).hexdigest()[:16]

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> JobSpec:
        data = dict(data)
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
        params = dict(data.pop("teacher_params", ()))
        # the stored layout: a thesis teacher's parameters are top-level keys (stored_dict)
        top_level = {k: data.pop(k) for k in TOP_LEVEL_TEACHER_KEYS if k in data}
        own = THESIS_TEACHER_PARAMETERS.get(data.get("teacher", JobSpec.teacher), ())
        params.update({k: v for k, v in top_level.items() if k in own})
        data["teacher_params"] = tuple(params.items())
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


_DEFAULT_STORED = JobSpec().stored_dict()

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
