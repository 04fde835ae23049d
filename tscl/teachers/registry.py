"""The teachers by name, each listed once, and how a job's spec becomes a teacher.

A teacher class is constructed as `Class(tasks, **parameters)`: `tasks` is the tuple of task
names it chooses among. Its other parameters come from one place, the job's `teacher_params`
(an experiment's `teacher_params` table, or the thesis teachers' top-level aliases such as
`epsilon`; tscl/experiments/parser.py), checked against the constructor when the file is read, so a teacher
sees its own parameters and nothing else of the job. A few parameters describe the job rather
than the teacher and are passed from the spec by name (JOB_PARAMETERS: the single-task
teacher's `task`, the PPO teacher's `observation`, `teacher_ppo`, `seed`, `teacher_steps`),
and one is built here: `pca_basis`, the PCA observation's basis (tscl/teachers/pca.py), fitted
from the spec (or read back from the job's folder) when the job observes "pca"."""

from __future__ import annotations

import inspect
from pathlib import Path
from typing import Any

from tscl import ALGORITHM_VERSION
from tscl.foundation import plugins
from tscl.foundation.plugins import PluginError
from tscl.teachers.base import JobParameters, Teacher

# The one teacher parameter whose value is a list (of task names); every other is a scalar.
LIST_PARAMETERS = ("sequence",)

# name in experiment files -> "module:Class", imported only when a job makes one (the PPO
# teacher imports torch; checking an experiment file does not).
TEACHERS: dict[str, str] = {
    "none": "tscl.teachers.base:SingleTaskTeacher",
    "uniform": "tscl.teachers.base:UniformTeacher",
    "lp": "tscl.teachers.heuristics:LearningProgressTeacher",
    "thompson": "tscl.teachers.heuristics:ThompsonTeacher",
    "window": "tscl.teachers.heuristics:WindowTeacher",
    "sequence": "tscl.teachers.heuristics:SequenceTeacher",
    "ppo": "tscl.teachers.ppo_teacher:PPOTeacher",
    "plr": "tscl.teachers.replay:PrioritizedReplayTeacher",
    "exp3": "tscl.teachers.bandits:Exp3Teacher",
    "exp3s": "tscl.teachers.bandits:Exp3STeacher",
    "learnability": "tscl.teachers.learnability:LearnabilityTeacher",
}
# Constructor parameters that are the job's, not the teacher's own: passed from the spec by
# name, never set in teacher_params, not recorded there.
JOB_PARAMETERS = ("task", "observation", "teacher_ppo", "seed", "teacher_steps", "pca_basis")


PROTOCOL = ("choose", "update", "state_dict", "load_state_dict")
ENTRY_POINT_GROUP = "tscl.teachers"


def is_builtin(name: str) -> bool:
    return name in TEACHERS


def installed_plugins() -> dict[str, str]:
    """Entry points of installed packages, group `tscl.teachers`: {name: "module:Class"}."""
    return plugins.installed_plugins(ENTRY_POINT_GROUP)


def teacher_path(name: str) -> str:
    """ "module:Class" of a built-in name, an installed plugin's name or a path as given."""
    if name in TEACHERS:
        return TEACHERS[name]
    installed_names = installed_plugins() if ":" not in name else {}
    if name in installed_names:
        return installed_names[name]
    if ":" not in name:
        installed = f"; installed: {', '.join(installed_names)}" if installed_names else ""
        raise PluginError(
            f"unknown teacher {name!r}; built-in: {', '.join(TEACHERS)}{installed}; or a class "
            'of your own as "package.module:ClassName"'
        )
    return name


def teacher_class(name: str) -> type:
    return plugins.import_class("teacher", name, teacher_path(name))


def check_plugin(name: str) -> tuple[type, str]:
    """The plugin's class and its declared version, once its methods are checked (its
    parameters: `complete_parameters`); a PluginError says what is wrong."""
    cls = teacher_class(name)
    plugins.check_methods("teacher", name, cls, PROTOCOL, "tscl/teachers/base.py, docs/teachers.md")
    return cls, plugins.declared_version("teacher", name, cls, "its choices change")


def builtin_version(name: str, algorithm_version: int = ALGORITHM_VERSION) -> str:
    """The version a built-in teacher has under `algorithm_version` ("" for most: the one they
    always had). A built-in teacher whose choices change declares a new `version`, as a plugin
    does, and the algorithm version it came with (`version_since_algorithm`): its jobs get new
    ids, the rows of the two versions never mix, the other teachers' ids stay, and an older
    algorithm version's jobs keep the ids they had (`tscl report --algorithm-version`)."""
    cls = teacher_class(name)
    if algorithm_version < getattr(cls, "version_since_algorithm", 0):
        return ""
    return str(getattr(cls, "version", ""))


