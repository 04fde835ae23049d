"""What a researcher meets on their own files: messages that say what to do (docs/experiments.md)."""

from __future__ import annotations

from pathlib import Path

import pytest
from helpers import tscl
from typer.testing import CliRunner

from tscl.cli import app
from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError, DSLWarning, UsageError
from tscl.planning.selection import select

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


def test_the_profile_title_names_the_table_once_and_fits():
    from tscl.reports.comparisons import profile_title
    from tscl.reports.experiment import experiment_table

    jobs = expand(Document.parse('[experiment.mine]\nteacher = ["lp", "uniform"]\nseed = [1, 2]\n'))
    title = profile_title(experiment_table(jobs, "mine"), "none", 77)
    assert title.count("mine") == 1 and title.startswith("Performance profiles: Experiment mine")
    assert all(len(line) <= 77 for line in title.splitlines())


def test_a_plugin_that_cannot_be_imported_says_how_to_make_it_importable():
    with pytest.raises(DSLError, match=r"No module named 'mymod'; a plugin's module must be "):
        expand(Document.parse('[experiment.a]\nteacher = "mymod:Mine"\n'))


def test_the_resume_line_carries_the_pythonpath_a_plugin_needed(tmp_path, monkeypatch):
    from tscl.cli import run_command as cli

    monkeypatch.syspath_prepend(str(Path(__file__).parent.parent / "examples"))
    jobs = expand(Document.parse('[experiment.a]\nteacher = "weakest_task_teacher:WeakestTask"\n'))
    monkeypatch.setenv("PYTHONPATH", "examples")
    monkeypatch.setattr(cli.sys, "argv", ["tscl", "run", "mine.toml"])
    line = cli._resume_line("SIGINT", jobs, tmp_path)
    assert line.endswith("Resume with: PYTHONPATH=examples tscl run mine.toml")
    builtin = expand(Document.parse('[experiment.a]\nteacher = "lp"\n'))
    assert cli._resume_line("SIGINT", builtin, tmp_path).endswith("Resume with: tscl run mine.toml")
    # a plugin suite with built-in teachers needs its module as much as a plugin teacher does
    corridor = expand(Document.parse('[experiment.a]\nsuite = "corridor_suite:CorridorSuite"\n'))
    line = cli._resume_line("SIGINT", corridor, tmp_path)
    assert line.endswith("Resume with: PYTHONPATH=examples tscl run mine.toml")


def test_the_resume_line_tells_a_job_stopped_before_its_first_checkpoint_from_one_not_begun(
    tmp_path, monkeypatch
):
    """A job that was running but had no checkpoint yet starts again from its beginning; it is
    not "not started yet", which the user saw running a second before."""
    from tscl.cli import run_command as cli
    from tscl.planning import selection as plan

    jobs = expand(Document.parse("[experiment.a]\nseed = [1, 2, 3, 4, 5]\n"))
    found = dict(zip([j.job_id for j in jobs], [plan.JobStatus("done", 3),
                 plan.JobStatus("partial", 2), plan.JobStatus("partial", 0),
                 plan.JobStatus("failed", 0, "boom"), plan.JobStatus("pending", 0)], strict=True))  # fmt: skip
    monkeypatch.setattr(plan, "job_status", lambda results, job: found[job.job_id])
    monkeypatch.setattr(cli.sys, "argv", ["tscl", "run", "mine.toml"])
    line = cli._resume_line("SIGINT", jobs, tmp_path)
    assert line == (f"stopped by SIGINT: 1 finished; 1 job will resume from its last checkpoint "
                    f"({jobs[1].job_id} from step 2); 2 jobs will start again (stopped before "
                    "their first checkpoint); 1 not started yet. Resume with: tscl run mine.toml")  # fmt: skip


def test_a_terminal_breaks_a_list_of_experiments_after_commas_not_inside_names():
    import io

    from rich.console import Console

    from tscl.foundation.terminal import print_table

    names = "gridworld-transfer,gridworld-teacher-reward,gridworld-alpha,teacher-mlp-vs-lstm"
    row = [["b047d650304e86c1", names, "1", "pending"]]
    columns = ["job", "experiment", "seed", "status"]
    screen = io.StringIO()
    console = Console(file=screen, width=80, force_terminal=True, color_system=None)
    print_table(columns, row, console, whole=["job"], lists=["experiment"])
    words = screen.getvalue().replace(",", " ").split()
    assert all(name in words for name in names.split(","))  # every name whole
    pipe = io.StringIO()
    print_table(columns, row, Console(file=pipe, width=80), whole=["job"], lists=["experiment"])
    assert pipe.getvalue().splitlines()[1].split("\t")[1] == names  # a pipe gets it as it is


