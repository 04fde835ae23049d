"""Teachers of your own (docs/teachers.md, "Write your own teacher"): the example plugin through
`tscl run` and `tscl report`, its identity, and the clear errors of a plugin that cannot work."""

import os
import re
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from helpers import install_entry_points

from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError
from tscl.job.runner import run_job
from tscl.job.store import JobStore, connect

ROOT = Path(__file__).resolve().parent.parent
TSCL = str(Path(sys.executable).parent / "tscl")

GOOD = """
import numpy as np
from tscl.teachers import Choice, History

class First:
    version = "1"
    def __init__(self, tasks, index=0):
        self.num_tasks, self.index = len(tasks), index
    def choose(self, history, rng):
        p = np.zeros(self.num_tasks); p[self.index % self.num_tasks] = 1.0
        return Choice(self.index, p, np.zeros(0))
    def update(self, history, reward): pass
    def state_dict(self): return {}
    def load_state_dict(self, state): pass

class NoVersion(First):
    version = None

class NoUpdate:
    version = "1"
    def __init__(self, tasks): pass
    def choose(self, history, rng): pass
    def state_dict(self): return {}
    def load_state_dict(self, state): pass

class Needs(First):
    def __init__(self, tasks, width):
        super().__init__(tasks)

class NeedsTwo(First):
    def __init__(self, tasks, width, height, depth=1):
        super().__init__(tasks)

class Bare(First):
    def __init__(self, tasks):
        super().__init__(tasks)

class Typed(First):
    def __init__(self, tasks, name="a", greedy=False, weights=(1, 2)):
        super().__init__(tasks)

class OnlyChoose:
    version = "1"
    def __init__(self, tasks): pass
    def choose(self, history, rng): pass
    def load_state_dict(self, state): pass

class EmptyVersion(First):
    version = ""

class BoolVersion(First):
    version = True

class IntVersion(First):
    version = 3

class Unversioned:  # no `version` attribute at all
    def __init__(self, tasks): pass
    choose = update = state_dict = load_state_dict = First.choose

class NoTasks(First):
    def __init__(self, goals, index=0):
        super().__init__(goals)

class Anything(First):  # **options: takes any parameter, records it as given
    def __init__(self, tasks, scale=1.0, **options):
        super().__init__(tasks)

class Starred(First):  # a keyword-only parameter after *rest keeps its default in the id
    def __init__(self, tasks, *rest, depth=2, label=None):
        super().__init__(tasks)

class ListDefault(First):
    def __init__(self, tasks, weights=[1, 2]):
        super().__init__(tasks)

not_a_class = First(("Empty-5x5",))

class Recording(First):  # keeps what every update was given
    updates = []
    def update(self, history, reward):
        Recording.updates.append((history, reward))
"""


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    (tmp_path / "my_teachers.py").write_text(GOOD)
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def grid(teacher, params=""):
    return textwrap.dedent(f"""
        [experiment.mine]
        teacher = "{teacher}"
        tasks = ["Empty-5x5", "DoorKey-5x5"]
        teacher_steps = 2
        student_steps = 32
        eval_episodes = 1
        final_eval_seeds = 0
        student = {{number_of_actors = 2, unroll_length = 16, hidden_sizes = [[8]]}}
        {params}
    """)


@pytest.mark.slow  # tscl run and tscl report as subprocesses: 12.5 s in CI
def test_the_example_plugin_runs_through_tscl_run_and_report(tmp_path):
    env = {**os.environ, "PYTHONPATH": str(ROOT / "examples")}
    args = ["examples/weakest_task.toml", "--scale", "smoke", "--results", str(tmp_path)]
    run = subprocess.run(
        [TSCL, "run", *args, "--yes"], cwd=ROOT, env=env, capture_output=True, text=True
    )
    assert run.returncode == 0, run.stderr
    db = connect(tmp_path)
    teachers = dict(
        db.execute(
            "SELECT teacher, count(*) FROM jobs WHERE status = 'done' GROUP BY ALL"
        ).fetchall()
    )
    assert teachers == {"weakest_task_teacher:WeakestTask": 2, "uniform": 2}
    steps = db.execute(
        "SELECT count(*) FROM steps s JOIN jobs j USING (job_id) WHERE j.teacher <> 'uniform'"
    ).fetchone()
    assert steps == (6,)  # 2 seeds x 3 CMDP steps
    report = subprocess.run(
        [TSCL, "report", "--experiment", "weakest-task", "--experiments", "examples/weakest_task.toml", *args[1:]],
        cwd=ROOT, env=env, capture_output=True, text=True,
    )  # fmt: skip
    assert report.returncode == 0, report.stderr
    # one job per teacher and seed: the teacher's name tells the columns apart, its parameters
    # (recorded, defaults included, in the id) are not repeated in the header
    assert "| Environment / Metric | weakest_task_teacher:WeakestTask | uniform |" in report.stdout