_SCALARS = (bool, int, float, str)


def own_parameters(cls: type, name: str | None = None) -> dict[str, inspect.Parameter]:
    """The constructor parameters of `cls` (the teacher `name`) that teacher_params sets: after
    `tasks`, less the job's (JOB_PARAMETERS)."""
    parameters = dict(inspect.signature(cls).parameters)
    if not parameters or next(iter(parameters)) != "tasks":
        raise PluginError(
            f"teacher {name or cls.__qualname__!r}: the constructor's first parameter must be "
            "`tasks`"
        )
    return {n: p for n, p in list(parameters.items())[1:] if n not in JOB_PARAMETERS}


def complete_parameters(name: str, cls: type, params: dict[str, Any]) -> dict[str, Any]:
    """`params` checked against the constructor of `cls` (names, required ones, and a value's
    type against its default's), with every parameter left out filled in at its default: the
    job id records the values the teacher runs with, so writing a default out or leaving it
    out is the same job. A PluginError says what is wrong."""
    accepted = own_parameters(cls, name)
    names = ["tasks", *accepted]
    takes_any = any(p.kind is p.VAR_KEYWORD for p in accepted.values())
    for key in params:
        if key not in accepted and not takes_any:
            raise PluginError(
                f"teacher {name!r} takes no parameter {key!r}; its parameters: "
                + (", ".join(n for n in names[1:]) or "none"),
                key,
            )
    required = [
        n for n, p in accepted.items()
        if p.default is p.empty and p.kind not in (p.VAR_KEYWORD, p.VAR_POSITIONAL)
    ]  # fmt: skip
    if absent := [n for n in required if n not in params]:
        raise PluginError(f"teacher {name!r} needs teacher_params {', '.join(absent)} (no default)")
    complete = {}
    for key, parameter in accepted.items():
        if parameter.kind in (parameter.VAR_KEYWORD, parameter.VAR_POSITIONAL):
            continue
        default = parameter.default
        if key not in params:
            listed = key in LIST_PARAMETERS and isinstance(default, tuple)  # `sequence`
            if default is not None and not isinstance(default, _SCALARS) and not listed:
                raise PluginError(
                    f"teacher {name!r}: the default of {key!r} must be a number, string, "
                    "boolean or None, so that the job id can record it"
                )
            complete[key] = default
            continue
        value = params[key]
        if default is not parameter.empty and default is not None:
            expected, found = _kind(default), _kind(value)
            if expected == "a number" and found == "an integer":
                value = float(value)  # 1 and 1.0 are the same parameter, and the same job id
            elif found != expected:
                raise PluginError(
                    f"teacher {name!r}: expected {expected} (as its default {default!r}), "
                    f"found {value!r}",
                    key,
                )
        complete[key] = value
    complete.update({k: v for k, v in params.items() if k not in complete})  # **kwargs
    return complete


def _kind(value: Any) -> str:
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, int):
        return "an integer"
    if isinstance(value, float):
        return "a number"
    if isinstance(value, str):
        return "a string"
    return f"a {type(value).__name__}"


def make_teacher(
    spec: JobParameters, tasks: tuple[str, ...], folder: Path | None = None
) -> Teacher:
    """The teacher of `spec` over `tasks`: `Class(tasks, **job parameters, **teacher_params)`.
    `folder`: where the job keeps files it derives from its spec (the PCA basis); None keeps
    them in memory only."""
    cls = teacher_class(spec.teacher)
    names = list(inspect.signature(cls).parameters)[1:]
    job: dict[str, Any] = {}
    for name in (n for n in names if n in JOB_PARAMETERS):
        job[name] = _pca_basis(spec, folder) if name == "pca_basis" else getattr(spec, name)
    return cls(tasks, **job, **dict(spec.teacher_params))


def check_parameters(spec: JobParameters, tasks: tuple[str, ...]) -> None:
    """Check the ranges of a built-in teacher's parameters at plan time, as its constructor
    does (a TeacherParameterError naming the key): by building it, or, where building is not
    cheap (the PPO teacher's networks), by the class's own `check_parameters`."""
    cls = teacher_class(spec.teacher)
    check = getattr(cls, "check_parameters", None)
    if check is not None:
        check(**dict(spec.teacher_params))
    else:
        make_teacher(spec, tasks)


def _pca_basis(spec: JobParameters, folder: Path | None) -> Any:
    if spec.observation != "pca":
        return None
    from tscl.teachers.pca import load_or_fit

    return load_or_fit(spec, folder)
