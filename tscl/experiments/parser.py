"""experiments.toml -> frozen JobSpecs: parsing, validation, grid expansion (docs/experiments.md).

`expand(document, scale)` is a pure function: the same text and scale give the same jobs in the
same order with the same ids. Layers, later wins: built-in thesis defaults < `[defaults]` <
the experiment's scalars < the grid combination (axes, then matching `include` entries) <
`[scale.NAME]`. In an experiment a list is an axis; to give a list-valued parameter (such as
`student.hidden_sizes`) as a scalar, wrap it in a one-element list: `hidden_sizes = [[64, 64]]`.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import re
import tomllib
import typing
import warnings
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from tscl import ALGORITHM_VERSION
from tscl.envs.suite import (
    BUILTIN_SUITES,
    TaskDefinition,
    get_suite,
    is_suite_plugin,
    job_defaults,
    suite_backends,
    suite_names,
    suite_version,
    takes_tasks_from_experiment,
)
from tscl.experiments import published_layout
from tscl.experiments.spec import (
    LIST_PARAMETERS,
    NO_SCALE_LABEL,
    REWARDS,
    TRANSFERS,
    JobSpec,
    PlannedJob,
    Resources,
    evaluation_tasks,
    teacher_tasks,
)
from tscl.foundation.errors import ConfigError, DSLError, DSLWarning, did_you_mean
from tscl.rl.config import (
    STUDENT_NETWORKS,
    TEACHER_NETWORKS,
    StudentConfig,
    TeacherPPOConfig,
    network_problem,
    rounding_note,
)
from tscl.teachers import OBSERVATIONS
from tscl.teachers.base import TeacherParameterError
from tscl.teachers.observations import OBSERVATION_PARAMETERS
from tscl.teachers.registry import (
    PluginError,
    builtin_version,
    check_parameters,
    check_plugin,
    complete_parameters,
    is_builtin,
    own_parameters,
    teacher_class,
)

SUBTABLES: dict[str, type] = {"student": StudentConfig, "teacher_ppo": TeacherPPOConfig}
# not plain keys: `teacher_params` is the teachers' table (checked against each teacher's
# constructor), `teacher_version` is read from the teacher's class
_RESERVED = {
    "scale",
    "algorithm_version",
    "teacher_params",
    "teacher_version",
    "task_definitions",  # from `tasks` entries (a suite that takes them)
    "suite_version",
    *SUBTABLES,
}
PARAMS = "teacher_params"
# The thesis teachers' parameters may also be written as top-level keys (`epsilon = 0.1`, as
# before teacher_params was their home): aliases of `teacher_params.KEY`, typed by their default.
_ALIAS_TYPES: dict[str, Any] = {
    k: tuple[str, ...] if isinstance(v, tuple) else type(v)
    for k, v in published_layout.top_level_keys().items()
}
_SPEC_TYPES = {k: v for k, v in typing.get_type_hints(JobSpec).items() if k not in _RESERVED}
# `resources` reads like a sub-table but is not part of the spec (tscl.experiments.spec.Resources).
_SUB_TYPES = {
    name: typing.get_type_hints(cls) for name, cls in {**SUBTABLES, "resources": Resources}.items()
}
_EXPERIMENT_ONLY = ("description", "include", "exclude")
_TOP_LEVEL = ("defaults", "scale", "experiment")
_NAME = re.compile(r"^[A-Za-z0-9_-]+$")
# tscl's own budget presets (smoke, mini, thesis), for every file; a file's [scale.NAME] replaces
# the preset of that name.
BUILTIN_SCALES = Path(__file__).with_name("scales.toml")
# each built-in suite's job defaults (football's student), the lowest layer of a job
# The scale label of jobs run without --scale (no preset applied). Reserved: a file cannot
# define [scale.none].
NO_SCALE = NO_SCALE_LABEL


@dataclass(frozen=True)
class Document:
    """A parsed experiments file. `path` is used only to locate errors."""

    path: Path
    text: str
    data: dict[str, Any]

    @classmethod
    def parse(cls, text: str, path: Path | str = "experiments.toml") -> Document:
        try:
            data = tomllib.loads(text)
        except tomllib.TOMLDecodeError as error:
            line, column = _decode_error_position(error)
            raise DSLError(path, line, None, f"invalid TOML at column {column}: {error}") from None
        return cls(Path(path), text, data)

    @classmethod
    def load(cls, path: Path | str) -> Document:
        path = Path(path)
        try:
            text = path.read_text()
        except OSError as error:
            raise DSLError(path, None, None, f"cannot read: {error.strerror}") from None
        return cls.parse(text, path)

    def error(self, key: tuple[str, ...], message: str) -> DSLError:
        return DSLError(self.path, locate(self.text, key), ".".join(key), message)


def expand(document: Document, scale: str | None = None) -> list[PlannedJob]:
    """All jobs of all experiments, in document order, deduplicated by job id."""
    data = document.data
    for key in data:
        if key not in _TOP_LEVEL:
            raise document.error((key,), f"unknown top-level key; allowed: {', '.join(_TOP_LEVEL)}")
    defaults = _flat_values(document, ("defaults",), _table(document, ("defaults",)))
    own = _table(document, ("scale",))
    builtin = _data_file(BUILTIN_SCALES)
    # where each scale is defined: the file's own, else tscl's
    scales = {name: builtin for name in _table(builtin, ("scale",))} | dict.fromkeys(own, document)
    if NO_SCALE in own:
        raise document.error(
            ("scale", NO_SCALE),
            f"the scale name {NO_SCALE!r} is reserved for jobs run without --scale; rename it",
        )
    if scale == NO_SCALE:
        scale = None  # `--scale none` is no preset, as its label says
    if scale is not None and scale not in scales:
        own_names = f"; the file's own: {', '.join(sorted(own))}" if own else ""
        raise DSLError(
            document.path, None, None,
            f"unknown scale {scale!r}; tscl's: {', '.join(_table(builtin, ('scale',)))}"
            f"{own_names} (or a [scale.{scale}] table of the file)",
        )  # fmt: skip
    # No --scale: no preset, the file's own values, recorded with scale "none", so that a
    # hand-set budget is never labelled the thesis's.
    for name, source in scales.items():  # every preset checked, whichever runs
        _flat_values(source, ("scale", name), _table(source, ("scale", name)))
    overrides = (
        _flat_values(scales[scale], ("scale", scale), _table(scales[scale], ("scale", scale)))
        if scale is not None
        else {}
    )
    scale = scale or NO_SCALE
    experiments = _table(document, ("experiment",))
    if not experiments:
        raise document.error(("experiment",), "no experiments: add an [experiment.NAME] table")
    jobs: dict[str, PlannedJob] = {}
    for name in experiments:
        if not _NAME.match(name):
            raise document.error(
                ("experiment", name), "experiment names use letters, digits, _ and -"
            )
        used: set[str] = set()
        given: dict[str, set[str]] = {}  # a teacher-parameter key -> the teachers it met
        teachers: set[str] = set()
        rounded: dict[str, None] = {}  # budgets that whole rollouts change (once each)
        alike: dict[str, tuple[str, dict[str, Any]]] = {}  # see _check_read_by_observation
        for combination in _grid(document, name):
            teacher = {**defaults, **combination, **overrides}.get("teacher", JobSpec.teacher)
            teachers.add(teacher)
            for key in combination:
                if _parameter(key) is not None:
                    given.setdefault(key, set()).add(teacher)
            values = {**defaults, **combination, **overrides}
            values = {**_suite_defaults(document, name, values), **values}
            resources = Resources(
                **{k.split(".", 1)[1]: v for k, v in values.items() if k.startswith("resources.")}
            )
            if (
                resources.cpus <= 0
                or resources.gpus < 0
                or resources.memory_gb < 0
                or resources.eval_processes < 0
            ):
                raise document.error(
                    ("experiment", name, "resources"),
                    "expected cpus > 0, gpus >= 0, memory_gb >= 0 and eval_processes >= 0, "
                    f"found cpus={resources.cpus}, gpus={resources.gpus}, "
                    f"memory_gb={resources.memory_gb}, eval_processes={resources.eval_processes}",
                )
            values = {k: v for k, v in values.items() if not k.startswith("resources.")}
            spec = _build_spec(document, ("experiment", name), values, scale, used)
            if note := rounding_note(spec.student_steps, spec.student):
                rounded[note] = None
            _check_read_by_observation(document, name, spec, combination, alike)
            previous = jobs.get(spec.job_id)
            declared = (previous.experiments if previous else ()) + (name,)
            kept = previous.resources if previous else resources
            jobs[spec.job_id] = PlannedJob(tuple(dict.fromkeys(declared)), spec, kept)
        for key, met in given.items():
            owner = _parameter(key)[0]
            if owner is not None and owner not in teachers:
                raise document.error(
                    ("experiment", name, *_path(key)[:2]),
                    f"{owner!r} is not a teacher of this experiment (its teachers: "
                    f"{', '.join(sorted(teachers))}); a teacher's own table is named after it, "
                    "a parameter is a string, number or boolean",
                )
            if key not in used:  # a parameter of no teacher here: a typo, or the wrong teacher
                raise document.error(("experiment", name, *_path(key)), _unused(key, met))
        for note in rounded:  # the budget that runs is not the one written: say so, once
            located = document.error(_written_at(document, name, scale, "student_steps"), note)
            warnings.warn(DSLWarning(str(located), name), stacklevel=2)
    return list(jobs.values())


def _written_at(document: Document, name: str, scale: str | None, key: str) -> tuple[str, ...]:
    """Where the file writes `key` for experiment `name`, by the grid's precedence (the scale's
    table, the experiment, [defaults]); the experiment's own key where the file does not
    write it (a built-in default or scale)."""
    for path in (("scale", scale or "", key), ("experiment", name, key), ("defaults", key)):
        table: Any = document.data
        for part in path:
            table = table.get(part) if isinstance(table, dict) else None
        if table is not None:
            return path
    return ("experiment", name, key)


def _check_read_by_observation(
    document: Document,
    name: str,
    spec: JobSpec,
    combination: dict[str, Any],
    alike: dict[str, tuple[str, dict[str, Any]]],
) -> None:
    """Refuse two jobs of an experiment that differ only in an observation parameter their
    observation does not read (`observation = "ptr", alpha = [0.1, 0.5]`): they would give the
    same rows under two ids. `alike`: each job seen so far, by its spec without the unread
    parameters -> (its id, its combination)."""
    if spec.teacher != "ppo":  # the one teacher that observes (another's alpha is its own)
        return
    reads = OBSERVATIONS[spec.observation].reads
    unread = [
        (k, v) for k, v in spec.teacher_params if k in OBSERVATION_PARAMETERS and k not in reads
    ]
    if not unread:
        return
    kept = tuple((k, v) for k, v in spec.teacher_params if (k, v) not in unread)
    same = dataclasses.replace(spec, teacher_params=kept).canonical_json()
    seen_id, seen = alike.setdefault(same, (spec.job_id, combination))
    if seen_id == spec.job_id:
        return
    differing = [k for k in combination if combination.get(k) != seen.get(k)]
    key = next((k for k in differing if (_parameter(k) or (None, ""))[1] in dict(unread)),
               differing[0] if differing else "observation")  # fmt: skip
    parameter = (_parameter(key) or (None, key))[1]
    readers = [o for o, kind in OBSERVATIONS.items() if parameter in kind.reads]
    raise document.error(
        ("experiment", name, *_path(key)),
        f"observation {spec.observation!r} does not read {parameter} (only "
        f"{', '.join(readers)} read{'s' if len(readers) == 1 else ''} it): its jobs with {parameter} = {seen.get(key)!r} and "
        f"{combination.get(key)!r} would give the same rows; give {parameter} to an experiment "
        "whose observations read it",
    )


@functools.cache
def _data_file(path: Path) -> Document:
    """One of tscl's own TOML files (scales.toml), read once."""
    return Document.load(path)


