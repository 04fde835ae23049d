"""Reports on a small SYNTHETIC store: made-up evaluation rows written through the real store
API into a temporary folder (never mixed with real results), checked against hand-computed
values, the completeness summary against the jobs left out, and the provenance."""

import numpy as np
import pytest

from tscl.experiments.parser import Document, expand
from tscl.job.rows import JobRowBuilder
from tscl.job.store import JobStore
from tscl.reports import TABLES, build_table
from tscl.reports.render import cell_text, csv_text, explain, latex, markdown, summary
from tscl.reports.tables import TASKS

GRID = """
[scale.syn]
teacher_steps = 2
[experiment.baselines]
teacher = ["uniform", "lp", "thompson", "window"]
transfer = ["policy", "reward", "both"]
seed = [1, 2, 3]
[experiment.none]
teacher = "none"
task = ["Empty-5x5", "DoorKey-5x5"]
seed = [1, 2, 3]
"""


def synthetic_return(job, task_index: int) -> float:
    """A made-up mean return: 0.01 * seed on the first (task_index < seed) tasks, 0 elsewhere;
    lp is twice uniform; thompson 0 everywhere."""
    s = job.spec
    base = 0.01 * s.seed if task_index < s.seed else 0.0
    return {"uniform": base, "lp": 2 * base, "thompson": 0.0, "window": base}.get(s.teacher, base)


def write_job(root, job, final=False, value=synthetic_return):
    store = JobStore(root, job.job_id)
    last = job.spec.teacher_steps - 1
    rows = [
        {"job_id": job.job_id, "step": last, "total_student_steps": 100, "task": task,
         "mean_return": value(job, i), "std_return": 0.0, "episodes": 10,
         "solved": value(job, i) > 0}
        for i, task in enumerate(TASKS)
    ]  # fmt: skip
    store.write_part("evals", last, rows)
    if final:
        final_rows = [
            {"job_id": job.job_id, "eval_seed": k, "task": task, "mean_return": (k + 1) * 0.1 if i == 0 else 0.0,
             "std_return": 0.0, "episodes": 10, "solved": i == 0}
            for k in range(5) for i, task in enumerate(TASKS)
        ]  # fmt: skip
        store.write_part("final", 99, final_rows)
    store.compact()
    store.write_job_row(
        JobRowBuilder(job.spec, job.experiments, None).make("done", job.spec.teacher_steps)
    )


# Read only, so written once per module (and its tests kept on one worker).
pytestmark = pytest.mark.xdist_group("reports")


@pytest.fixture(scope="module")
def store(tmp_path_factory):
    tmp_path = tmp_path_factory.mktemp("synthetic-store")
    jobs = expand(Document.parse(GRID), "syn")
    left_out = next(
        j for j in jobs if (j.spec.teacher, j.spec.transfer, j.spec.seed) == ("window", "reward", 2)
    )
    for job in jobs:
        if job is not left_out:
            write_job(tmp_path, job, final=job.spec.teacher == "none")
    return tmp_path, jobs, left_out


def test_cells_match_hand_computed_values(store):
    root, jobs, _ = store
    result = build_table(TABLES["gridworld-transfer-baselines"], jobs, root, "syn")
    # uniform, policy: per seed s the total is s * 0.01 * s -> 0.01, 0.04, 0.09
    cell = result.cell("Policy", "total", "Uniform")
    assert cell.status == "complete" and cell.seeds == (1, 2, 3)
    assert cell.aggregate.value == pytest.approx(0.09)
    assert cell.aggregate.spread == pytest.approx(np.std([0.01, 0.04, 0.09], ddof=1))
    assert result.cell("Policy", "total", "LP").aggregate.value == pytest.approx(0.18)
    # solved: seed s solves s of 18 tasks -> max 3/18
    assert result.cell("Policy", "solved", "Uniform").aggregate.value == pytest.approx(3 / 18)
    assert result.cell("Both", "total", "Thompson").aggregate.value == 0.0
    mean = build_table(TABLES["gridworld-transfer-baselines"], jobs, root, "syn", "mean").cell(
        "Policy", "total", "Uniform"
    )
    assert mean.aggregate.value == pytest.approx(0.14 / 3)
    assert mean.aggregate.low <= mean.aggregate.value <= mean.aggregate.high
    iqm = build_table(TABLES["gridworld-transfer-baselines"], jobs, root, "syn", "iqm").cell(
        "Policy", "total", "Uniform"
    )
    # rliable and scipy trim int(0.25 * n) runs from each end: none of 3, so the IQM is the mean
    assert iqm.aggregate.value == pytest.approx(0.14 / 3)


