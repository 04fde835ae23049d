"""tscl.executors.batch: what `tscl run` does, as a library (plan, cost, rerun, run)."""

import pytest
from helpers import write_grid

from tscl.executors.batch import discard_for_rerun, plan_run, run_planned
from tscl.experiments.parser import load_jobs
from tscl.foundation.errors import UsageError
from tscl.job.store import JobStore


@pytest.mark.slow  # worker processes for real jobs: about 20 s
def test_a_grid_is_planned_run_and_then_has_nothing_left(tmp_path):
    jobs = load_jobs(write_grid(tmp_path, steps=2), "tiny")
    results = tmp_path / "results"
    planned = plan_run(jobs, results)
    assert len(planned.todo) == 2 and planned.resumed == 0 and planned.already_done == 0
    assert planned.cost.jobs == 2 and planned.cost.core_hours > 0
    outcomes = run_planned(planned, results, workers=1)
    assert outcomes == {j.job_id: "done" for j in jobs}
    again = plan_run(jobs, results)
    assert again.todo == () and again.already_done == 2 and run_planned(again, results, 1) == {}

    # a rerun plans the job as pending and runs it from scratch once discarded
    rerun = plan_run(jobs, results, rerun=jobs[:1])
    assert [j.job_id for j in rerun.todo] == [jobs[0].job_id]
    discard_for_rerun(results, jobs[:1])
    assert JobStore(results, jobs[0].job_id).job_row() is None
    assert run_planned(rerun, results, 1) == {jobs[0].job_id: "done"}


def test_a_job_another_process_runs_is_not_discarded(tmp_path):
    jobs = load_jobs(write_grid(tmp_path, steps=2), "tiny")
    results = tmp_path / "results"
    store = JobStore(results, jobs[0].job_id)
    with store.lock() as acquired:
        assert acquired
        try:
            discard_for_rerun(results, jobs[:1])
        except UsageError as error:
            assert "running in another process" in str(error)
        else:
            raise AssertionError("discarded a job another process holds")