def _unused(key: str, teachers: set[str]) -> str:
    """What to say of a teacher parameter that no teacher of an experiment takes."""
    name = _parameter(key)[1]
    if len(teachers) == 1:
        (teacher,) = teachers
        own = ", ".join(own_parameters(teacher_class(teacher))) or "none"
        return f"teacher {teacher!r} takes no parameter {name!r}; its parameters: {own}"
    return (
        f"no teacher of this experiment takes {name!r} (its teachers: "
        f"{', '.join(sorted(teachers))}; docs/teachers.md lists each teacher's parameters)"
    )


def _suite_defaults(document: Document, name: str, values: dict[str, Any]) -> dict[str, Any]:
    """The job's suite's own defaults (e.g. football's student of tab:FixedHyperparameters):
    the lowest layer, under `[defaults]`. Checks the suite and backend names first."""
    suite = values.get("suite", JobSpec.suite)
    backend = values.get("backend", "")
    if not isinstance(suite, str):
        raise document.error(
            ("experiment", name, "suite"), f"expected a string, found {_describe(suite)}"
        )
    if suite not in BUILTIN_SUITES and ":" not in suite and suite not in suite_names():
        raise document.error(
            ("experiment", name, "suite"),
            f"unknown value {suite!r}{did_you_mean(suite, suite_names())}; allowed: "
            f'{", ".join(suite_names())}, or a suite of your own as "package.module:ClassName"',
        )
    try:  # loads it once: a plugin's import, methods and version are checked here
        backends = suite_backends(suite)
    except ValueError as error:  # PluginError included
        raise document.error(("experiment", name, "suite"), str(error)) from None
    if backend and backend not in backends:
        raise document.error(
            ("experiment", name, "backend"),
            f"unknown backend {backend!r} of suite {suite!r}; allowed: {', '.join(backends)}",
        )
    return suite_defaults(suite)