def test_missing_jobs_are_shown_as_such_and_named_in_the_summary(store):
    root, jobs, left_out = store
    result = build_table(TABLES["gridworld-transfer-baselines"], jobs, root, "syn")
    cell = result.cell("Reward", "total", "Window")
    assert cell.status == "partial" and cell.seeds == (1, 3) and left_out.job_id in cell.needed
    assert result.missing_jobs() == [left_out.job_id]
    text = markdown(result)
    assert "(2/3 seeds)" in text and "| Total mean return |" in text
    assert "**0.18 ± 0.08**" in text  # LP is the best of its row
    report = summary(result, {left_out.job_id: "pending"}, "experiments.toml")
    assert "1 jobs missing (1 pending)" in report
    assert f"tscl run experiments.toml --scale syn --only job={left_out.job_id}" in report
    # a table whose jobs are not declared at all says so instead of showing numbers
    undeclared = build_table(TABLES["gridworld-transfer"], jobs, root, "syn")
    assert {c.status for c in undeclared.cells} == {"undeclared"}
    assert "not declared" in markdown(undeclared)


def test_provenance_and_formats(store):
    root, jobs, _ = store
    result = build_table(TABLES["gridworld-transfer-baselines"], jobs, root, "syn")
    text = explain(result)
    assert "Policy / Total mean return / Uniform: complete; seeds [1, 2, 3]; 54 store rows" in text
    assert r"\textbf{" in latex(result) and r"$\pm$" in latex(result)
    lines = csv_text(result).splitlines()
    assert lines[0].startswith("table,scale,stat,block,row,column,value,std")
    assert len(lines) == 1 + 3 * 7 * 4  # 3 transfers x 7 rows x 4 baselines


def test_best_results_none_column_uses_each_tasks_own_job(store):
    root, jobs, _ = store
    result = build_table(TABLES["gridworld-best"], jobs, root, "syn")
    assert result.cell("", "total", "None").status == "n/a"
    # none jobs exist for Empty-5x5 (task index 0) and DoorKey-5x5 (index 5): Empty-5x5's own
    # return is 0.01 * seed (index 0 < seed), DoorKey-5x5's is 0 (index 5 >= seed)
    assert result.cell("", "Empty-5x5", "None").aggregate.value == pytest.approx(0.03)
    assert result.cell("", "DoorKey-5x5", "None").aggregate.value == 0.0
    assert result.cell("", "FourRooms", "None").status == "undeclared"
    # % solved, like the total, needs every task: this grid declares None jobs for two of 18
    solved = result.cell("", "solved", "None")
    assert solved.aggregate is None and cell_text(solved, "max").startswith("needs every task")


def test_the_none_columns_percent_solved_is_each_tasks_best_seed_not_seeds_paired():
    """Tasks A, B, C: A solved by its seed 2 only, B by none, C by its one seed. By best seed:
    2 of 3 tasks. Pairing seeds by number (the old rule) would give seed 1: C alone solved
    (1/3) and seed 2: A alone (of A, B: 1/2), max 1/2: a number that describes no curriculum."""
    from types import SimpleNamespace

    from tscl.reports.build import _solved_by_best_seed

    def job(task, seed):
        return SimpleNamespace(job_id=f"{task}{seed}", spec=SimpleNamespace(task=task, seed=seed))

    returns = {("A", 1): 0.0, ("A", 2): 0.5, ("B", 1): 0.0, ("B", 2): 0.0, ("C", 1): 0.2}
    used = [job(task, seed) for task, seed in returns]
    data = {f"{task}{seed}": {task: value} for (task, seed), value in returns.items()}
    assert _solved_by_best_seed(used, data, ("A", "B", "C")).value == pytest.approx(2 / 3)
    assert _solved_by_best_seed(used, data, ("A", "B", "C", "D")) is None  # D has no job


def test_generality_uses_the_median_over_evaluation_seeds(store):
    root, jobs, _ = store
    result = build_table(TABLES["generality"], jobs, root, "syn")
    cell = result.cell("", "trained on Empty-5x5", "Total mean return")
    # final: eval seed k has return (k + 1) * 0.1 on the first task only -> median 0.3
    assert cell.aggregate.value == pytest.approx(0.3)
    # its provenance: the 3 seeds' jobs, 5 evaluation seeds x 18 tasks of final rows each
    assert cell.seeds == (1, 2, 3) and cell.store_rows == 3 * 5 * 18
    assert result.cell(
        "", "trained on Empty-5x5", "% environments solved"
    ).aggregate.value == pytest.approx(1 / 18)


@pytest.mark.slow
def test_the_report_command(store, tmp_path_factory):
    from helpers import tscl

    root, _, _ = store
    grid = tmp_path_factory.mktemp("grid") / "experiments.toml"
    grid.write_text(GRID)
    listing = tscl("report", "--list")
    assert listing.returncode == 0 and "tab:gridworldTransferBaseline" in listing.stdout
    args = (
        "report",
        "--table",
        "gridworld-transfer-baselines",
        "--scale",
        "syn",
        "-r",
        str(root),
        "--experiments",
        str(grid),
    )
    done = tscl(*args)
    assert done.returncode == 0 and "| Policy | Total mean return |" in done.stdout
    # the left-out job is the only unfinished job of its experiment: naming that is shortest
    assert "--scale syn --only experiment=baselines\n" in done.stderr, done.stderr
    assert tscl(*args, "--strict").returncode == 1
    out = tmp_path_factory.mktemp("out") / "table.tex"
    assert (
        tscl(*args, "--format", "latex", "--out", str(out)).returncode == 0
        and r"\begin{tabular}" in out.read_text()
    )
    assert tscl("report", "--table", "nope", "--experiments", str(grid)).returncode == 2


