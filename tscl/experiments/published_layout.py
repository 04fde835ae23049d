"""The published layout of a job's spec: how the store's spec.json and the job id lay a spec out,
and reading that layout back. The one home of what keeps published ids and older stores valid.

In memory a job has one home for its teacher's parameters, `teacher_params`, and a worker or a
Ray task gets that form (`JobSpec.to_dict`). The jobs of the thesis's teachers were published
(algorithm version 2) with those parameters as top-level keys, every such key present for every
job, at its default where the job's teacher has no such parameter; the keys added to the spec
since are left out of the id at their default. This module turns a spec's plain form into that
layout (`stored_layout`, `identity_layout`) and either form back into the plain one (`plain`).

A teacher's parameters and their defaults are its constructor's (tscl/teachers/registry.py,
`own_parameters`); written here are only which teachers have the published layout and the
value a top-level key takes in the spec of a job whose teacher has no such parameter.
"""

from __future__ import annotations

import functools
import json
from typing import Any

from tscl.teachers.registry import own_parameters, teacher_class

# The built-in teachers of the published layout; the later ones (the teacher zoo) keep their
# parameters in `teacher_params`, as a plugin does.
PUBLISHED_LAYOUT_TEACHERS = ("none", "uniform", "lp", "thompson", "window", "sequence", "ppo")

# Keys added after the version-2 job ids were first published: at their default they are left
# out of the id, so adding them did not change the id of any job that does not use them.
OMITTED_AT_DEFAULT = {
    "": ("tasks", "eval_tasks", "teacher_params", "teacher_version", "task_definitions",
         "suite_version"),
    "student": ("micro_batch",),
    "teacher_ppo": ("micro_batch", "shared_torso", "value_normalization"),
}  # fmt: skip


@functools.cache
def teacher_defaults(teacher: str) -> dict[str, Any]:
    """{parameter: default} of a published-layout teacher, from its constructor."""
    return {
        name: parameter.default
        for name, parameter in own_parameters(teacher_class(teacher)).items()
    }


# The layout's top-level teacher keys (every parameter of a published-layout teacher), each
# with the value the stored spec gives it where the job's teacher takes no such parameter: as
# published (version 2), so that the ids of those jobs do not follow a teacher's default. A
# job's own teacher's values come from its `teacher_params`, completed from its constructor.
TOP_LEVEL_FILLERS: dict[str, Any] = {
    "alpha": 0.5, "fast_alpha": 0.5, "slow_alpha": 0.1, "pca_components": 16, "pca_rounds": 8,
    "window": 10, "buffer_size": 10, "epsilon": 0.0, "sequence": (), "switch_rule": "every",
    "switch_every": 100, "switch_threshold": 0.5,
}  # fmt: skip


def top_level_keys() -> dict[str, Any]:
    """{name: the value of a job whose teacher takes no such parameter} (TOP_LEVEL_FILLERS)."""
    return TOP_LEVEL_FILLERS


def stored_layout(plain: dict[str, Any]) -> dict[str, Any]:
    """The spec's plain form (JobSpec.to_dict) as the store keeps it (spec.json, the jobs
    table's `spec`): a published-layout teacher's parameters as top-level keys."""
    data = dict(plain)
    params = dict(data["teacher_params"])
    published = data["teacher"] in PUBLISHED_LAYOUT_TEACHERS
    for name, default in top_level_keys().items():
        value = params[name] if published and name in params else default
        data[name] = json.loads(json.dumps(value))
    if published:
        data["teacher_params"] = []
    return data


def identity_layout(plain: dict[str, Any], defaults: dict[str, Any], same_backends: bool) -> str:
    """What the job id hashes: the stored layout, canonical JSON, with the keys added since the
    ids were published left out at their default (`defaults`: a default spec's plain form),
    the "no preset" scale as the "" it was published with, and `backend` as the default where
    the suite's backends compute the same results (`same_backends`)."""
    data = stored_layout(plain)
    reference = stored_layout(defaults)
    if data["scale"] == "none":
        data["scale"] = ""
    if same_backends:
        data["backend"] = ""
    for table, keys in OMITTED_AT_DEFAULT.items():
        node, default = (data[table], reference[table]) if table else (data, reference)
        for key in keys:
            if node[key] == default[key]:
                del node[key]
    return json.dumps(data, sort_keys=True, separators=(",", ":"))


def plain(data: dict[str, Any]) -> dict[str, Any]:
    """A spec in either layout (the store's, or the plain form a worker gets) as the plain form's
    keys: a published-layout teacher's top-level parameters back into `teacher_params`, the
    other teachers' top-level keys (their defaults) dropped."""
    data = dict(data)
    params = dict(data.pop("teacher_params", ()))
    top_level = {k: data.pop(k) for k in top_level_keys() if k in data}
    teacher = data.get("teacher", "none")
    if teacher in PUBLISHED_LAYOUT_TEACHERS:
        own = teacher_defaults(teacher)
        params.update({k: v for k, v in top_level.items() if k in own})
    data["teacher_params"] = tuple(params.items())
    return data