def suite_defaults(suite: str) -> dict[str, Any]:
    """The suite's job defaults ({dotted key: value}: its class's `defaults`), checked as any
    experiment file's values are; {} for a suite without any."""
    return dict(_suite_values(suite))


@functools.cache
def _suite_values(suite: str) -> tuple[tuple[str, Any], ...]:
    declared = job_defaults(suite)
    if not declared:
        return ()
    where = Document(Path(f"the defaults of suite {suite!r}"), "", {"suite": {suite: declared}})
    return tuple(_flat_values(where, ("suite", suite), declared).items())


def load_jobs(
    path: Path | str, scale: str | None = None, algorithm_version: int = ALGORITHM_VERSION
) -> list[PlannedJob]:
    """The file's jobs at `scale`. An older `algorithm_version` gives the ids those jobs had
    under that version of tscl, to read an older store (`tscl report --algorithm-version`);
    this tscl runs only its own version's jobs."""
    jobs = expand(Document.load(path), scale)
    if algorithm_version == ALGORITHM_VERSION:
        return jobs

    def as_of(spec: JobSpec) -> JobSpec:
        older = {"algorithm_version": algorithm_version}
        if is_builtin(spec.teacher):  # the teacher's version under that algorithm version
            older["teacher_version"] = builtin_version(spec.teacher, algorithm_version)
        return dataclasses.replace(spec, **older)

    return [dataclasses.replace(j, spec=as_of(j.spec)) for j in jobs]