def test_the_thesis_numbers_are_shipped_for_every_table_and_shown_side_by_side(store):
    from tscl.reports.thesis import thesis_cells

    assert thesis_cells("gridworld-transfer")[("Policy", "total", "PTR")] == (4.44, 0.33)
    assert thesis_cells("gridworld-best")[("", "DoorKey-6x6", "Window")] == (0.81, None)
    assert thesis_cells("gridworld-best")[("", "total", "None")] == (
        None,
        None,
    )  # "-" in the thesis
    assert thesis_cells("gridworld-teacher-reward")[("Target", "total", "PTR")] == (3.6, 0.36)
    assert thesis_cells("gridworld-alpha")[("", "KeyCorridor-S3R3", "0.9")] == (0.004, 0.002)
    assert thesis_cells("teacher-mlp-vs-lstm")[("LSTM", "total", "RH")] == (3.12, None)
    assert thesis_cells("generality")[
        ("", "Curriculum ALP", "% environments solved")
    ] == pytest.approx((0.67, None))
    for name, spec in TABLES.items():  # every thesis cell has a cell of ours
        ours = {(b, r, c) for b, _ in spec.blocks for r in spec.rows for c, _ in spec.columns}
        assert set(thesis_cells(name)) <= ours, name
    root, jobs, _ = store
    result = build_table(TABLES["gridworld-transfer-baselines"], jobs, root, "syn")
    assert "0.09 ± 0.04 (thesis 1.75 ± 0.24, Δ -1.66)" in markdown(result, compare=True)


def test_the_reference_tables_are_reports_too():
    from tscl.reports.reference import render_reference

    text = render_reference("prevwork-results", "md")
    assert "| Best smooth increasing curriculum | 1.0 |" in text and "tab:prevwork_results" in text
    rows = render_reference("scenarios-vs-baseline", "csv").splitlines()
    assert rows[0] == "Scenario,Ours@50M,Google Baseline@50M" and len(rows) == 12
    assert '"Run, Pass and Shoot with Keeper",-0.05,0.18' in rows


FOOTBALL_GRID = """
[scale.syn]
teacher_steps = 2
[experiment.football-baselines]
suite = "football"
teacher = ["uniform", "lp", "thompson", "window"]
seed = 1
[experiment.football-cmdp]
suite = "football"
teacher = "ppo"
observation = ["rh", "ptr", "lp", "alp", "ema", "fs-ema"]
seed = 1
"""


def test_the_football_table_of_tab_gfootball_results(tmp_path):
    """SYNTHETIC football store: per job, scenario k returns (k - 5) / 10 for uniform, and
    the PPO teacher with the ALP observation 1.0 everywhere; the lp job is left out."""
    from tscl.reports.tables import FOOTBALL_TASKS
    from tscl.reports.thesis import thesis_cells

    jobs = expand(Document.parse(FOOTBALL_GRID), "syn")
    for job in jobs:
        if job.spec.teacher == "lp":
            continue
        store = JobStore(tmp_path, job.job_id)
        value = (lambda k: 1.0) if job.spec.observation == "alp" and job.spec.teacher == "ppo" else (
            lambda k: (k - 5) / 10
        )  # fmt: skip
        rows = [
            {"job_id": job.job_id, "step": 1, "total_student_steps": 100, "task": task,
             "mean_return": value(k), "std_return": 0.0, "episodes": 1, "solved": value(k) > 0}
            for k, task in enumerate(FOOTBALL_TASKS)
        ]  # fmt: skip
        store.write_part("evals", 1, rows)
        store.compact()
        store.write_job_row(JobRowBuilder(job.spec, job.experiments, None).make("done", 2))
    result = build_table(TABLES["football"], jobs, tmp_path, "syn")
    uniform_total = sum((k - 5) / 10 for k in range(11))  # 0.0
    assert result.cell("", "total", "Uniform").aggregate.value == pytest.approx(uniform_total)
    assert result.cell("", "solved", "Uniform").aggregate.value == pytest.approx(5 / 11)
    assert result.cell("", "11 vs 11 hard", "Window").aggregate.value == pytest.approx(0.5)
    assert result.cell("", "total", "CMDP ALP").aggregate.value == pytest.approx(11.0)
    assert result.cell("", "total", "LP").status == "missing"
    assert result.cell("", "total", "CMDP LP").status == "complete"  # LP the observation
    text = markdown(result, compare=True)
    assert "(thesis 1.84, Δ +9.16)" in text  # CMDP ALP: 11.00 vs the thesis's 1.84
    assert thesis_cells("football")[("", "Run Pass and Shoot with Keeper", "CMDP ALP")] == (
        0.05,
        None,
    )
    assert len(result.missing_jobs()) == 1


