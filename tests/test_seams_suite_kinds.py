"""Every key a file sets reaches the job for every kind of suite (docs/testing.md, "Seams"):
MiniGrid, football, a gymnasium task set (`tasks` tables) and a plugin suite
(examples/corridor_suite.py) each get their own defaults from the parser (football's student
and scenarios from its suite's defaults, a task set's first task as `task` and its last as
`target`, a plugin's version), which tests/test_seams_parameters.py, built on MiniGrid specs,
does not follow from the file.

For each kind and each key of `CASES`: the value written in the file is the spec's, the job id
changes with it, and writing the value the parser would have filled in gives the very job of
the file without the line. For the kinds a micro job can run without the football extra, a
changed key that the job reads changes its rows. `test_every_key_has_a_case_or_a_reason` fails
when the parser gains a key that is in neither `CASES` nor `KIND_INDEPENDENT`.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import pytest
from helpers import TIMING_COLUMNS

from tscl.experiments.parser import Document, expand, parameter_names

ROOT = Path(__file__).resolve().parent.parent
# the same micro budget and student for every kind, so that a job of each runs in a second or
# two (in the experiment, not a scale: a scale's budget overrides the file's, docs/experiments.md)
MICRO = {"teacher_steps": "2", "student_steps": "16", "student.number_of_actors": "2", "student.unroll_length": "8",
         "student.minibatches": "1", "student.hidden_sizes": "[[8]]", "eval_episodes": "1",
         "final_eval_seeds": "0"}  # fmt: skip
# each kind's experiment (key -> TOML value) and its two tasks
KINDS = {
    "minigrid": ({"teacher": '"lp"', "tasks": '["Empty-5x5", "Empty-6x6"]'}, ("Empty-5x5", "Empty-6x6")),
    "football": ({"suite": '"football"', "teacher": '"lp"', "tasks": '["Empty Goal Close", "Run to Score"]'},
                 ("Empty Goal Close", "Run to Score")),
    "gymnasium": ({"suite": '"gymnasium"', "teacher": '"lp"',
                   "tasks": '[{ id = "MiniGrid-Empty-5x5-v0", name = "E5" }, '
                            '{ id = "MiniGrid-Empty-5x5-v0", kwargs = { size = 6 }, name = "E6" }]'},
                  ("E5", "E6")),
    "plugin": ({"suite": '"corridor_suite:CorridorSuite"', "teacher": '"lp"'},
               ("corridor-4", "corridor-8")),
}  # fmt: skip
# each kind's task to evaluate beyond its two: (its TOML entry, its name)
EXTRA_EVALUATED = {
    "minigrid": ('"DoorKey-5x5"', "DoorKey-5x5"),
    "football": ('"Empty Goal"', "Empty Goal"),
    "gymnasium": ('{ id = "MiniGrid-DoorKey-5x5-v0", name = "D5" }', "D5"),
    "plugin": ('"corridor-16"', "corridor-16"),
}
# key -> (the keys that make it matter, its changed value from the kind's two tasks)
TARGET = {"teacher": '"ppo"', "reward": '"target"'}
CASES = {
    "task": ({"teacher": '"none"'}, lambda tasks: tasks[1]),
    # MiniGrid's and football's default targets (KeyCorridor-S3R3, 11 vs 11 hard) are not among
    # two tasks: there the context names the second, as a user must (the parser says so)
    "target": (TARGET, lambda tasks: tasks[0]),
    # a curriculum evaluates at least its tasks: here one more (EXTRA_EVALUATED)
    "eval_tasks": ({}, None),
    "transfer": ({}, lambda tasks: "reward"),
    "seed": ({}, lambda tasks: 5),
    "teacher_steps": ({}, lambda tasks: 3),
    "student_steps": ({}, lambda tasks: 32),
    "eval_episodes": ({}, lambda tasks: 2),
    "eval_every": ({}, lambda tasks: 2),
    "final_eval_seeds": ({}, lambda tasks: 1),
    "episode_limit": ({}, lambda tasks: 5),
    "student.learning_rate": ({}, lambda tasks: 0.0123),
    "student.discount": ({}, lambda tasks: 0.9),
    "student.unroll_length": ({}, lambda tasks: 16),
    "student.number_of_actors": ({}, lambda tasks: 3),
    "student.epochs": ({}, lambda tasks: 3),
    "student.entropy_loss_coefficient": ({}, lambda tasks: 0.3),
    "student.value_loss_coefficient": ({}, lambda tasks: 0.7),
    "student.gradient_norm_clip": ({}, lambda tasks: 0.3),
    "student.gae_lambda": ({}, lambda tasks: 0.8),
    "student.clipping_range": ({}, lambda tasks: 0.3),
    "student.normalize_advantage": ({}, lambda tasks: False),
}
# Keys the parser reads the same way whatever the suite (no suite default of its own in
# the suite's class or a plugin): tests/test_seams_parameters.py follows each from the spec.
KIND_INDEPENDENT = {
    "suite": "the kind itself",
    "backend": "a suite's engine: each kind's own test (tests/test_football_job.py, test_minigrid_backend.py)",
    "teacher": "the teacher registry, the same for every suite",
    "observation": "teacher side", "reward": "teacher side", "tasks": "each kind's base above",
    "student.minibatches": "the micro student's (1) in every base", "student.hidden_sizes": "as above",
    "student.network": "each suite's own network; tests/test_eval_paths.py crosses them",
    "student.micro_batch": "float rounding only (tests/test_seams_parameters.py)",
    "student.optimizer": "one valid value", "student.linear_learning_rate_schedule": "refused",
}  # fmt: skip
TEACHER_KEYS = {k for k in parameter_names() if k.startswith("teacher_ppo.")} | {
    "alpha",
    "fast_alpha",
    "slow_alpha",
    "pca_components",
    "pca_rounds",
    "window",
    "buffer_size",
    "epsilon",
    "sequence",
    "switch_rule",
    "switch_every",
    "switch_threshold",
}  # fmt: skip  (the teachers' parameters: no suite sets them)


@pytest.fixture(autouse=True)
def _examples_on_path(monkeypatch):
    monkeypatch.syspath_prepend(str(ROOT / "examples"))  # the plugin suite's module


def toml(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'"{value}"'
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml(v) for v in value) + "]"
    return repr(value)


def job(kind: str, *layers: dict[str, str]):
    """The one job of kind `kind`'s experiment with `layers` of keys over it (later wins)."""
    values = {**KINDS[kind][0], **MICRO}
    for layer in layers:
        values.update(layer)
    text = "[experiment.x]\n" + "".join(f"{k} = {v}\n" for k, v in values.items())
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the micro budget's rounding to whole rollouts
        (only,) = expand(Document.parse(text), None)
    return only


