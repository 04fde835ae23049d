"""One home for every teacher's parameters (docs/teachers.md, "Teacher parameters").

A job keeps its teacher's constructor parameters in `teacher_params`, whatever the teacher; an
experiment gives them in its `teacher_params` table, in a teacher's own table
(`[experiment.NAME.teacher_params.TEACHER]`) or, for the thesis's teachers, as the top-level
keys they always had (`epsilon = 0.1`). The store and the job id keep the layout the thesis's
jobs were published with, so that no published id moves.
"""

from __future__ import annotations

import inspect
import json
import sys
from pathlib import Path

import pytest

from tscl.dsl import Document, expand
from tscl.errors import DSLError
from tscl.spec import THESIS_TEACHER_PARAMETERS, TOP_LEVEL_TEACHER_KEYS, JobSpec
from tscl.teachers.registry import own_parameters, teacher_class

EXAMPLES = Path(__file__).parent.parent / "examples"
PLUGIN = "weakest_task_teacher:WeakestTask"  # examples/: one parameter, `explore`


@pytest.fixture
def plugin(monkeypatch):
    monkeypatch.syspath_prepend(str(EXAMPLES))
    yield
    sys.modules.pop("weakest_task_teacher", None)


def jobs_of(body: str) -> list:
    return expand(Document.parse(f'[experiment.a]\ntasks = ["Empty-5x5", "DoorKey-5x5"]\n{body}'))


@pytest.mark.parametrize("teacher", THESIS_TEACHER_PARAMETERS)
def test_the_stored_layout_names_each_thesis_teachers_constructor_parameters(teacher):
    """spec.py's table of the thesis teachers' parameters and defaults is their constructors'."""
    parameters = own_parameters(teacher_class(teacher))
    assert tuple(parameters) == THESIS_TEACHER_PARAMETERS[teacher]
    for name, parameter in parameters.items():
        assert parameter.default is not inspect.Parameter.empty, name
        assert parameter.default == TOP_LEVEL_TEACHER_KEYS[name], name


def test_every_spelling_of_a_thesis_teachers_parameter_is_one_job():
    spellings = [
        "alpha = 0.3",
        "teacher_params = {alpha = 0.3}",
        "teacher_params.alpha = 0.3",
        "[experiment.a.teacher_params.ppo]\nalpha = 0.3",
    ]
    ids = {jobs_of(f'teacher = "ppo"\n{text}')[0].job_id for text in spellings}
    assert len(ids) == 1


def test_the_store_keeps_the_published_layout_and_reads_it_back():
    (job,) = jobs_of('teacher = "window"\nwindow = 4\nepsilon = 0.2')
    stored = json.loads(job.spec.canonical_json())
    # every top-level key present, the window teacher's at its values, the others at defaults
    assert {k: stored[k] for k in TOP_LEVEL_TEACHER_KEYS} == {
        **{k: json.loads(json.dumps(v)) for k, v in TOP_LEVEL_TEACHER_KEYS.items()},
        "window": 4,
        "epsilon": 0.2,
    }
    assert stored["teacher_params"] == []
    assert JobSpec.from_dict(stored) == job.spec
    assert JobSpec.from_dict(stored).job_id == job.job_id


def test_a_table_teachers_parameters_stay_in_teacher_params():
    (job,) = jobs_of('teacher = "plr"\nteacher_params = {temperature = 0.3}')
    stored = json.loads(job.spec.canonical_json())
    assert dict(stored["teacher_params"])["temperature"] == 0.3
    assert {k: stored[k] for k in TOP_LEVEL_TEACHER_KEYS} == json.loads(
        json.dumps(TOP_LEVEL_TEACHER_KEYS)
    )
    assert JobSpec.from_dict(stored) == job.spec