def test_two_matching_jobs_with_one_seed_are_refused_not_overwritten(tmp_path):
    """A grid whose uniform jobs also vary the learning rate and the entropy coefficient, which
    gridworld-transfer-baselines does not pin: its cells match three jobs with seed 1. Keeping
    any one would be a silent choice. The message names every key that tells them apart."""
    from tscl.foundation.errors import UsageError

    grid = """
    [scale.syn]
    teacher_steps = 2
    [experiment.lr]
    teacher = "uniform"
    student.learning_rate = [1e-3, 3e-4]
    seed = 1
    [experiment.entropy]
    teacher = "uniform"
    student.learning_rate = 1e-3
    student.entropy_loss_coefficient = 0.02
    seed = 1
    """
    jobs = expand(Document.parse(grid), "syn")
    for job in jobs:
        write_job(tmp_path, job)
    with pytest.raises(UsageError) as error:
        build_table(TABLES["gridworld-transfer-baselines"], jobs, tmp_path, "syn")
    ids = ", ".join(j.job_id for j in jobs)
    assert str(error.value) == (
        f"report cell Policy/total/Uniform: 3 matching jobs have seed 1 ({ids}), differing in "
        "student.learning_rate, student.entropy_loss_coefficient; keep one with --only KEY=VALUE"
    )
    # a table without blocks names the cell by the table's name
    with pytest.raises(UsageError, match=r"^report cell gridworld-best/total/Uniform: 3 "):
        build_table(TABLES["gridworld-best"], jobs, tmp_path, "syn")
    with pytest.raises(UsageError, match=r": 2 matching jobs have seed 1 .*learning_rate;"):
        build_table(TABLES["gridworld-transfer-baselines"], jobs[:2], tmp_path, "syn")
    # narrowed to one of them, the table builds
    build_table(TABLES["gridworld-transfer-baselines"], jobs[:1], tmp_path, "syn")


def test_a_runs_statistic_on_a_table_of_final_evaluations_is_refused(store):
    from tscl.foundation.errors import UsageError

    root, jobs, _ = store
    with pytest.raises(UsageError) as error:
        build_table(TABLES["generality"], jobs, root, "syn", "mean-runs")
    assert str(error.value) == (
        "--stat mean-runs: generality's cells are medians over evaluation seeds, not runs x "
        "tasks scores; use max, mean, iqm"
    )


def test_every_cell_of_a_table_is_there_and_the_none_total_is_not_applicable(store):
    root, jobs, _ = store
    spec = TABLES["gridworld-best"]
    result = build_table(spec, jobs, root, "syn")
    assert len(result.cells) == len(spec.blocks) * len(spec.rows) * len(spec.columns)
    none_total = result.cell("", "total", "None")
    assert none_total.status == "n/a" and none_total.aggregate is None
    assert (none_total.needed, none_total.used, none_total.seeds, none_total.store_rows) == (
        (),
        (),
        (),
        0,
    )
    assert result.cell("", "total", "Uniform").status == "complete"  # the next column is built


def test_total_and_solved_both_need_every_task():
    from tscl.reports.build import row_value

    returns = {"Empty-5x5": 0.5, "DoorKey-5x5": 0.0, "FourRooms": 0.25}
    tasks = tuple(returns)
    assert row_value("total", returns, tasks) == 0.75
    assert row_value("solved", returns, tasks) == pytest.approx(2 / 3)  # 0.0 is not solved
    for row in ("total", "solved"):  # one task missing: no value, for either row
        assert row_value(row, returns, (*tasks, "Empty-6x6")) is None
    assert row_value("solved", {}, ()) is None
    assert row_value("FourRooms", returns, tasks) == 0.25
    assert row_value("Empty-6x6", returns, tasks) is None


