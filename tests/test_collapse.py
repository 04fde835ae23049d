"""Collapse made visible: the longest run of a teacher's distribution on one task, named in a
job's done line and in `tscl report --explain`. The steps rows of the reporter test are
synthetic (written here); the end-to-end test runs real jobs."""

import io

import numpy as np
import pyarrow.parquet as pq
import pytest
from helpers import tscl

from tscl.experiments.spec import JobSpec, PlannedJob
from tscl.job.rows import SCHEMAS, distribution_summary
from tscl.job.store import JobStore
from tscl.planning.collapse import (
    COLLAPSE_STEPS,
    STALL_STEPS,
    Collapse,
    Stall,
    job_collapse,
    job_stall,
    longest_run,
    longest_stall,
)
from tscl.planning.display import PlainReporter

TASKS = ("a", "b", "c")


def one_hot(index: int, mass: float = 0.99) -> list[float]:
    rest = (1 - mass) / (len(TASKS) - 1)
    return [mass if i == index else rest for i in range(len(TASKS))]


def run_of(tasks_and_mass, steps=None):
    probabilities = np.array([one_hot(t, m) for t, m in tasks_and_mass])
    steps = np.arange(len(probabilities)) if steps is None else np.array(steps)
    return longest_run(steps, probabilities, TASKS)


def test_a_run_ends_at_a_task_switch_a_dip_to_095_or_a_missing_step():
    assert run_of([(0, 0.5)] * 4) is None  # never above 95%
    # 3 steps on a, then 4 on b: the switch ends the first run
    assert run_of([(0, 0.99)] * 3 + [(1, 0.99)] * 4) == Collapse("b", 3, 4)
    # exactly 0.95 is not above it: the dip splits b's steps into 2 and 3
    assert run_of([(1, 0.99)] * 2 + [(1, 0.95)] + [(1, 0.99)] * 3) == Collapse("b", 3, 3)
    # ties: the earliest run
    assert run_of([(2, 0.99)] * 2 + [(0, 0.2)] + [(0, 0.99)] * 2) == Collapse("c", 0, 2)
    # steps 0-2 and 5-6 (3 and 4 not recorded): not consecutive
    assert run_of([(0, 0.99)] * 5, steps=[0, 1, 2, 5, 6]) == Collapse("a", 0, 3)


def _write_steps(results, job: PlannedJob, probabilities, approx_kl=None) -> None:
    import pyarrow as pa

    rows = []
    for step, p in enumerate(probabilities):
        entropy, largest = distribution_summary(p)
        rows.append({"job_id": job.job_id, "step": step, "task": "Empty-5x5", "task_index": 0,
                     "teacher_reward": 1.0, "teacher_observation": [], "action_probabilities": p,
                     "total_student_steps": step, "teacher_entropy": entropy,
                     "teacher_max_probability": largest, "teacher_value": None,
                     "teacher_approx_kl": approx_kl, "teacher_clip_fraction": None})  # fmt: skip
    path = JobStore(results, job.job_id).dir / "steps.parquet"
    path.parent.mkdir(parents=True, exist_ok=True)
    pq.write_table(pa.Table.from_pylist(rows, schema=SCHEMAS["steps"]), path)


@pytest.mark.parametrize(("steps_on_one", "named"), [(COLLAPSE_STEPS, True), (49, False)])
def test_the_done_line_names_a_run_of_50_steps_on_one_task(tmp_path, steps_on_one, named):
    """Synthetic steps: uniform for 10 steps, then `steps_on_one` steps at 99% on the 4th
    task, then uniform again; the done line says so from 50 steps on, not below."""
    job = PlannedJob(("x",), JobSpec(teacher="lp", teacher_steps=10 + steps_on_one + 5))
    uniform = [1 / 18] * 18
    focused = [0.01 / 17] * 18
    focused[3] = 0.99
    _write_steps(tmp_path, job, [uniform] * 10 + [focused] * steps_on_one + [uniform] * 5)
    stream = io.StringIO()
    reporter = PlainReporter([job], {job.job_id: 0}, stream=stream, results=tmp_path)
    reporter.finished(job.job_id, "done")
    line = stream.getvalue()
    expected = (f"its teacher put more than 95% on Empty-16x16 for {steps_on_one} consecutive "
                "CMDP steps from step 10")  # fmt: skip
    assert (expected in line) == named, line
    assert line.startswith(f"done   {job.job_id}")
    found = job_collapse(tmp_path, job)
    assert (found == Collapse("Empty-16x16", 10, steps_on_one)) == named