def test_the_job_id_covers_the_path_the_parameters_and_the_version(plugin, monkeypatch):
    ids = {
        expand(Document.parse(grid(teacher, params)))[0].job_id
        for teacher, params in [
            ("my_teachers:First", ""),
            ("my_teachers:First", "teacher_params = {index = 1}"),
            ("my_teachers:Needs", "teacher_params = {width = 1}"),
        ]
    }
    assert len(ids) == 3
    first = expand(Document.parse(grid("my_teachers:First")))[0]
    assert first.spec.teacher_version == "1"
    import my_teachers

    monkeypatch.setattr(my_teachers.First, "version", "2")
    assert expand(Document.parse(grid("my_teachers:First")))[0].job_id != first.job_id


BUILT_IN = "none, uniform, lp, thompson, window, sequence, ppo, plr, exp3, exp3s, learnability"
NO_VERSION = (
    'declares no version: give the class `version = "1"` and change it whenever its choices '
    "change, so results of different versions never mix"
)


# The whole message, as `tscl plan` prints it after "file:line: key: ": what a user reads is
# what is pinned, not a fragment of it.
@pytest.mark.parametrize(
    ("teacher", "params", "message"),
    [
        ("nowhere:Teacher", "", "teacher 'nowhere:Teacher': cannot import 'nowhere': No module named 'nowhere'"),
        ("my_teachers:Missing", "", "teacher 'my_teachers:Missing': module 'my_teachers' has no 'Missing'"),
        ("my_teachers:not_a_class", "", "teacher 'my_teachers:not_a_class': 'not_a_class' is not a class"),
        ("my_teachers:NoUpdate", "", "teacher 'my_teachers:NoUpdate' lacks the teacher protocol's update (tscl/teachers/base.py, docs/teachers.md)"),
        ("my_teachers:NoVersion", "", f"teacher 'my_teachers:NoVersion' {NO_VERSION}"),
        ("my_teachers:EmptyVersion", "", f"teacher 'my_teachers:EmptyVersion' {NO_VERSION}"),
        ("my_teachers:BoolVersion", "", f"teacher 'my_teachers:BoolVersion' {NO_VERSION}"),
        ("my_teachers:Unversioned", "", f"teacher 'my_teachers:Unversioned' {NO_VERSION}"),
        ("my_teachers:OnlyChoose", "", "teacher 'my_teachers:OnlyChoose' lacks the teacher protocol's update, state_dict (tscl/teachers/base.py, docs/teachers.md)"),
        ("my_teachers:Needs", "", "teacher 'my_teachers:Needs' needs teacher_params width (no default)"),
        ("my_teachers:NeedsTwo", "", "teacher 'my_teachers:NeedsTwo' needs teacher_params width, height (no default)"),
        ("my_teachers:NoTasks", "", "teacher 'my_teachers:NoTasks': the constructor's first parameter must be `tasks`"),
        ("my_teachers:ListDefault", "", "teacher 'my_teachers:ListDefault': the default of 'weights' must be a number, string, boolean or None, so that the job id can record it"),
        ("bandit", "", f'unknown teacher \'bandit\'; built-in: {BUILT_IN}; or a class of your own as "package.module:ClassName"'),
    ],
)  # fmt: skip
def test_a_plugin_that_cannot_work_is_a_clear_error_at_plan_time(plugin, teacher, params, message):
    with pytest.raises(DSLError) as error:
        expand(Document.parse(grid(teacher, params)))
    # the message, then (for a module not found) how to make it importable
    assert error.value.message.split("; a plugin's module must be importable")[0] == message
    assert error.value.key == "experiment.mine.teacher" and error.value.line == 3


def test_an_integer_version_is_recorded_as_text(plugin):
    (job,) = expand(Document.parse(grid("my_teachers:IntVersion")))
    assert job.spec.teacher_version == "3"


def test_a_constructor_taking_any_keyword_records_every_parameter_given(plugin):
    (job,) = expand(
        Document.parse(grid("my_teachers:Anything", 'teacher_params = {depth = 2, mode = "a"}'))
    )
    # `scale` at its default (an integer written for it would become 1.0), the rest as given
    assert dict(job.spec.teacher_params) == {"scale": 1.0, "depth": 2, "mode": "a"}