def test_runs_x_tasks_cells_match_hand_computed_values(store):
    """Under a runs x tasks statistic a cell pools every (seed, task) score of its column.
    Uniform with policy transfer: seed s scores 0.01 * s on the first s of the 18 tasks, so
    the 54 scores are 0.01; 0.02, 0.02; 0.03, 0.03, 0.03 and 48 zeros (sum 0.14)."""
    root, jobs, _ = store
    spec = TABLES["gridworld-transfer-baselines"]

    tables = {}  # each statistic's table built once: every cell bootstraps 2,000 resamples

    def cell(stat, row, block="Policy", column="Uniform"):
        if stat not in tables:
            tables[stat] = build_table(spec, jobs, root, "syn", stat)
        return tables[stat].cell(block, row, column).aggregate

    assert cell("mean-runs", "total").value == pytest.approx(0.14 / 54)
    assert cell("optimality-gap", "total").value == pytest.approx(1 - 0.14 / 54)
    assert cell("median-runs", "total").value == 0.0  # 15 of the 18 task means are 0
    assert cell("iqm-runs", "total").value == 0.0  # the middle half of 54 is all zeros
    assert cell("mean-runs", "solved").value == pytest.approx(6 / 54)  # scores above 0
    # a task row is that task's runs alone: Empty-16x16 is the 4th task, no seed scores there
    assert TASKS.index("Empty-16x16") == 3 and cell("mean-runs", "Empty-16x16").value == 0.0
    assert cell("mean-runs", "total", "Policy", "LP").value == pytest.approx(0.28 / 54)
    # window with reward transfer lacks seed 2: 36 scores, 0.01 and 0.03 x 3 (sum 0.10)
    assert cell("mean-runs", "total", "Reward", "Window").value == pytest.approx(0.10 / 36)
    found = cell("mean-runs", "total")
    assert found.low <= found.value <= found.high


def test_column_run_scores_are_each_tasks_runs_of_the_column(store):
    from tscl.foundation.errors import UsageError
    from tscl.reports.build import column_run_scores

    root, jobs, _ = store
    scores = column_run_scores(TABLES["gridworld-transfer-baselines"], jobs, root, "syn")
    assert set(scores) == {
        (block, column) for block in ("Policy", "Reward", "Both")
        for column in ("Uniform", "LP", "Thompson", "Window")
    }  # fmt: skip
    assert scores[("Policy", "Uniform")][TASKS[0]] == pytest.approx([0.01, 0.02, 0.03])
    assert scores[("Policy", "LP")][TASKS[2]] == pytest.approx([0.0, 0.0, 0.06])
    assert scores[("Reward", "Window")][TASKS[0]] == pytest.approx([0.01, 0.03])  # no seed 2
    with pytest.raises(UsageError, match="medians over evaluation seeds"):
        column_run_scores(TABLES["generality"], jobs, root, "syn")


def test_power_rows_pair_each_column_with_the_next_by_thesis_total(store):
    """Policy block, thesis totals LP 2.71 > Window 2.28 > Thompson 1.94 > Uniform 1.75: the
    pairs are the neighbours in that order, each sigma pooled from the two columns' per-seed
    totals in the store (Uniform and Window 0.01, 0.04, 0.09; LP twice that; Thompson 0)."""
    from tscl.reports.power import markdown, power_rows, seeds_needed

    root, jobs, _ = store
    spec = TABLES["gridworld-transfer-baselines"]
    rows = power_rows(spec, jobs, root, "syn")
    policy = [r for r in rows if r.block == "Policy"]
    assert [(r.x, r.y) for r in policy] == [("LP", "Window"), ("Window", "Thompson"),
                                            ("Thompson", "Uniform")]  # fmt: skip
    base, zero = np.std([0.01, 0.04, 0.09], ddof=1), 0.0
    lp_window = policy[0]
    assert lp_window.difference == pytest.approx(2.71 - 2.28)
    assert lp_window.sigma == pytest.approx(np.sqrt(((2 * base) ** 2 + base**2) / 2))
    assert lp_window.sigma_source == "store (3+ seeds)"
    assert lp_window.seeds == seeds_needed(2.71 - 2.28, lp_window.sigma)
    assert lp_window.seeds_declared == 3
    assert policy[1].sigma == pytest.approx(np.sqrt((base**2 + zero**2) / 2))
    # Reward: Thompson 2.83 > Uniform 0.80 > LP 0.51 > Window 0.45; Window has seeds 1 and 3
    reward = [r for r in rows if r.block == "Reward"]
    assert [(r.x, r.y) for r in reward][-1] == ("LP", "Window")
    assert reward[-1].sigma_source == "store (2+ seeds)"
    assert reward[-1].sigma == pytest.approx(
        np.sqrt(((2 * base) ** 2 + np.std([0.01, 0.09], ddof=1) ** 2) / 2)
    )
    assert reward[-1].seeds_declared == 3  # what the file declares, not what has run
    text = markdown(spec, "syn", rows)
    line = f"| Policy | LP | Window | +0.43 | {lp_window.sigma:.2f} (store (3+ seeds)) |"
    assert line in text
    warn = " (too few)" if lp_window.seeds > 3 else ""
    assert text.splitlines()[6].endswith(f"| {lp_window.seeds} | 3{warn} |")


def none_return(job, task_index: int) -> float:
    """A made-up mean return for single-task jobs where the later seed is not the better one:
    seed 1 scores 0.5 on the even task indices, seed 2 0.25 on the multiples of 3."""
    if job.spec.seed == 1:
        return 0.5 if task_index % 2 == 0 else 0.0
    return 0.25 if task_index % 3 == 0 else 0.0