# ---------------------------------------------------------------- the grid of one experiment


def _grid(document: Document, name: str) -> list[dict[str, Any]]:
    """The experiment's combinations as flat {dotted key: value} dicts (scalars included)."""
    where = ("experiment", name)
    table = _table(document, where)
    scalars: dict[str, Any] = {}
    axes: dict[str, list[Any]] = {}
    for key, value in _flatten(
        document, where, {k: v for k, v in table.items() if k not in _EXPERIMENT_ONLY}
    ):
        if isinstance(value, list) and _is_set_of_tasks(key, value):
            # `tasks = ["A", "B"]` is the set itself: a list of task names can only mean that
            # (an axis of them is a list of lists, `tasks = [["A", "B"], ["A", "C"]]`)
            scalars[key] = _check(document, (*where, *_path(key)), key, value)
        elif (
            isinstance(value, list)
            and _is_task_list(key)
            and any(isinstance(v, str) for v in value)
        ):
            # neither a set of task names nor an axis of sets: say so about the whole list
            raise document.error(
                (*where, *_path(key)),
                f"expected a list of task names (or a list of such lists, an axis), found {value!r}",
            )
        elif isinstance(value, list):
            if not value:
                raise document.error((*where, *_path(key)), "an axis needs at least one value")
            axes[key] = [_check(document, (*where, *_path(key)), key, v) for v in value]
            seen = [json.dumps(v, sort_keys=True, default=list) for v in axes[key]]
            if twice := sorted({v for v in seen if seen.count(v) > 1}):
                # one job per value: a value written twice (`seed = [1, 1]`) is one job
                located = document.error(
                    (*where, *_path(key)),
                    f"{', '.join(twice)} given twice in the axis; each value is one job, so the "
                    "grid has fewer jobs than values",
                )
                experiment = where[1] if where[:1] == ("experiment",) else None
                warnings.warn(DSLWarning(str(located), experiment), stacklevel=2)
        else:
            scalars[key] = _check(document, (*where, *_path(key)), key, value)
    description = table.get("description", "")
    if not isinstance(description, str):
        raise document.error(
            (*where, "description"), f"expected a string, found {_describe(description)}"
        )

    combinations = [
        dict(zip(axes, values, strict=True)) for values in itertools.product(*axes.values())
    ]
    for index, entry in enumerate(_entries(document, where, "exclude")):
        for key in entry:
            if key not in axes:
                raise document.error(
                    (*where, "exclude"),
                    f"entry {index + 1}: {key!r} is not an axis of this experiment; axes: {', '.join(axes) or 'none'}",
                )
        combinations = [c for c in combinations if not _matches(entry, c)]
    for entry in _entries(document, where, "include"):
        matched = False
        for combination in combinations:
            if all(combination[k] == v for k, v in entry.items() if k in axes):
                combination.update(entry)  # adds keys, never changes an original axis value
                matched = True
        if not matched:
            combinations.append(dict(entry))
    if not combinations:
        raise document.error(where, "the grid is empty after the exclusions")
    return [{**scalars, **c} for c in combinations]


def _entries(document: Document, where: tuple[str, ...], kind: str) -> list[dict[str, Any]]:
    raw = _table(document, where).get(kind, [])
    if not isinstance(raw, list) or not all(isinstance(e, dict) for e in raw):
        raise document.error((*where, kind), f"expected a list of tables, found {_describe(raw)}")
    result = []
    for entry in raw:
        flat = dict(_flatten(document, (*where, kind), entry))
        for key, value in flat.items():
            flat[key] = _check(document, (*where, kind), key, value)
        result.append(flat)
    return result


def _matches(entry: Mapping[str, Any], combination: Mapping[str, Any]) -> bool:
    return all(combination.get(k) == v for k, v in entry.items())


# ---------------------------------------------------------------- keys, types, values


def _table(document: Document, where: tuple[str, ...]) -> dict[str, Any]:
    node: Any = document.data
    for part in where:
        node = node.get(part, {}) if isinstance(node, dict) else None
        if not isinstance(node, dict):
            raise document.error(where, f"expected a table, found {_describe(node)}")
    return node


