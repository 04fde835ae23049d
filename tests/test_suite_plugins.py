"""Suites of your own (docs/suites.md, "A suite of your own"): the example plugin suite planned
and run, found by an entry point, and the clear errors of a suite that cannot work."""

import textwrap
from pathlib import Path

import numpy as np
import pytest
from helpers import install_entry_points

from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError
from tscl.job.runner import run_job
from tscl.job.store import connect

ROOT = Path(__file__).resolve().parent.parent

BROKEN = """
import numpy as np
from corridor_suite import CorridorSuite

class NoVersion(CorridorSuite):
    version = None

class NoMaxSteps:
    version = "1"
    def make_vec(self, tasks, seeds, autoreset=True): pass

class BadShape(CorridorSuite):
    obs_shape = [16]

class NoTasks(CorridorSuite):
    tasks = ()

class FloatSuite(CorridorSuite):
    obs_dtype = np.float64
"""


@pytest.fixture
def suites(tmp_path, monkeypatch):
    (tmp_path / "my_suites.py").write_text(BROKEN)
    monkeypatch.syspath_prepend(str(ROOT / "examples"))
    monkeypatch.syspath_prepend(str(tmp_path))
    return tmp_path


def grid(suite: str, extra: str = "") -> str:
    return (
        textwrap.dedent(f"""
        [experiment.mine]
        suite = "{suite}"
        teacher = "lp"
        teacher_steps = 2
        student_steps = 64
        eval_episodes = 2
        final_eval_seeds = 1
        [experiment.mine.student]
        number_of_actors = 2
        unroll_length = 32
        hidden_sizes = [[16]]
    """)
        + extra
    )


def test_the_example_suite_runs_and_its_version_is_part_of_the_id(suites, tmp_path):
    (job,) = expand(Document.parse(grid("corridor_suite:CorridorSuite")))
    assert (job.spec.suite_version, job.spec.task, job.spec.target) == (
        "1",
        "corridor-4",
        "corridor-16",
    )
    assert run_job(job.spec, tmp_path / "results") == "done"
    evaluated = connect(tmp_path / "results").sql("SELECT DISTINCT task FROM evals ORDER BY task")
    assert [row[0] for row in evaluated.fetchall()] == ["corridor-16", "corridor-4", "corridor-8"]
    import corridor_suite

    corridor_suite.CorridorSuite.version = "2"
    try:
        from tscl.envs import suite as registry

        registry._REGISTRY.pop("corridor_suite:CorridorSuite")  # as a new process would load it
        (changed,) = expand(Document.parse(grid("corridor_suite:CorridorSuite")))
    finally:
        corridor_suite.CorridorSuite.version = "1"
        registry._REGISTRY.pop("corridor_suite:CorridorSuite", None)
    assert changed.job_id != job.job_id


@pytest.mark.parametrize(
    ("suite", "message"),
    [
        ("my_suites:NoVersion", "suite 'my_suites:NoVersion' declares no version"),
        ("my_suites:NoMaxSteps", "lacks the suite protocol's max_steps"),
        ("my_suites:BadShape", "lacks the suite protocol's `obs_shape`, a tuple of positive integers"),
        ("my_suites:NoTasks", "`tasks`, a non-empty tuple of task names"),
        ("my_suites:FloatSuite", "`obs_dtype`, numpy.uint8 or numpy.float32"),
        ("my_suites:Missing", "module 'my_suites' has no 'Missing'"),
        ("nowhere_suites:Suite", "cannot import 'nowhere_suites'"),
        ("corridor", "unknown value 'corridor'"),
    ],
)  # fmt: skip
def test_a_suite_that_cannot_work_is_an_error_at_its_key(suites, suite, message):
    with pytest.raises(DSLError) as error:
        expand(Document.parse(grid(suite)))
    assert error.value.key == "experiment.mine.suite" and message in error.value.message, (
        error.value.message
    )


def test_an_installed_package_names_its_suite_through_an_entry_point(suites):
    install_entry_points(
        suites, "my_suites", "[tscl.suites]\ncorridor = corridor_suite:CorridorSuite\n"
    )
    from tscl.envs.suite import suite_names

    assert "corridor" in suite_names()
    (job,) = expand(Document.parse(grid("corridor")))
    assert job.spec.suite == "corridor" and job.spec.suite_version == "1"
    assert np.array_equal(job.spec.tasks, ())  # the suite's own tasks, all of them