def test_the_none_column_takes_each_task_from_its_own_single_task_jobs(tmp_path):
    """Every job evaluates on all 18 tasks, but the None column's task t reads only the jobs
    trained on t. Solved: t is solved when its best seed scores above 0 (t even, or a multiple
    of 3: 9 + 3 of 18), not its last seed (6 of 18)."""
    from tscl.reports.build import column_run_scores

    grid = f"""
    [scale.syn]
    teacher_steps = 2
    [experiment.none]
    teacher = "none"
    task = {list(TASKS)!r}
    seed = [1, 2]
    """.replace("'", '"')
    jobs = expand(Document.parse(grid), "syn")
    for job in jobs:
        write_job(tmp_path, job, value=none_return)
    spec = TABLES["gridworld-best"]
    result = build_table(spec, jobs, tmp_path, "syn")
    solved = result.cell("", "solved", "None")
    assert solved.aggregate.value == pytest.approx(12 / 18)
    assert (solved.seeds, solved.counted, len(solved.needed)) == ((1, 2), "jobs", 36)
    assert result.cell("", "total", "None").status == "n/a"  # the thesis leaves it empty
    first = result.cell("", TASKS[0], "None")  # its own two jobs: 0.5 and 0.25
    assert (first.aggregate.value, first.seeds, first.counted) == (0.5, (1, 2), "seeds")
    assert result.cell("", TASKS[3], "None").aggregate.value == 0.25
    scores = column_run_scores(spec, jobs, tmp_path, "syn")[("", "None")]
    assert [scores[TASKS[t]] for t in (0, 1, 3)] == [[0.5, 0.25], [0.0, 0.0], [0.0, 0.25]]
    # runs x tasks: the total over all 36 runs x tasks, (9 * 0.5 + 6 * 0.25) / 36
    runs = build_table(spec, jobs, tmp_path, "syn", "mean-runs").cell("", "total", "None")
    assert runs.aggregate.value == pytest.approx(1 / 6)
    assert (runs.seeds, runs.counted, len(runs.needed)) == ((1, 2), "jobs", 36)
    # ... and needs every task: without the last task's jobs it is missing
    some = [j for j in jobs if j.spec.task != TASKS[-1]]
    assert (
        build_table(spec, some, tmp_path, "syn", "mean-runs").cell("", "total", "None").aggregate
        is None
    )


def test_power_rows_fall_back_to_the_thesis_spread_then_to_none(store):
    """With one seed per column the store has no spread: the thesis's "± std" is pooled
    instead; gridworld-best's thesis totals have none, so no number of seeds is given. Its
    pairs follow the thesis's totals, CMDP 4.44 > Thompson 2.83 > LP 2.71 > Window 2.27 >
    Uniform 1.75 (None has no total)."""
    from tscl.reports.power import power_rows, seeds_needed
    from tscl.reports.thesis import thesis_cells

    root, jobs, _ = store
    one = [j for j in jobs if j.spec.seed == 1]
    rows = power_rows(TABLES["gridworld-transfer-baselines"], one, root, "syn")
    thesis = thesis_cells("gridworld-transfer-baselines")
    (vx, sx), (vy, sy) = thesis[("Policy", "total", "LP")], thesis[("Policy", "total", "Window")]
    first = rows[0]
    assert (first.block, first.x, first.y, first.sigma_source) == (
        "Policy",
        "LP",
        "Window",
        "thesis",
    )
    assert first.sigma == pytest.approx(np.sqrt((sx**2 + sy**2) / 2))
    assert first.difference == pytest.approx(vx - vy)
    assert first.seeds == seeds_needed(vx - vy, first.sigma) and first.seeds > 1
    assert first.seeds_declared == 1
    best = power_rows(TABLES["gridworld-best"], one, root, "syn")
    assert [(r.x, r.y) for r in best] == [("CMDP", "Thompson"), ("Thompson", "LP"),
                                          ("LP", "Window"), ("Window", "Uniform")]  # fmt: skip
    assert {(r.sigma, r.sigma_source, r.seeds) for r in best} == {(None, "none", None)}
    assert [r.difference for r in best] == pytest.approx([1.61, 0.12, 0.44, 0.52])