def _flatten(
    document: Document, where: tuple[str, ...], table: Mapping[str, Any]
) -> Iterable[tuple[str, Any]]:
    """(flat key, value) for every parameter; rejects unknown keys and sub-tables. A teacher
    parameter is `teacher_params.NAME` (for every teacher of the grid that takes NAME),
    `teacher_params/TEACHER.NAME` (from the table `teacher_params.TEACHER`: that teacher's
    only) or an alias (`epsilon`); each teacher's constructor checks them later."""
    allowed_top = [*_SPEC_TYPES, *_SUB_TYPES, PARAMS]
    for key, value in table.items():
        if key == PARAMS:
            if not isinstance(value, dict):
                raise document.error((*where, key), f"expected a table, found {_describe(value)}")
            for sub_key, sub_value in value.items():
                if isinstance(sub_value, dict):  # one teacher's own parameters
                    for name, own_value in sub_value.items():
                        yield f"{PARAMS}/{sub_key}.{name}", own_value
                else:
                    yield f"{PARAMS}.{sub_key}", sub_value
        elif key in _SUB_TYPES:
            if not isinstance(value, dict):
                raise document.error((*where, key), f"expected a table, found {_describe(value)}")
            for sub_key, sub_value in value.items():
                if sub_key not in _SUB_TYPES[key]:
                    close = did_you_mean(sub_key, _SUB_TYPES[key])
                    raise document.error(
                        (*where, key, sub_key),
                        f"unknown key{close}; allowed: {', '.join(_SUB_TYPES[key])}",
                    )
                yield f"{key}.{sub_key}", sub_value
        elif key in _SPEC_TYPES or key in _ALIAS_TYPES:
            yield key, value
        else:
            extra = list(_EXPERIMENT_ONLY) if where[0] == "experiment" and len(where) == 2 else []
            close = did_you_mean(key, [*allowed_top, *extra, *_ALIAS_TYPES])
            raise document.error(
                (*where, key), f"unknown key{close}; allowed: {', '.join(allowed_top + extra)}"
            )


def _flat_values(
    document: Document, where: tuple[str, ...], table: Mapping[str, Any]
) -> dict[str, Any]:
    """A table of plain values ([defaults], [scale.NAME]): no axes, every value checked."""
    return {
        key: _check(document, (*where, *_path(key)), key, value)
        for key, value in _flatten(document, where, table)
    }


def _path(key: str) -> tuple[str, ...]:
    """The TOML path of a flat key (`teacher_params/"my.mod:Cls".x` has a dotted teacher)."""
    if key.startswith(PARAMS + "/"):
        teacher, name = key[len(PARAMS) + 1 :].rsplit(".", 1)
        return (PARAMS, teacher, name)
    return tuple(key.split("."))


def _parameter(key: str) -> tuple[str | None, str] | None:
    """(teacher or None for every teacher, parameter name) of a teacher-parameter key."""
    if key in _ALIAS_TYPES:
        return None, key
    if key.startswith(PARAMS + "."):
        return None, key.split(".", 1)[1]
    if key.startswith(PARAMS + "/"):
        _, teacher, name = _path(key)
        return teacher, name
    return None


def _expected_type(key: str) -> Any:
    if key in _ALIAS_TYPES:
        return _ALIAS_TYPES[key]
    if "." in key:
        table, sub = key.split(".", 1)
        return _SUB_TYPES[table][sub]
    return _SPEC_TYPES[key]


def _is_task_list(key: str) -> bool:
    """A key whose value is a list of task names (so a list of strings is one value)."""
    parameter = _parameter(key)
    return key in ("tasks", "eval_tasks") or (
        parameter is not None and parameter[1] in LIST_PARAMETERS
    )


def _is_set_of_tasks(key: str, value: list) -> bool:
    """A list of task names, or for `tasks`/`eval_tasks` also task tables (`{id = ...}`,
    the tasks of a suite that takes them from the experiment)."""
    entry = str | dict if key in ("tasks", "eval_tasks") else str
    return _is_task_list(key) and all(isinstance(v, entry) for v in value)


def _check(document: Document, where: tuple[str, ...], key: str, value: Any) -> Any:
    """The value converted to the parameter's type, or a DSLError saying expected vs found."""
    parameter = _parameter(key)
    if parameter is not None and key not in _ALIAS_TYPES:
        # any TOML scalar (a list of task names for a list parameter); the teacher's
        # constructor checks names, types and ranges
        where = where if where[-1] == parameter[1] else (*where, *_path(key))
        if parameter[1] in LIST_PARAMETERS:
            if isinstance(value, list) and all(isinstance(v, str) for v in value):
                return tuple(value)
            raise document.error(where, f"expected a list of task names, found {_describe(value)}")
        if isinstance(value, str | int | float | bool):
            return value
        raise document.error(
            where, f"expected a string, number or boolean, found {_describe(value)}"
        )
    if (
        key in ("tasks", "eval_tasks")
        and isinstance(value, list)
        and any(isinstance(v, dict) for v in value)
    ):
        return tuple(
            v if isinstance(v, str) else _task_table(document, where, i, v)
            for i, v in enumerate(value)
        )
    expected = _expected_type(key)
    if expected is bool:
        ok = isinstance(value, bool)
        name = "true or false"
    elif expected is int:
        ok = isinstance(value, int) and not isinstance(value, bool)
        name = "an integer"
    elif expected is float:
        ok = isinstance(value, int | float) and not isinstance(value, bool)
        value = float(value) if ok else value
        name = "a number"
    elif expected is str:
        ok = isinstance(value, str)
        name = "a string"
    elif expected == tuple[str, ...]:
        ok = isinstance(value, list) and all(isinstance(v, str) for v in value)
        value = tuple(value) if ok else value
        name = "a list of strings"
    else:  # tuple[int, ...]
        ok = isinstance(value, list) and all(
            isinstance(v, int) and not isinstance(v, bool) for v in value
        )
        value = tuple(value) if ok else value
        name = "a list of integers"
    if not ok:
        where = where if where[-1] == key.split(".")[-1] else (*where, *_path(key))
        raise document.error(where, f"expected {name}, found {_describe(value)}")
    return value