def test_a_shared_parameter_goes_to_the_teachers_that_take_it(plugin):
    """The researcher's grid: several teachers, one table; each takes its own keys."""
    jobs = jobs_of(
        f'teacher = ["plr", "exp3s", "{PLUGIN}", "lp"]\n'
        "teacher_params = {explore = 0.3, temperature = 0.2, epsilon = 0.1}"
    )
    params = {job.spec.teacher: dict(job.spec.teacher_params) for job in jobs}
    assert params[PLUGIN] == {"explore": 0.3}
    assert params["plr"]["temperature"] == 0.2 and "epsilon" not in params["plr"]
    assert params["exp3s"]["epsilon"] == 0.1 and params["lp"] == {"epsilon": 0.1}


def test_a_teachers_own_table_is_that_teachers_only(plugin):
    jobs = jobs_of(
        'teacher = ["exp3s", "lp"]\nepsilon = 0.1\n'
        "[experiment.a.teacher_params.exp3s]\nepsilon = 0.3"
    )
    params = {job.spec.teacher: dict(job.spec.teacher_params) for job in jobs}
    assert params["exp3s"]["epsilon"] == 0.3 and params["lp"] == {"epsilon": 0.1}
    (mine,) = jobs_of(
        f'teacher = "{PLUGIN}"\n[experiment.a.teacher_params."{PLUGIN}"]\nexplore = 0.4'
    )
    assert mine.spec.teacher_params == (("explore", 0.4),)


def test_an_axis_of_a_parameter_multiplies_only_its_teachers_jobs():
    jobs = jobs_of('teacher = ["ppo", "uniform"]\nobservation = "ema"\nalpha = [0.1, 0.9]')
    assert sorted((j.spec.teacher, dict(j.spec.teacher_params).get("alpha")) for j in jobs) == [
        ("ppo", 0.1), ("ppo", 0.9), ("uniform", None)
    ]  # fmt: skip


@pytest.mark.parametrize(
    ("body", "key", "message"),
    [
        # a parameter no teacher of the grid takes: one teacher names its own parameters
        (
            'teacher = "lp"\nwindow = 3',
            "window",
            "teacher 'lp' takes no parameter 'window'; its parameters: epsilon",
        ),
        (
            'teacher = ["lp", "plr"]\nteacher_params = {tie_break = "random"}',
            "teacher_params.tie_break",
            "no teacher of this experiment takes 'tie_break'",
        ),
        # a teacher's own table for a teacher the grid does not run
        (
            'teacher = "lp"\n[experiment.a.teacher_params.window]\nwindow = 3',
            "teacher_params.window",
            "'window' is not a teacher of this experiment",
        ),
        # a teacher's own table must fit it
        (
            'teacher = ["lp", "window"]\n[experiment.a.teacher_params.lp]\nwindow = 3',
            "teacher_params.lp.window",
            "teacher 'lp' takes no parameter 'window'",
        ),
        # the constructor's range check, at the key that set it
        (
            'teacher = "window"\nteacher_params.window = 0',
            "teacher_params.window",
            "expected a positive integer, found 0",
        ),
        (
            'teacher = "sequence"\nswitch_rule = "sometimes"\nsequence = ["Empty-5x5"]',
            "switch_rule",
            "unknown value 'sometimes'; allowed: every, threshold",
        ),
        (
            'teacher = "ppo"\nalpha = 0.3\nteacher_params.alpha = 0.4',
            "teacher_params.alpha",
            "'alpha' is given twice",
        ),
    ],
)
def test_a_parameter_that_no_teacher_can_take_is_an_error_at_its_key(body, key, message):
    with pytest.raises(DSLError) as error:
        jobs_of(body)
    assert f"experiment.a.{key}:" in str(error.value) and message in str(error.value), error.value


def test_a_spec_refuses_a_parameter_its_thesis_teacher_does_not_take():
    with pytest.raises(ValueError, match="teacher 'lp' takes no parameter 'window'"):
        JobSpec(teacher="lp", teacher_params={"window": 3})
    assert JobSpec(teacher="lp").teacher_params == (("epsilon", 0.0),)