def test_the_power_table_in_full():
    from tscl.reports.power import PowerRow, markdown

    rows = [
        PowerRow("Policy", "LP", "Window", 0.43, 0.325, "thesis", 11, 3),
        PowerRow("Policy", "Window", "LP", -0.1, 0.2, "store (3+ seeds)", 3, 3),
        PowerRow("Reward", "LP", "Uniform", 0.0, 0.1, "thesis", None, 3),
        PowerRow("Reward", "Uniform", "Window", 0.01, 0.5, "thesis", None, 3),
        PowerRow("Both", "LP", "Uniform", 0.2, None, "none", None, 0),
    ]
    assert markdown(TABLES["gridworld-transfer-baselines"], "syn", rows) == (
        "### Seeds needed to tell columns apart: Baselines: transfer methods "
        "(tab:gridworldTransferBaseline, scale syn)\n"
        "\n"
        "Two-sided two-sample t-test on per-seed totals, alpha 0.05, power 80%; difference: the "
        "thesis's totals; sigma: the per-seed std of the total (pooled), from the store where "
        "both columns have 2+ seeds, else the thesis's ± std.\n"
        "\n"
        "| block | X | Y | thesis difference | sigma (from) | seeds needed per column | declared |\n"
        "|---|---|---|---|---|---|---|\n"
        "| Policy | LP | Window | +0.43 | 0.33 (thesis) | 11 | 3 (too few) |\n"
        "| Policy | Window | LP | -0.10 | 0.20 (store (3+ seeds)) | 3 | 3 |\n"
        "| Reward | LP | Uniform | +0.00 | 0.10 (thesis) | none (no difference) | 3 |\n"
        "| Reward | Uniform | Window | +0.01 | 0.50 (thesis) | more than 10,000 | 3 (too few) |\n"
        "| Both | LP | Uniform | +0.20 | – | no spread known | 0 |\n"
    )
    # one definition of "too few" for the table, the report's note and `tscl plan`'s warning
    assert [r.too_few for r in rows] == [True, False, False, True, False]
    unblocked = markdown(
        TABLES["gridworld-best"], "syn", [PowerRow("", "LP", "Window", 0.44, None, "none", None, 1)]
    )
    assert unblocked.splitlines()[4:] == [
        "| X | Y | thesis difference | sigma (from) | seeds needed per column | declared |",
        "|---|---|---|---|---|---|",
        "| LP | Window | +0.44 | – | no spread known | 1 |",
    ]


def test_bold_follows_the_numbers_as_printed():
    """A row whose cells all read 0.00 has no best even if one is 0.004; cells that read the
    same are bold together (as the thesis bolds its ties)."""
    from tscl.reports.build import Cell
    from tscl.reports.render import _best
    from tscl.reports.statistics import Aggregate

    def cell(value: float, row: str = "KeyCorridor-S3R2") -> Cell:
        return Cell("policy", row, "LP", Aggregate(value, 0.0), ("a",), ("a",), (1,), 1)

    assert _best([cell(0.0), cell(0.004), cell(0.001)]) == set()
    assert _best([cell(0.071), cell(0.068), cell(0.06)]) == {0, 1}
    solved = [cell(0.556, "solved"), cell(0.5551, "solved"), cell(0.4, "solved")]
    assert _best(solved) == {0, 1}  # both read 56%
    assert _best([cell(0.3), cell(0.1)], lower_is_better=True) == {1}


def test_the_zoos_learned_column_takes_the_learned_teacher_not_its_own_torso_variant():
    """Both experiments' jobs share every other key: without shared_torso in the column's
    filters a cell finds two jobs per seed and the zoo's report fails."""
    from pathlib import Path

    from tscl.experiments.parser import load_jobs
    from tscl.planning.selection import matches
    from tscl.reports.tables import TABLES

    jobs = load_jobs(Path(__file__).parent.parent / "experiments.toml", "thesis")
    learned = dict(TABLES["teacher-zoo"].columns)["Learned"]
    found = [j for j in jobs if matches(j, learned)]
    assert sorted(j.spec.seed for j in found) == [1, 2, 3]
    assert all("gridworld-learned-teacher" in j.experiments for j in found)
    own = dict(TABLES["teacher-zoo"].columns)["Learned (own torso)"]
    found = [j for j in jobs if matches(j, own)]
    assert sorted(j.spec.seed for j in found) == [1, 2, 3]
    assert all(j.experiments == ("gridworld-learned-teacher-separate",) for j in found)


def test_no_table_column_has_a_comma_in_its_name():
    """--compare-columns takes a comma-separated list: a column named with a comma could not
    be compared (as "Learned, own torso" could not)."""
    from tscl.reports.tables import TABLES

    named = [(t.name, c) for t in TABLES.values() for c, _ in t.columns if "," in c]
    assert not named


def _configured_return(job, task_index: int) -> float:
    """SYNTHETIC returns where the transfer method matters: Thompson with reward transfer has
    seed 1 best on task 0 alone (0.5) but seed 2 best in total (0.3 on tasks 0-2: 0.9); with
    policy transfer 0.2 on task 3 only; uniform and the rest return nothing."""
    s = job.spec
    if s.teacher != "thompson":
        return 0.0
    if s.transfer == "reward":
        return {1: 0.5 if task_index == 0 else 0.0, 2: 0.3 if task_index < 3 else 0.0}.get(
            s.seed, 0.0
        )
    return 0.2 if s.transfer == "policy" and task_index == 3 else 0.0