_TASK_TABLE_KEYS = ("id", "name", "kwargs")


def _task_table(
    document: Document, where: tuple[str, ...], index: int, table: dict[str, Any]
) -> dict[str, Any]:
    """A task table of `tasks` (`{id = "CartPole-v1", kwargs = {...}, name = "..."}`), checked:
    an id, an optional name, keyword arguments of numbers, strings, booleans or lists."""
    entry = f"entry {index + 1}"
    if unknown := sorted(set(table) - set(_TASK_TABLE_KEYS)):
        raise document.error(
            where,
            f"{entry}: unknown key {unknown[0]!r}{did_you_mean(unknown[0], _TASK_TABLE_KEYS)}; "
            f"a task table has {', '.join(_TASK_TABLE_KEYS)}",
        )
    if not isinstance(table.get("id"), str) or not table["id"]:
        raise document.error(
            where, f'{entry}: expected an environment id (id = "CartPole-v1"), found {table!r}'
        )
    if "name" in table and (not isinstance(table["name"], str) or not table["name"]):
        raise document.error(where, f"{entry}: expected a task name, found {table['name']!r}")
    kwargs = table.get("kwargs", {})
    if not isinstance(kwargs, dict):
        raise document.error(
            where, f"{entry}: expected a table of keyword arguments, found {kwargs!r}"
        )

    def plain(value: Any) -> bool:
        if isinstance(value, list):
            return all(plain(v) for v in value)
        return isinstance(value, str | int | float | bool)

    for name, value in kwargs.items():
        if not plain(value):
            raise document.error(
                where,
                f"{entry}: keyword argument {name!r}: expected a number, string, boolean or a "
                f"list of them, found {_describe(value)}",
            )
    return dict(table)


def task_definition(entry: str | dict[str, Any]) -> TaskDefinition:
    """The TaskDefinition of a `tasks` entry: an id alone, or a table. A table without a name
    is named by its id and keyword arguments, e.g. `MiniGrid-Empty-5x5-v0(size=8)`."""
    if isinstance(entry, str):
        return TaskDefinition(entry, entry)
    kwargs = entry.get("kwargs", {})
    shown = ", ".join(f"{k}={json.dumps(v)}" for k, v in sorted(kwargs.items()))
    name = entry.get("name") or (f"{entry['id']}({shown})" if kwargs else entry["id"])
    return TaskDefinition.from_dict({"name": name, "env_id": entry["id"], "kwargs": kwargs})


def _experiment_tasks(values: dict[str, Any], fail) -> dict[str, Any]:
    """A suite that takes its tasks from the experiment: `tasks` (and `eval_tasks`) entries
    become the suite's task definitions (tasks first, then the evaluated ones beyond them),
    the two keys their names; the single-task default `task` the first task."""
    if "tasks" not in values:
        raise fail(
            "tasks",
            f"suite {values['suite']!r} takes its tasks from the experiment: give tasks = "
            '["Env-v0", { id = "Env-v0", kwargs = { ... }, name = "..." }] (docs/suites.md)',
        )
    definitions: dict[str, TaskDefinition] = {}
    names: dict[str, tuple[str, ...]] = {}
    for key in ("tasks", "eval_tasks"):
        if key not in values:
            continue
        # an evaluated task written by the name of one of `tasks` is that task (a string is
        # otherwise an environment id)
        listed = [
            definitions[entry]
            if key == "eval_tasks" and isinstance(entry, str) and entry in definitions
            else task_definition(entry)
            for entry in values[key]
        ]
        for definition in listed:
            known = definitions.setdefault(definition.name, definition)
            if known != definition:
                raise fail(
                    key,
                    f"two tasks are named {definition.name!r} with different environments; "
                    "give each a name of its own",
                )
        names[key] = tuple(d.name for d in listed)
    values = {**values, **names, "task_definitions": tuple(definitions.values())}
    return _own_task_defaults(values, names["tasks"])


def _own_task_defaults(values: dict[str, Any], tasks: tuple[str, ...]) -> dict[str, Any]:
    """A suite not built in: the single-task default `task` is its first task, the target
    reward's default `target` its last (JobSpec's defaults are MiniGrid's), and its version is
    recorded."""
    values = {"task": tasks[0], "target": tasks[-1], **values}
    values["suite_version"] = suite_version(values["suite"])
    return values


_CHOICES: dict[str, Any] = {
    "observation": lambda: OBSERVATIONS,
    "reward": lambda: REWARDS,
    "transfer": lambda: TRANSFERS,
    "student.network": lambda: STUDENT_NETWORKS,
    "teacher_ppo.network": lambda: TEACHER_NETWORKS,
    "student.optimizer": lambda: ("adam",),
    "teacher_ppo.optimizer": lambda: ("adam",),
}