def test_a_query_table_on_a_terminal_keeps_ids_and_names_whole():
    """`tscl query ... --format table` at 80 columns broke a job's experiments inside
    first-result ("first-" / "result"); ids and comma lists are now told apart from the rows."""
    import io

    from rich.console import Console

    from tscl.cli import query_command as cli
    from tscl.foundation.terminal import print_table

    columns = ["job_id", "experiments", "teacher", "task"]
    cells = [["0d69a17bd7dc0bfa", "gridworld-baselines,gridworld-best,first-result,teacher-zoo",
              "uniform", "Empty-5x5"], ["21495ea4deb8b037", "gridworld-none", "none", "Empty-5x5"]]  # fmt: skip
    assert cli._id_columns(columns) == ["job_id"]
    assert cli._list_columns(columns, cells) == ["experiments"]
    assert cli._list_columns(["note"], [["a, b"]]) == []  # prose with commas stays as it is
    screen = io.StringIO()
    console = Console(file=screen, width=80, force_terminal=True, color_system=None)
    print_table(columns, cells, console, whole=cli._id_columns(columns),
                lists=cli._list_columns(columns, cells))  # fmt: skip
    words = screen.getvalue().replace(",", " ").split()
    assert {"first-result", "0d69a17bd7dc0bfa", "gridworld-baselines"} <= set(words)


def test_an_experiments_column_headers_name_only_what_tells_the_columns_apart():
    """The teacher zoo's ten columns vary teacher, observation, reward and four PPO-teacher
    settings; only the two PPO columns need more than their teacher to be told apart (every
    header named all seven keys, hundreds of characters)."""
    from tscl.experiments.parser import load_jobs
    from tscl.reports.experiment import experiment_table

    jobs = load_jobs(Path(__file__).parent.parent / "experiments.toml", "smoke")
    headers = [header for header, _ in experiment_table(jobs, "teacher-zoo").columns]
    assert headers == [
        "teacher=uniform", "teacher=lp", "teacher=thompson", "teacher=window",
        "teacher=ppo, observation=ptr", "teacher=plr", "teacher=exp3", "teacher=exp3s",
        "teacher=learnability", "teacher=ppo, observation=lp",
    ]  # fmt: skip
    assert len(set(headers)) == len(headers)


