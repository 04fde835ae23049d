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

from tscl.experiments.parser import Document, expand
from tscl.experiments.published_layout import PUBLISHED_LAYOUT_TEACHERS, top_level_keys
from tscl.experiments.spec import JobSpec
from tscl.foundation.errors import DSLError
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


# The top-level keys every published job's stored spec has, with the value a job whose teacher
# takes no such parameter stores: every published id hashes them.
PUBLISHED_TOP_LEVEL = {
    "alpha": 0.5, "fast_alpha": 0.5, "slow_alpha": 0.1, "pca_components": 16, "pca_rounds": 8,
    "window": 10, "buffer_size": 10, "epsilon": 0.0, "sequence": (), "switch_rule": "every",
    "switch_every": 100, "switch_threshold": 0.5,
}  # fmt: skip


def test_the_layouts_top_level_keys_are_the_published_teachers_parameters():
    """A parameter added to a thesis teacher would need a place in the published layout: the
    layout's keys are every parameter of its teachers, and each has a default (the spec
    completes a job's teacher_params from the constructor)."""
    assert top_level_keys() == PUBLISHED_TOP_LEVEL
    names = set()
    for teacher in PUBLISHED_LAYOUT_TEACHERS:
        for name, parameter in own_parameters(teacher_class(teacher)).items():
            assert parameter.default is not inspect.Parameter.empty, (teacher, name)
            names.add(name)
    assert names == set(PUBLISHED_TOP_LEVEL)


def test_a_job_stores_its_teachers_values_and_the_layouts_for_the_others():
    """A PPO job's stored `alpha` is its own (the constructor's default where none was given);
    a uniform job's is the layout's, so that its id does not follow the PPO teacher's default."""
    assert JobSpec(teacher="ppo", teacher_params={"alpha": 0.3}).stored_dict()["alpha"] == 0.3
    assert JobSpec(teacher="ppo").stored_dict()["alpha"] == 0.5
    stored = JobSpec(teacher="uniform", teacher_params={}).stored_dict()
    assert {k: stored[k] for k in PUBLISHED_TOP_LEVEL} == json.loads(
        json.dumps(PUBLISHED_TOP_LEVEL)
    )


def test_a_spec_reads_back_from_what_a_worker_gets_and_from_what_the_store_keeps():
    jobs = expand(Document.load(Path(__file__).parent.parent / "experiments.toml"), "smoke")
    for job in jobs:
        plain = JobSpec.from_dict(json.loads(json.dumps(job.spec.to_dict())))
        stored = JobSpec.from_dict(json.loads(job.spec.canonical_json()))
        assert plain == job.spec == stored
        assert plain.job_id == job.job_id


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
    assert {k: stored[k] for k in PUBLISHED_TOP_LEVEL} == {
        **{k: json.loads(json.dumps(v)) for k, v in PUBLISHED_TOP_LEVEL.items()},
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
    assert {k: stored[k] for k in PUBLISHED_TOP_LEVEL} == json.loads(
        json.dumps(PUBLISHED_TOP_LEVEL)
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


def test_the_thesis_tables_alpha_is_the_ppo_teachers_default():
    from tscl.experiments.published_layout import teacher_defaults
    from tscl.reports.tables import THESIS_ALPHA

    assert teacher_defaults("ppo")["alpha"] == THESIS_ALPHA