def _check_tasks(
    spec: JobSpec, values: dict, fail: Callable[[str, str], DSLError]
) -> tuple[str, ...]:
    """The suite's tasks and the spec's task keys agree (names, no repeats, every teacher task
    evaluated, the target and single task among them); the teacher's tasks."""
    try:
        resolved = get_suite(spec.suite, spec.backend, spec.episode_limit, spec.task_definitions)
    except ValueError as error:  # a suite that cannot be built from its tasks, or a plugin's
        raise fail("tasks" if spec.task_definitions else "suite", str(error)) from None
    suite_tasks = resolved.tasks
    if is_suite_plugin(spec.suite) or takes_tasks_from_experiment(spec.suite):
        # spaces of any shape: can the student's network read them?
        problem = network_problem(spec.student.network, resolved.obs_shape, resolved.frame_shape)
        if problem:
            shape = "x".join(map(str, resolved.obs_shape))
            raise fail(
                "student.network",
                f"network {spec.student.network!r} cannot read the suite's {shape} "
                f"observations ({problem})",
            )
    for key in ("tasks", "eval_tasks"):
        for name in getattr(spec, key):
            if name not in suite_tasks:
                raise fail(
                    key,
                    f"unknown task {name!r} in suite {spec.suite!r}; valid tasks: {', '.join(suite_tasks)}",
                )
        if len(set(getattr(spec, key))) != len(getattr(spec, key)):
            raise fail(key, f"a task is listed twice in {list(getattr(spec, key))}")
    tasks, evaluated = teacher_tasks(spec), evaluation_tasks(spec)
    if missing := [t for t in tasks if t not in evaluated]:
        raise fail(
            "eval_tasks",
            f"every task the teacher can choose must be evaluated (its observations and "
            f"rewards come from the evaluations); not in eval_tasks: {', '.join(missing)}",
        )
    if spec.reward == "target" and "target" not in values and spec.target not in evaluated:
        # the default target (the thesis's KeyCorridor-S3R3) outside a task subset: say so at
        # the key the file wrote, not at the `target` it never wrote
        raise fail(
            "reward",
            f'reward = "target" rewards the teacher for the target task, and the default '
            f"target {spec.target!r} is not among the evaluated tasks ({', '.join(evaluated)}): "
            f'set target = "{evaluated[-1]}" (or another of them)',
        )
    for key, allowed, what, applies in (
        ("task", tasks, "the teacher's tasks", spec.teacher == "none" or not spec.tasks),
        ("target", evaluated, "the evaluated tasks", spec.reward == "target" or not spec.tasks),
    ):
        if not applies:  # e.g. the default target of a subset that does not use the target reward
            continue
        for name in (getattr(spec, key),):
            if name not in suite_tasks:
                raise fail(
                    key,
                    f"unknown task {name!r} in suite {spec.suite!r}; valid tasks: {', '.join(suite_tasks)}",
                )
            if name not in allowed:
                raise fail(
                    key,
                    f"unknown task {name!r}: not one of {what} in suite {spec.suite!r} "
                    f"({', '.join(allowed)})",
                )
    return tasks


def _checked_spec(
    top: dict, subs: dict, scale: str, fail: Callable[[str, str], DSLError]
) -> JobSpec:
    """The spec of a combination's values: the rules are the spec's and its configs' own
    (ConfigError), reported here at the key that set the value."""
    table = None
    try:
        configs = {}
        for table, config in (("student", StudentConfig), ("teacher_ppo", TeacherPPOConfig)):
            configs[table] = config(**subs[table])
        table = None
        return JobSpec(**configs, scale=scale, **top)
    except ConfigError as error:
        raise fail(f"{table}.{error.key}" if table else error.key, str(error)) from None


def _build_spec(
    document: Document,
    where: tuple[str, ...],
    values: dict[str, Any],
    scale: str,
    used: set[str] | None = None,
) -> JobSpec:
    """The job of one combination's `values`. `used` collects the teacher-parameter keys its
    teacher took (a key no teacher of an experiment takes is an error, tscl.experiments.parser.expand)."""

    def fail(key: str, message: str) -> DSLError:
        return document.error((*where, *_path(key)), message)

    teacher = values.get("teacher", JobSpec.teacher)
    params, origin = _teacher_parameters(document, where, values, teacher)
    if used is not None:
        used.update(origin.values())
    values = {k: v for k, v in values.items() if _parameter(k) is None}
    for key, value in values.items():
        if key in _CHOICES and value not in (choices := tuple(_CHOICES[key]())):
            raise fail(key, f"unknown value {value!r}; allowed: {', '.join(choices)}")
    suite = values.get("suite", JobSpec.suite)
    if takes_tasks_from_experiment(suite):
        values = _experiment_tasks(values, fail)
    else:
        for key in ("tasks", "eval_tasks"):
            if any(isinstance(entry, dict) for entry in values.get(key, ())):
                raise fail(
                    key,
                    f"task tables define the tasks of a suite that takes them from the "
                    f"experiment (gymnasium); suite {suite!r} has its own: name them",
                )
        if is_suite_plugin(suite):
            try:
                own = get_suite(suite, values.get("backend", ""), values.get("episode_limit", 0))
            except ValueError as error:  # the object the plugin builds lacks the protocol's
                raise fail("suite", str(error)) from None
            values = _own_task_defaults(values, own.tasks)
    top = {k: v for k, v in values.items() if "." not in k}
    top["teacher_params"] = params
    top["teacher_version"] = (
        builtin_version(teacher) if is_builtin(teacher) else check_plugin(teacher)[1]
    )
    subs = {
        t: {k.split(".", 1)[1]: v for k, v in values.items() if k.startswith(t + ".")}
        for t in SUBTABLES
    }
    spec = _checked_spec(top, subs, scale, fail)
    tasks = _check_tasks(spec, values, fail)
    if is_builtin(spec.teacher):
        # the ranges of a built-in teacher's parameters are its constructor's: checked here, at
        # plan time, instead of failing the job later
        try:
            check_parameters(spec, tasks)
        except TeacherParameterError as error:
            # at the key that set it, or at `teacher` where it was left at its default
            raise fail(origin.get(error.key, "teacher"), str(error)) from None
    return spec


