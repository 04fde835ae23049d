"""`tscl report --experiment NAME` on a user's own experiment file: a table over whatever varies
(checked against SQL on the store), a single-task layout, and the two figures."""

from __future__ import annotations

import duckdb
import numpy as np
import pytest
from helpers import tscl, write_grid

MINE = """
[scale.tiny]
teacher_steps = 2
student_steps = 128
eval_episodes = 2
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 64
hidden_sizes = [32]
[scale.tiny.teacher_ppo]
unroll_length = 2

[experiment.my-curriculum]
tasks = ["Empty-5x5", "DoorKey-5x5", "Empty-6x6"]
teacher = ["uniform", "ppo"]
seed = [1, 2]
"""


# End to end (real jobs through `tscl run`); the module fixture runs once, in one worker.
pytestmark = [pytest.mark.slow, pytest.mark.xdist_group("experiment_reports")]


@pytest.fixture(scope="module")
def mine(tmp_path_factory):
    folder = tmp_path_factory.mktemp("mine")
    (folder / "mine.toml").write_text(MINE)
    done = tscl("run", str(folder / "mine.toml"), "-s", "tiny", "-r", str(folder / "r"))
    assert done.returncode == 0, done.stderr
    return folder


def report(folder, *args):
    return tscl("report", "-x", "my-curriculum", "--experiments", str(folder / "mine.toml"),
                "-r", str(folder / "r"), *args)  # fmt: skip


def test_the_table_has_a_column_per_teacher_and_max_over_seeds_of_the_sql_totals(mine):
    table = report(mine, "--format", "csv")
    assert table.returncode == 0, table.stderr
    rows = {(r.split(",")[4], r.split(",")[5]): r.split(",")[6]
            for r in table.stdout.splitlines()[1:]}  # (row, column) -> value  # fmt: skip
    assert {column for _, column in rows} == {"uniform", "ppo"}
    assert {row for row, _ in rows} == {"total", "solved", "Empty-5x5", "DoorKey-5x5", "Empty-6x6"}
    db = duckdb.connect()
    base = str(mine / "r" / "jobs" / "*")
    for teacher in ("uniform", "ppo"):
        (expected,) = db.execute(
            f"SELECT max(total) FROM (SELECT j.seed, sum(e.mean_return) AS total "
            f"FROM '{base}/evals.parquet' e JOIN '{base}/job.parquet' j USING (job_id) "
            f"WHERE j.teacher = '{teacher}' AND e.step = 1 GROUP BY j.seed)"
        ).fetchone()
        assert float(rows[("total", teacher)]) == pytest.approx(expected)
    assert "10 of 10 cells complete (scale tiny)" in table.stderr


def test_the_figures_of_an_experiment(mine, tmp_path):
    for figure in ("learning-curves", "teacher-sampling"):
        drawn = report(mine, "--figure", figure, "--out", str(tmp_path / figure))
        assert drawn.returncode == 0, drawn.stderr
        assert (
            "no data" not in drawn.stderr and (tmp_path / f"{figure}.png").stat().st_size > 10_000
        )
    wrong = report(mine, "--figure", "alpha-learning-curves", "--out", str(tmp_path / "x"))
    assert wrong.returncode == 2 and "learning-curves, teacher-sampling" in wrong.stderr
    unknown = tscl(
        "report", "-x", "nope", "--experiments", str(mine / "mine.toml"), "-r", str(mine / "r")
    )
    assert unknown.returncode == 2 and "experiments: my-curriculum" in unknown.stderr


def test_a_single_task_experiment_has_a_row_per_task_from_each_tasks_own_job(tmp_path):
    grid = write_grid(tmp_path, steps=2)  # teacher "none", task = [Empty-5x5, DoorKey-5x5]
    assert tscl("run", str(grid), "-s", "tiny", "-r", str(tmp_path / "r")).returncode == 0
    table = tscl("report", "-x", "small", "--experiments", str(grid), "-r", str(tmp_path / "r"))
    assert table.returncode == 0, table.stderr
    assert "| Empty-5x5 |" in table.stdout and "| DoorKey-5x5 |" in table.stdout
    assert "| Total mean return | – |" in table.stdout  # no total across different jobs


def test_teacher_sampling_draws_the_job_only_chooses_and_its_title_names_it(mine, tmp_path):
    from tscl.experiments.parser import load_jobs
    from tscl.planning.selection import select
    from tscl.reports.figures import make_figure

    jobs = load_jobs(mine / "mine.toml", "tiny")
    (chosen,) = select(jobs, ["teacher=uniform", "seed=2"])
    fig, drawn = make_figure("teacher-sampling", [chosen], mine / "r", "tiny", selected=True)
    title = fig._suptitle.get_text()
    assert not drawn.empty
    assert (
        f"teacher uniform, observation ptr, transfer policy, seed 2, job {chosen.job_id}" in title
    )
    # the default (no --only) draws the best PPO teacher
    fig, _ = make_figure("teacher-sampling", jobs, mine / "r", "tiny")
    assert "teacher ppo" in fig._suptitle.get_text()
    drawn = tscl("report", "--figure", "teacher-sampling", "--experiments", str(mine / "mine.toml"),
                 "-r", str(mine / "r"), "--only", "teacher=uniform", "--only", "seed=2",
                 "--out", str(tmp_path / "sampling"))  # fmt: skip
    assert drawn.returncode == 0, drawn.stderr
    assert (tmp_path / "sampling.png").stat().st_size > 10_000
    table = report(mine, "--only", "teacher=uniform")
    assert table.returncode == 2 and "--only chooses the jobs of a figure" in table.stderr


def test_power_of_an_own_experiment_comes_from_its_stores_difference_and_spread(mine):
    from tscl.reports.power import seeds_needed

    done = report(mine, "--power")
    assert done.returncode == 0, done.stderr
    db = duckdb.connect()
    base = str(mine / "r" / "jobs" / "*")
    totals = {
        teacher: [t for (t,) in db.execute(
            f"SELECT sum(e.mean_return) FROM '{base}/evals.parquet' e JOIN '{base}/job.parquet' j "
            f"USING (job_id) WHERE j.teacher = '{teacher}' AND e.step = 1 GROUP BY j.seed"
        ).fetchall()]
        for teacher in ("uniform", "ppo")
    }  # fmt: skip
    (x, y) = sorted(totals, key=lambda t: -np.mean(totals[t]))
    difference = np.mean(totals[x]) - np.mean(totals[y])
    sigma = np.sqrt((np.var(totals[x], ddof=1) + np.var(totals[y], ddof=1)) / 2)
    row = next(line for line in done.stdout.splitlines() if line.startswith(f"| {x} | {y} |"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[2] == f"{difference:+.2f}" and cells[3].startswith(f"{sigma:.2f} (store")
    if difference == 0:  # (tiny students: both columns often total 0.00 on every seed)
        assert cells[4] == "none (no difference)"
    else:
        needed = seeds_needed(difference, sigma)
        assert cells[4] == ("more than 10,000" if needed is None else f"{needed:,}")
    assert "store difference" in done.stdout