def test_keyword_only_parameters_after_a_star_argument_are_recorded_at_their_defaults(plugin):
    (job,) = expand(Document.parse(grid("my_teachers:Starred")))
    assert dict(job.spec.teacher_params) == {"depth": 2, "label": None}
    (deeper,) = expand(Document.parse(grid("my_teachers:Starred", "teacher_params = {depth = 3}")))
    assert dict(deeper.spec.teacher_params) == {"depth": 3, "label": None}


def test_a_parameter_the_plugin_does_not_take_is_an_error_at_its_key(plugin):
    with pytest.raises(
        DSLError,
        match="teacher 'my_teachers:First' takes no parameter 'depth'; its parameters: index",
    ) as error:
        expand(Document.parse(grid("my_teachers:First", "teacher_params = {depth = 2}")))
    assert error.value.key == "experiment.mine.teacher_params.depth" and error.value.line == 10


@pytest.mark.parametrize(
    ("teacher", "params", "message"),
    [
        ("my_teachers:Bare", "teacher_params = {depth = 2}", "teacher 'my_teachers:Bare' takes no parameter 'depth'; its parameters: none"),
        ("my_teachers:Typed", "teacher_params = {name = true}", "teacher 'my_teachers:Typed': expected a string (as its default 'a'), found True"),
        ("my_teachers:Typed", 'teacher_params = {greedy = "yes"}', "teacher 'my_teachers:Typed': expected a boolean (as its default False), found 'yes'"),
        ("my_teachers:Typed", "teacher_params = {greedy = 1}", "teacher 'my_teachers:Typed': expected a boolean (as its default False), found 1"),
        ("my_teachers:Typed", "teacher_params = {weights = 3}", "teacher 'my_teachers:Typed': expected a tuple (as its default (1, 2)), found 3"),
    ],
)  # fmt: skip
def test_each_kind_of_parameter_error_names_what_was_expected_and_found(
    plugin, teacher, params, message
):
    with pytest.raises(DSLError) as error:
        expand(Document.parse(grid(teacher, params)))
    assert error.value.message == message


def test_a_parameter_of_the_wrong_type_is_an_error_and_a_default_written_out_is_the_same_job(
    plugin,
):
    with pytest.raises(DSLError, match=r"expected an integer .*, found 'one'") as error:
        expand(Document.parse(grid("my_teachers:First", 'teacher_params = {index = "one"}')))
    assert error.value.key == "experiment.mine.teacher_params.index"
    (omitted,) = expand(Document.parse(grid("my_teachers:First")))
    (written,) = expand(Document.parse(grid("my_teachers:First", "teacher_params = {index = 0}")))
    assert omitted.job_id == written.job_id
    assert omitted.spec.teacher_params == (("index", 0),)  # the default, recorded in the id


def test_a_built_in_teachers_parameter_has_one_meaning_in_each_spelling():
    """`epsilon = 0.1` (the alias), `teacher_params = {epsilon = 0.1}` and the teacher's own
    table `[experiment.NAME.teacher_params.lp]` are one job, with the id it always had."""
    spellings = [
        "epsilon = 0.1",
        "teacher_params = {epsilon = 0.1}",
        "[experiment.mine.teacher_params.lp]\nepsilon = 0.1",
    ]
    jobs = [expand(Document.parse(grid("lp", text)))[0] for text in spellings]
    assert {job.job_id for job in jobs} == {jobs[0].job_id}
    assert jobs[0].spec.teacher_params == (("epsilon", 0.1),)
    assert '"epsilon":0.1' in jobs[0].spec.identity_json()  # the published layout


def test_a_teacher_is_updated_with_the_steps_training_returns_and_reward(plugin):
    """What docs/teachers.md promises a teacher's `update`: the history up to this step,
    with the step's `Training` (its task, the student's environment steps, the advantages)
    and the success rates, and the teacher reward (the sum of the evaluation returns)."""
    from tscl.job import loop as curriculum

    (job,) = expand(Document.parse(grid("my_teachers:Recording", "teacher_params = {index = 1}")))
    import my_teachers

    my_teachers.Recording.updates.clear()
    state = curriculum.initial_state(job.spec)
    records = [curriculum.step(state, job.spec) for _ in range(2)]
    for t, (record, (history, reward)) in enumerate(
        zip(records, my_teachers.Recording.updates, strict=True)
    ):
        training = history.training
        assert (training.task_index, training.env_steps) == (1, record.train.env_steps)
        assert training.mean_positive_advantage == record.train.mean_positive_advantage
        assert training.mean_absolute_advantage == record.train.mean_absolute_advantage
        assert history.chosen == (1,) * (t + 1)
        found = {e.task: e for e in record.evals}
        tasks = ("Empty-5x5", "DoorKey-5x5")
        np.testing.assert_array_equal(history.returns[t], [found[k].mean_return for k in tasks])
        np.testing.assert_array_equal(
            history.success_rates[t], [found[k].success_rate for k in tasks]
        )
        assert reward == record.teacher_reward == sum(e.mean_return for e in record.evals)


