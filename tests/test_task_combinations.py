"""`tasks`, `eval_tasks`, `target`, `sequence`, `reward` and `task` in every combination that
docs/experiments.md allows or forbids (docs/testing.md, "Seams"): each rule is two-sided, so
each has a case that passes it and one that breaks it, and the cases that pass are checked for
what the job then is. The last test runs a held-out target (evaluated, rewarded on, never
chosen) end to end.

The rules (tscl/experiments/parser.py): every task of `tasks`, `eval_tasks`, `sequence`, `task` and `target`
is a task of the suite; `tasks` and `eval_tasks` list no task twice (`sequence` may); the
evaluated tasks include the teacher's; `sequence` and the `none` teacher's `task` are among the
teacher's tasks; the target is among the evaluated tasks where it is used (the `target`
reward), and among the suite's always when no subset is given.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError
from tscl.job import loop as curriculum
from tscl.rl.config import StudentConfig

TWO = '["Empty-5x5", "DoorKey-5x5"]'
WITH_TARGET = '["Empty-5x5", "DoorKey-5x5", "Empty-8x8"]'

# (the experiment's lines, what the job's spec must then hold)
ALLOWED = [
    ("", {"tasks": (), "eval_tasks": (), "target": "KeyCorridor-S3R3"}),  # the thesis
    (f"tasks = {TWO}", {"tasks": ("Empty-5x5", "DoorKey-5x5"), "eval_tasks": ()}),
    # a subset with the default target: unused by the source reward, so not checked
    (f'tasks = {TWO}\nreward = "source"', {"target": "KeyCorridor-S3R3"}),
    (f'tasks = {TWO}\nreward = "progress"', {"reward": "progress"}),
    (f'tasks = {TWO}\nreward = "target"\ntarget = "DoorKey-5x5"', {"target": "DoorKey-5x5"}),
    # the held-out target: evaluated and rewarded on, never chosen
    (f'tasks = {TWO}\neval_tasks = {WITH_TARGET}\nreward = "target"\ntarget = "Empty-8x8"',
     {"target": "Empty-8x8", "eval_tasks": ("Empty-5x5", "DoorKey-5x5", "Empty-8x8")}),
    # evaluated beyond the teacher's tasks with the source reward: the sum over all evaluated
    (f"tasks = {TWO}\neval_tasks = {WITH_TARGET}", {"reward": "source"}),
    # eval_tasks in another order than tasks
    (f'tasks = {TWO}\neval_tasks = ["DoorKey-5x5", "Empty-5x5"]', {}),
    ('reward = "target"\ntarget = "FourRooms"', {"target": "FourRooms"}),
    (f'tasks = {TWO}\nteacher = "sequence"\nsequence = ["DoorKey-5x5", "Empty-5x5", "DoorKey-5x5"]',
     {"sequence": ("DoorKey-5x5", "Empty-5x5", "DoorKey-5x5")}),  # a task may come back
    (f'tasks = {TWO}\nteacher = "none"\ntask = "DoorKey-5x5"', {"task": "DoorKey-5x5"}),
    # a subset's teacher other than none does not use `task`: its default is not checked
    ('tasks = ["DoorKey-5x5"]\nteacher = "lp"', {"task": "Empty-5x5"}),
]  # fmt: skip

# (the experiment's lines, the key the error names, a part of its message)
FORBIDDEN = [
    ('tasks = ["Empty-5x5", "Nowhere"]', "tasks", "unknown task 'Nowhere'"),
    ('eval_tasks = ["Empty-5x5", "Nowhere"]', "eval_tasks", "unknown task 'Nowhere'"),
    (f'tasks = {TWO}\neval_tasks = ["Empty-5x5", "Empty-5x5", "DoorKey-5x5"]', "eval_tasks",
     "listed twice"),
    (f"tasks = {TWO}\neval_tasks = [\"Empty-5x5\"]", "eval_tasks", "not in eval_tasks: DoorKey-5x5"),
    # without `tasks` the teacher chooses among all 18: a subset of them evaluated is too few
    ('eval_tasks = ["Empty-5x5"]', "eval_tasks", "not in eval_tasks"),
    (f'tasks = {TWO}\nreward = "target"\ntarget = "Empty-8x8"', "target",
     "not one of the evaluated tasks"),
    (f'tasks = {TWO}\neval_tasks = {WITH_TARGET}\nreward = "target"\ntarget = "FourRooms"',
     "target", "not one of the evaluated tasks"),
    ('target = "Nowhere"', "target", "unknown task 'Nowhere'"),
    (f'tasks = {TWO}\nreward = "target"\ntarget = "Nowhere"', "target", "unknown task"),
    (f'tasks = {TWO}\neval_tasks = {WITH_TARGET}\nteacher = "sequence"\nsequence = ["Empty-8x8"]',
     "sequence", "not one of the teacher's tasks"),  # evaluated, but not the teacher's to choose
    (f'tasks = {TWO}\nteacher = "sequence"', "teacher", "needs a non-empty list"),
    ('teacher = "sequence"\nsequence = ["Nowhere"]', "sequence", "unknown task 'Nowhere'"),
    (f'tasks = {TWO}\neval_tasks = {WITH_TARGET}\nteacher = "none"\ntask = "Empty-8x8"', "task",
     "not one of the teacher's tasks"),
    ('teacher = "none"\ntask = "Nowhere"', "task", "unknown task 'Nowhere'"),
]  # fmt: skip


def spec_of(lines: str):
    (job,) = expand(Document.parse(f"[experiment.a]\n{lines}\n"), "thesis")
    return job.spec


@pytest.mark.parametrize(("lines", "expected"), ALLOWED)
def test_an_allowed_combination_is_the_job_it_says(lines, expected):
    spec = spec_of(lines)
    for key, value in expected.items():
        found = spec.teacher_parameter(key) if key == "sequence" else getattr(spec, key)
        assert found == value, key


@pytest.mark.parametrize(("lines", "key", "message"), FORBIDDEN)
def test_a_forbidden_combination_is_an_error_at_its_key(lines, key, message):
    with pytest.raises(DSLError) as error:
        spec_of(lines)
    text = str(error.value)
    assert f"experiment.a.{key}:" in text and message in text, text


def test_a_held_out_target_is_evaluated_and_rewarded_but_never_chosen():
    spec = spec_of(
        f'tasks = {TWO}\neval_tasks = {WITH_TARGET}\nreward = "target"\ntarget = "Empty-8x8"\n'
        'teacher = "uniform"'
    )
    micro = StudentConfig(number_of_actors=2, unroll_length=8, hidden_sizes=(8,))
    spec = dataclasses.replace(spec, teacher_steps=6, student_steps=16, eval_episodes=2,
                               final_eval_seeds=1, student=micro)  # fmt: skip
    for _, record in curriculum.run(spec):
        assert record.task in ("Empty-5x5", "DoorKey-5x5")
        assert len(record.action_probabilities) == 2  # the teacher's tasks only
        returns = {e.task: e.mean_return for e in record.evals}
        assert list(returns) == ["Empty-5x5", "DoorKey-5x5", "Empty-8x8"]
        assert record.teacher_reward == returns["Empty-8x8"]
    assert not np.isnan(record.teacher_reward)