def test_a_stall_is_a_run_of_uniform_steps_and_ends_at_the_first_uneven_one():
    uniform, even = [1 / 3] * 3, [1 / 3 + 4e-5, 1 / 3 - 2e-5, 1 / 3 - 2e-5]
    uneven = [0.34, 0.33, 0.33]
    probabilities = np.array([uneven, uniform, even, uniform, uneven, uniform, uniform])
    assert longest_stall(np.arange(7), probabilities) == Stall(1, 3)
    assert longest_stall(np.array([0, 1, 2, 3, 4, 8, 9]), probabilities) == Stall(1, 3)
    assert longest_stall(np.arange(2), np.array([uneven, uneven])) is None


@pytest.mark.parametrize(
    ("uniform_steps", "named"), [(STALL_STEPS, True), (STALL_STEPS - 1, False)]
)
def test_the_done_line_says_a_learned_teacher_stopped_learning(tmp_path, uniform_steps, named):
    """Synthetic steps of a PPO teacher (its rows report updates): uneven for 10 steps, then
    exactly uniform; the done line says so from STALL_STEPS steps on. A teacher that reports
    no updates (uniform sampling) is uniform by design and never named."""
    job = PlannedJob(("x",), JobSpec(teacher="ppo", teacher_steps=10 + uniform_steps))
    uneven = [0.5 / 17] * 18
    uneven[0] = 0.5
    probabilities = [uneven] * 10 + [[1 / 18] * 18] * uniform_steps
    _write_steps(tmp_path, job, probabilities, approx_kl=0.0)
    stream = io.StringIO()
    PlainReporter([job], {job.job_id: 0}, stream=stream, results=tmp_path).finished(
        job.job_id, "done"
    )
    expected = (f"its learned teacher stayed uniform (every task within 0.0001 of the others) "
                f"for {uniform_steps} consecutive CMDP steps from step 10: it stopped learning")  # fmt: skip
    assert (expected in stream.getvalue()) == named, stream.getvalue()
    assert (job_stall(tmp_path, job) == Stall(10, uniform_steps)) == named

    sampler = PlannedJob(("x",), JobSpec(teacher="uniform", teacher_steps=10 + uniform_steps))
    _write_steps(tmp_path, sampler, probabilities)
    assert job_stall(tmp_path, sampler) is None


GRID = """
[scale.tiny]
teacher_steps = 55
student_steps = 64
eval_episodes = 1
eval_every = 55
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 32
hidden_sizes = [16]

[experiment.focus]
tasks = ["Empty-5x5", "Empty-6x6"]
teacher = ["sequence", "uniform"]
sequence = ["Empty-6x6"]
switch_every = 1000
"""


@pytest.mark.slow
def test_run_and_report_explain_name_the_job_that_stayed_on_one_task(tmp_path):
    """Through `tscl run` and `tscl report --explain`: a sequence teacher of one task stays on
    it for all 55 steps; the uniform teacher over two tasks never goes above 95%."""
    grid = tmp_path / "grid.toml"
    grid.write_text(GRID)
    results = tmp_path / "results"
    done = tscl("run", str(grid), "--scale", "tiny", "--results", str(results), "--jobs", "1")
    assert done.returncode == 0, done.stderr
    note = "its teacher put more than 95% on Empty-6x6 for 55 consecutive CMDP steps from step 0"
    lines = [line for line in done.stderr.splitlines() if note in line]
    assert len(lines) == 1 and "teacher=sequence" in lines[0], done.stderr
    report = tscl("report", "--experiment", "focus", "--experiments", str(grid), "--results",
                  str(results), "--explain")  # fmt: skip
    assert report.returncode == 0, report.stderr
    assert "teachers that stayed on one task for 50 or more CMDP steps, or " in report.stderr
    assert note in report.stderr and report.stderr.count("consecutive CMDP steps") == 1


def test_the_median_first_collapse_counts_a_run_that_never_collapsed_as_latest():
    from tscl.planning.collapse import median_step

    assert median_step([5, 1, 3]) == 3
    assert median_step([5, 1, 3, 7]) == 4  # the mean of the middle two
    assert median_step([None, 2, None]) is None  # most never collapsed
    assert median_step([None, 2, 4, None]) is None  # the middle pair holds one that did not
    assert median_step([None, 2, 4, 6]) == 5
    assert median_step([]) is None