def value_of(planned, key: str):
    found = planned.spec.flat()[key]
    return list(found) if isinstance(found, tuple) else found


@pytest.mark.parametrize("key", CASES)
@pytest.mark.parametrize("kind", KINDS)
def test_a_written_value_is_the_jobs_and_a_written_default_is_the_same_job(kind, key):
    context, changed = CASES[key]
    tasks = KINDS[kind][1]
    if key == "target" and kind in ("minigrid", "football"):
        context = {**context, "target": toml(tasks[1])}
    if key == "eval_tasks":
        entry, name = EXTRA_EVALUATED[kind]
        value, text = [*tasks, name], "[" + ", ".join([*map(toml, tasks), entry]) + "]"
    else:
        value = changed(tasks)
        text = toml(value)
    base = job(kind, context)
    written = job(kind, context, {key: text})
    assert value_of(written, key) == value
    assert written.job_id != base.job_id
    # the value the parser filled in, written out: the same job (its defaults are the file's)
    default = job(kind, context, {key: toml(value_of(base, key))})
    assert (default.job_id, default.spec) == (base.job_id, base.spec)


def test_each_kind_gets_its_own_defaults():
    """What the parser fills in differs by kind: the cases above compare against these."""
    assert job("minigrid").spec.student.unroll_length == 8  # the micro student's
    assert job("minigrid", {"teacher": '"none"'}).spec.task == "Empty-5x5"  # JobSpec's default
    football = job("football", {"teacher": '"none"'})
    assert (
        football.spec.task == "Empty Goal Close"
        and football.spec.student.network == "gfootball-cnn"
    )
    gym = job("gymnasium", TARGET)
    assert (gym.spec.task, gym.spec.target) == ("E5", "E6")  # its first task and its last
    assert job("plugin").spec.suite_version == "1"  # examples/corridor_suite.py's


def test_every_key_has_a_case_or_a_reason():
    missing = set(parameter_names()) - set(CASES) - set(KIND_INDEPENDENT) - TEACHER_KEYS
    assert not missing, f"give each a case in CASES or a reason in KIND_INDEPENDENT: {missing}"


@pytest.mark.slow  # nine micro jobs, two each: 15-25 s
@pytest.mark.parametrize("kind", ["minigrid", "gymnasium", "plugin"])
@pytest.mark.parametrize("key", ["eval_episodes", "student.learning_rate", "episode_limit"])
def test_a_changed_key_changes_the_rows_of_every_kind_that_runs_here(kind, key, tmp_path):
    """The micro job of each kind, with and without the change: its evaluations or its
    training rows differ (football's: tests/test_football_job.py, which needs the extra)."""
    from tscl.job.runner import run_job
    from tscl.job.store import JobStore

    context, changed = CASES[key]
    rows = []
    for planned in (job(kind, context), job(kind, context, {key: toml(changed(KINDS[kind][1]))})):
        assert run_job(planned.spec, tmp_path, planned.experiments) == "done"
        store = JobStore(tmp_path, planned.job_id)
        found = []
        for table in ("evals", "train"):
            found += [{k: v for k, v in row.items() if k not in TIMING_COLUMNS | {"job_id"}}
                      for row in store.rows(table).to_pylist()]  # fmt: skip
        rows.append(found)
    assert rows[0] != rows[1]
