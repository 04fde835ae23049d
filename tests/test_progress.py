"""The progress lines of `tscl run`: the ETA's pace and how a finished job is named."""

from __future__ import annotations

import pytest

from tscl import progress
from tscl.dsl import Document, expand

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


def test_a_resumed_jobs_earlier_steps_are_no_progress_of_this_run(clock):
    """A job resumed from a checkpoint at step 5 whose first step here takes 10 s: the pace is
    10 s a step, not 10 s for the six steps it stands at (the ETA of the issue: 16 s, then 15
    minutes)."""
    job = expand(Document.parse(GRID), None)[0]
    counts = progress._Counts([job], {job.job_id: 0})
    clock[0] = 10.0
    counts.update(job.job_id, 6)
    eta = counts.eta_seconds()
    per_step = progress.job_core_seconds(job.spec, 5) - progress.job_core_seconds(job.spec, 6)
    remaining = progress.job_core_seconds(job.spec, 6)
    assert eta == pytest.approx(remaining * 10.0 / per_step)
    assert eta > 300  # 34 steps left at about 10 s each, where counting 6 gave about a minute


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