def test_an_invalid_task_index_is_a_recorded_job_failure(plugin, tmp_path):
    (job,) = expand(Document.parse(grid("my_teachers:First", "teacher_params = {index = 5}")))
    assert run_job(job.spec, tmp_path / "store") == "failed"
    error = JobStore(tmp_path / "store", job.job_id).job_row()["error"]
    assert "chose task index 5; valid: 0 to 1" in error


@pytest.mark.parametrize(
    ("index", "probabilities", "message"),
    [
        (1.0, [0.0, 1.0], "chose 1.0, not a task index"),
        (True, [0.0, 1.0], "chose True, not a task index"),  # a bool is an int to Python
        (-1, [1.0, 0.0], "chose task index -1; valid: 0 to 1"),
        (2, [0.0, 1.0], "chose task index 2; valid: 0 to 1"),
        (0, [1.0, 0.0, 0.0], "probabilities of shape (3,); expected (2,), one per task"),
        (0, [[1.0, 0.0]], "probabilities of shape (1, 2); expected (2,), one per task"),
    ],
)
def test_a_choice_that_is_not_a_task_index_and_a_distribution_is_refused(
    index, probabilities, message
):
    from tscl.job.loop import _check_choice
    from tscl.teachers import Choice

    (job,) = expand(Document.parse(grid("uniform")))
    choice = Choice(index, np.array(probabilities), np.zeros(0))
    with pytest.raises(ValueError, match=re.escape(message)):
        _check_choice(job.spec, choice, num_tasks=2)


@pytest.mark.parametrize("index", [0, 1, np.int64(1), np.int32(0)])
def test_a_numpy_integer_index_inside_the_tasks_is_a_valid_choice(index):
    from tscl.job.loop import _check_choice
    from tscl.teachers import Choice

    (job,) = expand(Document.parse(grid("uniform")))
    _check_choice(job.spec, Choice(index, np.array([0.5, 0.5]), np.zeros(0)), num_tasks=2)


def test_a_thesis_teacher_beside_a_parametrised_one_leaves_the_teacher_params_out():
    text = grid("plr", "teacher_params = {temperature = 0.3}")
    jobs = expand(Document.parse(text.replace('"plr"', '["uniform", "plr"]')))
    params = {job.spec.teacher: dict(job.spec.teacher_params) for job in jobs}
    assert params["uniform"] == {}
    assert params["plr"]["temperature"] == 0.3


def test_an_installed_package_names_its_teacher_through_an_entry_point(plugin):
    # What `pip install` leaves for a package declaring `[project.entry-points."tscl.teachers"]`:
    # a .dist-info folder with entry_points.txt, found on sys.path by importlib.metadata. Its
    # console script, in another group, is not a teacher.
    install_entry_points(
        plugin,
        "my_teachers",
        "[tscl.teachers]\nfirst = my_teachers:First\nbare = my_teachers:Bare\n\n"
        "[console_scripts]\nmy-tool = my_teachers:NoUpdate\n",
    )
    from tscl.teachers import registry

    assert registry.installed_plugins() == {
        "first": "my_teachers:First",
        "bare": "my_teachers:Bare",
    }
    (job,) = expand(Document.parse(grid("first")))
    assert (job.spec.teacher, job.spec.teacher_version) == ("first", "1")
    with pytest.raises(DSLError) as error:
        expand(Document.parse(grid("second")))
    assert error.value.message == (
        f"unknown teacher 'second'; built-in: {BUILT_IN}; installed: first, bare; or a class of "
        'your own as "package.module:ClassName"'
    )


def test_a_built_in_teacher_whose_constructor_breaks_the_convention_is_a_clear_error(
    plugin, monkeypatch
):
    # A built-in teacher takes its parameters from teacher_params, defaults filled in: a
    # developer who adds one with a parameter without a default, or without `tasks` first, is
    # told so when a file names it.
    from tscl.teachers import registry

    monkeypatch.setitem(registry.TEACHERS, "lp", "my_teachers:Needs")
    with pytest.raises(DSLError, match=r"teacher 'lp' needs teacher_params width \(no default\)"):
        expand(Document.parse(grid("lp")))
    monkeypatch.setitem(registry.TEACHERS, "lp", "my_teachers:NoTasks")
    with pytest.raises(DSLError, match="the constructor's first parameter must be `tasks`"):
        expand(Document.parse(grid("lp")))