def test_a_rerun_filter_that_matches_nothing_names_the_rerun_option(tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text('[experiment.a]\nteacher = ["uniform", "lp"]\nseed = 1\n')
    done = run("run", str(grid), "--scale", "smoke", "-r", str(tmp_path / "r"),
               "--only", "teacher=uniform", "--rerun", "teacher=lp")  # fmt: skip
    assert done.exit_code == 2
    assert "no job of those --only selects matches --rerun teacher=lp" in done.output


def test_an_address_without_the_ray_executor_is_refused_not_ignored(tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text('[experiment.a]\nteacher = "uniform"\nseed = 1\n')
    done = run("run", str(grid), "--scale", "smoke", "-r", str(tmp_path / "r"), "--address", "auto")
    assert done.exit_code == 2
    assert "--address auto is for Ray: add --executor ray" in done.output
    assert not (tmp_path / "r").exists()  # nothing ran


def test_the_target_reward_on_a_task_subset_without_a_target_says_how_to_set_one():
    """The default target (KeyCorridor-S3R3) is not among these tasks: the error is at the key
    the file wrote (`reward`), and says which target to write."""
    text = (
        '[experiment.a]\nteacher = "ppo"\ntasks = ["Empty-5x5", "DoorKey-5x5"]\nreward = "target"\n'
    )
    with pytest.raises(DSLError, match=r"experiments.toml:4: experiment.a.reward: .*default target "
                       r"'KeyCorridor-S3R3' is not among the evaluated tasks.*"
                       r'set target = "DoorKey-5x5"'):  # fmt: skip
        expand(Document.parse(text))
    written = text + 'target = "DoorKey-5x5"\n'
    assert expand(Document.parse(written))[0].spec.target == "DoorKey-5x5"


def test_a_budget_that_whole_rollouts_change_is_said_at_its_line_and_in_the_done_line():
    """student_steps = 4096 trains 10,240 steps per CMDP step with 40 actors x 256: once a
    silent 2.5x; the thesis's 10,000 (10,240, 2.4% more) is not worth a warning."""
    from tscl.planning.display import _Counts

    text = '[experiment.small]\nteacher = "uniform"\nstudent_steps = 4096\nseed = [1, 2]\n'
    with pytest.warns(DSLWarning) as caught:
        jobs = expand(Document.parse(text))
    [warning] = [str(w.message) for w in caught]  # once for the experiment, not per job
    assert warning.startswith("experiments.toml:3: experiment.small.student_steps: 10,240 ")
    assert "where 4,096 are written (whole rollouts of 40 actors x 256 steps" in warning
    note = _Counts(jobs, {}).collapse_note(jobs[0].job_id, "done")
    assert note == "trained 10,240 student steps per CMDP step (4,096 written)"
    thesis = expand(Document.parse('[experiment.t]\nteacher = "uniform"\n'))  # 10,000: 10,240
    assert _Counts(thesis, {}).collapse_note(thesis[0].job_id, "done") == ""
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error", DSLWarning)
        expand(Document.parse('[experiment.thesis]\nteacher = "uniform"\n'))  # 10,000: quiet


def test_a_rounded_budget_is_located_where_the_file_writes_it():
    """The warning names the line that writes the budget: a scale's table (it overrides the
    experiment), the experiment, or [defaults]; the experiment's name where no line does."""

    def warned(text: str, scale: str | None = None) -> str:
        with pytest.warns(DSLWarning) as caught:
            expand(Document.parse(text), scale)
        return str(caught[0].message).split(": 10,240")[0]

    experiment = '[experiment.a]\ntask = "Empty-5x5"\n'
    scale = "[scale.small]\nstudent_steps = 4096\n"
    assert warned(scale + experiment, "small") == "experiments.toml:2: scale.small.student_steps"
    defaults = "[defaults]\nstudent_steps = 4096\n"
    assert warned(defaults + experiment) == "experiments.toml:2: defaults.student_steps"
    both = defaults + experiment + "student_steps = 2048\n"
    assert warned(both) == "experiments.toml:5: experiment.a.student_steps"
    actors = '[experiment.a]\ntask = "Empty-5x5"\nstudent = { number_of_actors = 100 }\n'
    assert warned(actors).startswith("experiments.toml:1: experiment.a")


def test_jobs_whose_engine_is_not_installed_are_refused_before_any_runs(tmp_path, monkeypatch):
    """A `make demo` install has no football engine: the grid's football jobs once failed one
    by one, each with a traceback in its log, after the others ran. The run is refused at once
    with the install line and the --only that leaves them out."""
    import importlib.util

    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "envpool" else real(name, *a)
    )
    grid = tmp_path / "grid.toml"
    grid.write_text('[experiment.a]\nteacher = "uniform"\nseed = 1\n'
                    '[experiment.b]\nsuite = "football"\nteacher = "uniform"\nseed = 1\n')  # fmt: skip
    done = run("run", str(grid), "--scale", "smoke", "-r", str(tmp_path / "r"))
    assert done.exit_code == 2
    assert (
        "1 of the 2 selected jobs run suite 'football', whose engine is not installed: "
        in done.output
    )
    assert "pip install 'tscl[football]'" in done.output
    assert "or leave them out: --only suite=minigrid" in done.output
    assert not (tmp_path / "r").exists()  # nothing ran


def test_a_commands_warnings_are_those_of_the_experiments_it_selected(tmp_path):
    """`tscl plan FILE --only experiment=A` says nothing of experiment B's rounded budget (the
    queue's `--only experiment=gridworld-baselines` printed football's on every run)."""
    grid = tmp_path / "two.toml"
    grid.write_text('[experiment.a]\nteacher = "uniform"\n\n'
                    '[experiment.b]\nteacher = "lp"\nstudent_steps = 4096\n')  # fmt: skip
    warned = "two.toml:6: experiment.b.student_steps: 10,240 student steps"
    every = tscl("plan", str(grid), "--results", str(tmp_path / "results"))
    assert every.returncode == 0 and f"warning: {grid.parent / warned}" in every.stderr.replace(
        "\n", ""
    )
    one = tscl("plan", str(grid), "--results", str(tmp_path / "results"), "--only", "experiment=a")
    assert one.returncode == 0 and "warning" not in one.stderr