def test_best_results_take_each_teachers_best_configuration_and_its_best_run(tmp_path):
    jobs = expand(Document.parse(GRID), "syn")
    left_out = next(
        j for j in jobs if (j.spec.teacher, j.spec.transfer, j.spec.seed) == ("lp", "both", 3)
    )
    for job in jobs:
        if job is not left_out:
            write_job(tmp_path, job, value=_configured_return)
    result = build_table(TABLES["gridworld-best"], jobs, tmp_path, "syn")
    thompson = result.choices[("", "Thompson")]
    assert (thompson.label, thompson.total, thompson.provisional) == (
        "Reward",
        pytest.approx(0.9),
        False,
    )
    cells = {row: result.cell("", row, "Thompson") for row in ("total", "solved", *TASKS)}
    # the run of seed 2, not each task's best seed: task 0 reads 0.3, not seed 1's 0.5
    assert cells[TASKS[0]].aggregate.value == pytest.approx(0.3)
    assert {c.run for c in cells.values()} == {thompson.run}
    assert sum(cells[t].aggregate.value for t in TASKS) == pytest.approx(
        cells["total"].aggregate.value
    )
    assert cells["solved"].aggregate.value == pytest.approx(3 / 18)
    assert cell_text(cells[TASKS[0]], "max") == "0.30"  # one run's value: no "± 0.00"
    # all-zero columns tie: the configuration declared first (policy), the lower seed
    uniform = result.choices[("", "Uniform")]
    assert uniform.label == "Policy" and result.cell("", "total", "Uniform").seeds == (1,)
    # LP's both-transfer seed 3 is not done: its choice may change, and the summary names it
    assert result.choices[("", "LP")].missing == (left_out.job_id,)
    assert left_out.job_id in result.missing_jobs()
    note = markdown(result).split("\n\n")[-2]  # above the line on % solved
    assert "Thompson: reward transfer, seed 2" in note and "provisional: 1 runs" in note
    # the maximum per task over seeds, policy transfer, stays available under its own name
    per_task = build_table(TABLES["gridworld-best-per-task"], jobs, tmp_path, "syn")
    assert per_task.cell("", TASKS[3], "Thompson").aggregate.value == pytest.approx(0.2)
    assert per_task.cell("", TASKS[0], "Thompson").aggregate.value == 0.0
    # a statistic over seeds is over the chosen configuration's seeds
    mean = build_table(TABLES["gridworld-best"], jobs, tmp_path, "syn", "mean")
    assert mean.cell("", "total", "Thompson").aggregate.value == pytest.approx((0.5 + 0.9) / 3)


def test_the_thesis_cells_from_another_run_are_found_in_its_transcribed_tables():
    """tab:gridworldBestResults's CMDP total (4.44) is the PTR run's of
    tab:gridworldTransferMethod, but its Empty-16x16 (0.82), DoorKey-16x16 (0.17) and
    MultiRoom-N2-S4 (0.15) are the EMA run's; its Thompson column is the reward transfer run."""
    from tscl.reports.thesis import best_results_sources

    sources = best_results_sources()
    assert sources["Thompson"].configuration == "Reward" and not sources["Thompson"].other_runs
    assert sources["LP"].configuration == "Policy" and not sources["LP"].other_runs  # 0.93/0.92
    cmdp = sources["CMDP"]
    assert cmdp.configuration == "Policy, PTR"
    for task in ("Empty-16x16", "DoorKey-16x16", "MultiRoom-N2-S4"):
        assert cmdp.other_runs[task] == "Policy, EMA"
    assert "KeyCorridor-S3R3" not in cmdp.other_runs  # 0.0 in both


def test_the_comparison_marks_a_thesis_cell_of_another_run(store):
    root, jobs, _ = store
    text = markdown(build_table(TABLES["gridworld-best"], jobs, root, "syn"), compare=True)
    assert "thesis 0.82†" in text and "thesis 0.93," in text  # CMDP Empty-16x16, Empty-5x5
    assert "† The thesis's number is another run's" in text


def test_a_cell_of_one_seed_says_so_instead_of_a_spread_of_zero(store):
    """`tscl report` of a one-seed grid once read "0.01 ± 0.00": one seed has no spread."""
    root, jobs, _ = store
    one = [j for j in jobs if j.spec.seed == 1]
    result = build_table(TABLES["gridworld-transfer-baselines"], one, root, "syn")
    cell = result.cell("Policy", "total", "Uniform")
    assert cell.seeds == (1,) and cell.aggregate.spread is None
    assert cell_text(cell, "max") == "0.01 (1 seed)"
    assert "0.01 (1 seed)" in markdown(result) and "± 0.00" not in markdown(result)
    assert "0.01 (1 seed)" in latex(result) and r"$\pm$ 0.00" not in latex(result)
    row = next(r for r in csv_text(result).splitlines() if ",Policy,total,Uniform," in r)
    assert row.split(",")[7] == ""  # std: empty, not 0
    mean = build_table(TABLES["gridworld-transfer-baselines"], one, root, "syn", "mean")
    assert cell_text(mean.cell("Policy", "total", "Uniform"), "mean") == "0.01 (1 seed)"
