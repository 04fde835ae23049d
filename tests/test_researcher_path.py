"""What a researcher meets on their own files: messages that say what to do (docs/experiments.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
from typer.testing import CliRunner

from tscl.cli import app
from tscl.dsl import Document, expand
from tscl.errors import DSLError, DSLWarning, UsageError
from tscl.plan import select

PUBLISHED = Path(__file__).parent.parent / "results" / "published"  # a real store, committed


def run(*args: str):
    return CliRunner().invoke(app, list(args), catch_exceptions=False)


def test_a_report_without_its_experiments_file_says_which_option_names_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # a folder without experiments.toml
    done = run("report", "--experiment", "mine", "-r", str(PUBLISHED))
    assert done.exit_code == 2
    assert "--experiments experiments.toml: no such file" in done.output
    assert "pass yours with --experiments FILE" in done.output


def test_a_value_given_twice_in_an_axis_is_a_warning_at_its_line():
    with pytest.warns(DSLWarning, match=r"experiments.toml:3: experiment.a.seed: 1 given twice"):
        jobs = expand(Document.parse('[experiment.a]\nteacher = "none"\nseed = [1, 1, 2]\n'))
    assert len(jobs) == 2


def test_unknown_keys_and_values_suggest_the_nearest():
    with pytest.raises(DSLError, match=r"unknown key \(did you mean 'teacher_steps'\?\)"):
        expand(Document.parse("[experiment.a]\nteacher_step = 3\n"))
    with pytest.raises(DSLError, match=r"unknown key \(did you mean 'learning_rate'\?\)"):
        expand(Document.parse("[experiment.a]\nstudent.learning_rat = 3\n"))
    jobs = expand(Document.parse('[experiment.a]\nteacher = ["lp", "uniform"]\n'))
    with pytest.raises(UsageError) as error:
        select(jobs, ["teacher=LP"])
    assert "teacher (did you mean 'lp'?): the jobs have lp, uniform" in str(error.value)
    with pytest.raises(UsageError, match=r"unknown key 'teachr' \(did you mean 'teacher'\?\)"):
        select(jobs, ["teachr=lp"])
