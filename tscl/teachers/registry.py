"""The teachers by name, each listed once, and how a job's spec becomes a teacher.

A teacher class is constructed as `Class(tasks, **parameters)`: `tasks` is the tuple of task
names it chooses among, and each further constructor parameter is read from the job's spec by
its name (`epsilon`, `window`, `teacher_ppo`, ...), so a teacher sees its own parameters and
nothing else of the job. One parameter is built here instead: `pca_basis`, the PCA
observation's basis (tscl/teachers/pca.py), fitted from the spec (or read back from the job's
folder) when the job observes "pca".
"""

from __future__ import annotations

import dataclasses
import importlib
import inspect
from pathlib import Path
from typing import Any

from tscl.spec import JobSpec
from tscl.teachers.base import Teacher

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
}
_BUILT_HERE = ("pca_basis",)


def teacher_class(name: str) -> type:
    module, _, attribute = TEACHERS[name].partition(":")
    return getattr(importlib.import_module(module), attribute)


def teacher_parameters(cls: type) -> tuple[str, ...]:
    """The names of the constructor parameters of `cls` after `tasks`."""
    names = tuple(inspect.signature(cls).parameters)
    if not names or names[0] != "tasks":
        raise TypeError(f"{cls.__qualname__}'s first constructor parameter must be `tasks`")
    return names[1:]


def make_teacher(spec: JobSpec, tasks: tuple[str, ...], folder: Path | None = None) -> Teacher:
    """The teacher of `spec` over `tasks`. `folder`: where the job keeps files it derives from
    its spec (the PCA basis); None keeps them in memory only."""
    cls = teacher_class(spec.teacher)
    fields = {f.name for f in dataclasses.fields(JobSpec)}
    parameters: dict[str, Any] = {}
    for name in teacher_parameters(cls):
        if name == "pca_basis":
            parameters[name] = _pca_basis(spec, folder)
        elif name in fields:
            parameters[name] = getattr(spec, name)
        else:
            raise TypeError(
                f"{cls.__qualname__} takes {name!r}, which is neither a key of the job's spec "
                f"nor one of {_BUILT_HERE}"
            )
    return cls(tasks, **parameters)


def _pca_basis(spec: JobSpec, folder: Path | None) -> Any:
    if spec.observation != "pca":
        return None
    from tscl.teachers.pca import load_or_fit

    return load_or_fit(spec, folder)