def _teacher_parameters(
    document: Document, where: tuple[str, ...], values: dict[str, Any], teacher: str
) -> tuple[tuple[tuple[str, Any], ...], dict[str, str]]:
    """The teacher's parameters out of a combination's values, checked against its constructor
    and completed at its defaults, and {parameter: the flat key it came from}.

    A key for every teacher (`teacher_params.NAME` or an alias such as `epsilon`) goes to the
    teachers that take NAME (a grid of several teachers shares one table); a teacher's own
    table (`teacher_params.TEACHER.NAME`) is that teacher's and must fit it."""
    shared: dict[str, str] = {}
    own: dict[str, str] = {}
    for key in values:
        parameter = _parameter(key)
        if parameter is None:
            continue
        for_teacher, name = parameter
        if for_teacher is not None and for_teacher != teacher:
            continue
        target = own if for_teacher is not None else shared
        if name in target:
            raise document.error(
                (*where, *_path(key)),
                f"{name!r} is given twice: as {target[name]!r} and as {key!r}",
            )
        target[name] = key
    try:
        cls = teacher_class(teacher) if is_builtin(teacher) else check_plugin(teacher)[0]
        accepted = own_parameters(cls, teacher)
        takes_any = any(p.kind is p.VAR_KEYWORD for p in accepted.values())
        origin = {
            name: key
            for name, key in shared.items()
            if name in accepted or (takes_any and key not in _ALIAS_TYPES)
        }
        origin.update(own)
        params = complete_parameters(teacher, cls, {n: values[k] for n, k in origin.items()})
    except PluginError as error:
        key = origin.get(error.key, f"{PARAMS}.{error.key}") if error.key else "teacher"
        raise document.error((*where, *_path(key)), str(error)) from None
    return tuple(sorted(params.items())), origin


def _describe(value: Any) -> str:
    if isinstance(value, bool):
        return f"boolean {str(value).lower()}"
    if isinstance(value, int):
        return f"integer {value}"
    if isinstance(value, float):
        return f"number {value}"
    if isinstance(value, str):
        return f"string {value!r}"
    if isinstance(value, list | tuple):
        return f"list {list(value)!r}"
    if isinstance(value, dict):
        return "a table"
    return type(value).__name__


# ---------------------------------------------------------------- locating keys in the text


def _decode_error_position(error: tomllib.TOMLDecodeError) -> tuple[int | None, int | None]:
    line = getattr(error, "lineno", None)
    column = getattr(error, "colno", None)
    if line is None:
        match = re.search(r"line (\d+), column (\d+)", str(error))
        if match:
            line, column = int(match.group(1)), int(match.group(2))
    return line, column


_HEADER = re.compile(r"^\[\[?\s*([^\]]+?)\s*\]\]?\s*(#.*)?$")
_ASSIGNMENT = re.compile(r"^([A-Za-z0-9_\-.\"' ]+?)\s*=")


def _split_dotted(text: str) -> tuple[str, ...]:
    return tuple(part.strip().strip("\"'") for part in text.split("."))


def locate(text: str, path: tuple[str, ...]) -> int | None:
    """The line that defines `path` (a table header or a key), else of its nearest enclosing table.

    A light scan of the TOML text (tomllib keeps no positions): good for the files people write.
    """
    table: tuple[str, ...] = ()
    best: int | None = None
    best_depth = -1
    for number, line in enumerate(text.splitlines(), 1):
        stripped = line.strip()
        if header := _HEADER.match(stripped):
            table = _split_dotted(header.group(1))
            depth = min(len(table), len(path))
            if table[:depth] == path[:depth] and depth > best_depth:
                best, best_depth = number, depth
            continue
        if assignment := _ASSIGNMENT.match(stripped):
            key = table + _split_dotted(assignment.group(1))
            depth = min(len(key), len(path))
            if key[:depth] == path[:depth] and len(key) > len(table) and depth > best_depth:
                best, best_depth = number, depth
    return best


# ---------------------------------------------------------------- introspection for docs and errors


def parameter_names() -> list[str]:
    """Every key an experiment may set, dotted for the sub-tables."""
    return [
        *_SPEC_TYPES,
        *_ALIAS_TYPES,
        *(f"{t}.{f.name}" for t, c in SUBTABLES.items() for f in dataclasses.fields(c)),
    ]
