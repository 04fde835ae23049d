"""The progress lines of `tscl run`: the ETA's pace and how a finished job is named."""

from __future__ import annotations

import pytest

from tscl.experiments.parser import Document, expand
from tscl.planning import display as progress

GRID = """
[experiment.a]
teacher = ["none", "uniform"]
task = ["Empty-5x5", "DoorKey-5x5"]
teacher_steps = 40
"""


@pytest.fixture
def clock(monkeypatch):
    now = [0.0]
    monkeypatch.setattr(progress.time, "monotonic", lambda: now[0])
    return now


def _pace(elapsed: float, advanced: float, workers: int = 1) -> float:
    """The ETA's documented pace: this run's, shrunk toward the model's by its prior."""
    prior = progress.PRIOR_CORE_SECONDS
    return (elapsed + prior / workers) / (advanced + prior)


def test_a_resumed_jobs_earlier_steps_are_no_progress_of_this_run(clock):
    """A job resumed from a checkpoint at step 5 whose first step here takes 10 s: its pace is
    one step's modelled cost in 10 s, not six steps' (the ETA of the issue: 16 s, then 15
    minutes); and as more steps run at that pace, the ETA comes to it."""
    job = expand(Document.parse(GRID), None)[0]
    counts = progress._Counts([job], {job.job_id: 0})
    cost = progress.job_core_seconds
    clock[0] = 10.0
    counts.update(job.job_id, 6)
    per_step, remaining = cost(job.spec, 5) - cost(job.spec, 6), cost(job.spec, 6)
    eta = counts.eta_seconds()
    assert eta == pytest.approx(remaining * _pace(10.0, per_step))
    counting_six = remaining * _pace(10.0, cost(job.spec, 0) - cost(job.spec, 6))
    assert eta > counting_six * 1.15
    clock[0] = 300.0  # 30 steps at 10 s each: 10 s a step, about 5 times the model's
    counts.update(job.job_id, 35)
    assert counts.eta_seconds() == pytest.approx(
        cost(job.spec, 35) * _pace(300.0, cost(job.spec, 5) - cost(job.spec, 35))
    )
    assert counts.eta_seconds() > 5 * 5.0  # 5 steps left at about 10 s: not the model's 2 s


def test_the_workers_start_does_not_make_a_short_run_read_as_a_long_one(clock):
    """make demo's run: 69 small jobs on 2 workers; the first finishes after 8 s, most of it the
    workers' start. Its ETA stays within a few times the model's, where the run's pace alone
    (8 s for one job's 2.3 modelled seconds) read 12m43s for a run of 39 s."""
    jobs = expand(Document.parse('[experiment.a]\nteacher = "none"\nseed = [1, 2, 3]\n'
                                 'task = ["Empty-5x5", "Empty-6x6"]\nteacher_steps = 2\n'
                                 "student_steps = 128\neval_episodes = 1\n"), None)  # fmt: skip
    counts = progress._Counts(jobs, {}, workers=2)
    model = counts.remaining_cost() / 2
    clock[0] = 8.0
    counts.update(jobs[0].job_id, 1)
    counts.update(jobs[0].job_id, 2)
    counts.finish(jobs[0].job_id, "done")
    assert counts.eta_seconds() < 3 * model
    advanced = counts.advanced_cost()
    assert counts.remaining_cost() * 8.0 / advanced > 3 * model  # the unshrunk pace's reading


def test_a_finished_job_is_named_by_what_it_uses():
    jobs = expand(Document.parse(GRID), None)
    counts = progress._Counts(jobs, {})
    named = {job.spec.teacher: counts.describe(job.job_id) for job in jobs}
    assert "task=" in named["none"] and "target=" not in named["none"]
    assert "task=" not in named["uniform"]  # the single-task default says nothing of it


def test_jobs_without_a_cost_model_get_the_pace_of_their_steps(clock):
    """A suite the cost model does not know (gymnasium): the ETA is the steps left at the pace
    of the steps this process ran; none before the first step."""
    own = '[experiment.a]\nsuite = "gymnasium"\nteacher = "uniform"\ntasks = ["CartPole-v1"]\n'
    (job,) = expand(Document.parse(own + "teacher_steps = 40\n"), None)
    assert progress.job_core_seconds(job.spec) is None
    counts = progress._Counts([job], {job.job_id: 0})
    assert counts.eta_seconds() is None
    clock[0] = 20.0
    counts.update(job.job_id, 5)  # resumed at step 4: one step in 20 s
    assert counts.eta_seconds() == pytest.approx(35 * 20.0)


@pytest.mark.parametrize("width", [80, 120])
def test_the_live_display_shows_every_number_whole_at_80_columns_and_up(width):
    """At 80 columns the bar cut the step count and the elapsed time ("620/…", "0:00:…"); a
    narrow terminal now gets the numbers without the bar."""
    import io

    from rich.console import Console

    def terminal() -> Console:
        return Console(width=width, force_terminal=True, color_system=None, record=True,
                       file=io.StringIO())  # fmt: skip

    jobs = expand(Document.parse(GRID), None)
    reporter = progress.RichReporter(jobs, {}, terminal())
    summary = "jobs 1131/2840 done, 16 running, 10 failed"  # a large grid's longest words
    reporter.display.update(reporter.task, description=summary, completed=6200, total=13800)
    screen = terminal()  # one frame of the display, as the live one draws it
    screen.print(reporter.display.make_tasks_table(reporter.display.tasks))
    reporter.close()
    line = screen.export_text().rstrip("\n")
    assert "…" not in line and len(line) <= width
    assert line.startswith(summary) and "6200/13800" in line and "0:00:0" in line
    assert ("━" in line) == (width >= progress.WIDE_TERMINAL)


def test_jobs_whose_labels_read_the_same_are_told_apart_by_their_experiment():
    """Two experiments' uniform jobs that differ in a key the labels leave out (eval_every):
    their done lines once both read "teacher=uniform"; a job with a label of its own keeps it."""
    text = ('[experiment.often]\nteacher = "uniform"\neval_every = 1\n'
            '[experiment.rarely]\nteacher = "uniform"\neval_every = 10\n'
            '[experiment.other]\nteacher = "lp"\n')  # fmt: skip
    jobs = expand(Document.parse(text), None)
    counts = progress._Counts(jobs, {})
    named = {job.experiments[0]: counts.describe(job.job_id) for job in jobs}
    assert named["often"].split()[1:] == ["experiment=often", "teacher=uniform"]
    assert named["rarely"].split()[1:] == ["experiment=rarely", "teacher=uniform"]
    assert named["other"].split()[1:] == ["teacher=lp"]
