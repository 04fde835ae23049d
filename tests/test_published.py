"""The published stores (measured thesis-scale rows shipped in the repository):
results/published/ holds rows of this tscl's algorithm version, results/published/previous/
those of version 2 (before the value loss was the thesis's). Each holds only jobs that
experiments.toml declares at the thesis scale under its version, each finished, with rows a
reader can query. The report tests below read the complete version-2 store: they check the
reports on real rows, whatever version wrote them."""

import csv
import io
import os
import re
import subprocess
import sys
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from helpers import load_script

from tscl import ALGORITHM_VERSION
from tscl.experiments.parser import load_jobs
from tscl.job.store import JobStore, connect, job_dirs

# Each test reads the 13 MB store or runs `tscl report` on it (3-7 s apiece on 2 busy cores):
# the slow part (the quick part fails an unmarked test over 5 s, tests/conftest.py)
pytestmark = pytest.mark.slow

ROOT = Path(__file__).resolve().parent.parent
PUBLISHED = ROOT / "results" / "published"
PREVIOUS = PUBLISHED / "previous"
STORES = [(PUBLISHED, ALGORITHM_VERSION), (PREVIOUS, 2)]
# `tscl report` on the version-2 store
PREVIOUS_ARGS = ("--results", "results/published/previous", "--algorithm-version", "2")
needs_previous = pytest.mark.skipif(
    not job_dirs(PREVIOUS), reason="no published results in this checkout"
)


@pytest.mark.parametrize(("store", "version"), STORES, ids=["published", "previous"])
def test_published_jobs_are_the_declared_thesis_jobs_and_finished(store, version):
    folders = job_dirs(store)
    if not folders:
        pytest.skip(f"no jobs in {store}")
    jobs = load_jobs(ROOT / "experiments.toml", "thesis", version)
    declared = {job.job_id: job for job in jobs}
    for folder in folders:
        assert folder.name in declared, f"{folder.name} is not a thesis-scale job of the file"
        row = JobStore(store, folder.name).job_row()
        assert row["status"] == "done" and row["scale"] == "thesis"
        assert row["algorithm_version"] == version
        assert not (folder / "checkpoint.pt").exists() and not (folder / "log.txt").exists()
    db = connect(store)
    counts = dict(db.execute("SELECT job_id, count(*) FROM final GROUP BY job_id").fetchall())
    for folder in folders:
        spec = declared[folder.name].spec
        assert counts[folder.name] == 18 * spec.final_eval_seeds  # every task, every seed


def test_the_readme_counts_the_published_jobs_it_ships():
    readme = " ".join((ROOT / "README.md").read_text().split())
    assert f"ships the rows of {len(job_dirs(PUBLISHED))} jobs" in readme
    assert f"keeps the {len(job_dirs(PREVIOUS))} jobs of algorithm version 2" in readme


def test_the_published_stores_stay_small():
    size = sum(f.stat().st_size for f in PUBLISHED.rglob("*") if f.is_file())
    assert size < 50e6  # rows only, under the third published-results issue's 50 MB (decimal)


def test_the_queue_on_a_fresh_machine_skips_the_published_jobs(tmp_path):
    """scripts/maintenance/published_queue.sh copies the published store's finished jobs into
    an empty results folder before its runs, so that `tscl run` does not run them again (here
    `true` stands in for tscl: only the copying is under test), and keeps a job it finds."""
    folders = job_dirs(PUBLISHED)
    if not folders:
        pytest.skip("no published results in this checkout")
    results = tmp_path / "thesis"
    kept = results / "jobs" / folders[0].name
    kept.mkdir(parents=True)
    (kept / "mine").touch()
    script = ROOT / "scripts" / "maintenance" / "published_queue.sh"
    subprocess.run(
        ["bash", str(script), str(results)],
        env={"PATH": os.environ["PATH"], "TSCL": "true"},
        check=True,
    )
    assert {f.name for f in job_dirs(results)} == {f.name for f in folders}
    assert (kept / "mine").exists() and not (kept / "job.parquet").exists()
    for folder in folders[1:]:
        assert JobStore(results, folder.name).job_row()["status"] == "done"


@needs_previous
def test_an_older_versions_store_is_refused_without_its_version_and_read_with_it():
    """Reports never mix versions: this tscl's jobs have other ids, so a version-2 store is
    refused with the option that reads it, and read with it."""
    refused = subprocess.run(
        [str(Path(sys.executable).parent / "tscl"), "report", "--table", "gridworld-best",
         "--results", "results/published/previous"], cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert refused.returncode == 2
    assert "holds rows of algorithm version 2 only" in refused.stderr
    assert "--algorithm-version 2" in refused.stderr
    read = _tscl("report", "--table", "gridworld-best", *PREVIOUS_ARGS)
    assert "Rows of algorithm version 2; this tscl runs version" in read.stderr
    assert not any(line.startswith("  tscl run") for line in read.stderr.splitlines())


@needs_previous
def test_docs_results_is_what_the_script_makes_of_the_published_store():
    module = load_script("results_doc")
    assert (ROOT / "docs" / "results.md").read_text() == module.page(PUBLISHED.resolve())


def test_every_figure_the_page_shows_is_committed_and_the_ppo_map_is_drawn(tmp_path):
    shown = re.findall(r"\]\(figures/([^)]+)\)", (ROOT / "docs" / "results.md").read_text())
    assert shown and all((ROOT / "docs" / "figures" / name).is_file() for name in shown), shown
    module = load_script("results_doc")
    module.PPO_SAMPLING = tmp_path / "ppo.png"
    module.ppo_sampling(PUBLISHED.resolve())
    assert module.PPO_SAMPLING.stat().st_size > 10_000


def _tscl(*args):
    command = [str(Path(sys.executable).parent / "tscl"), *args]
    return subprocess.run(command, cwd=ROOT, capture_output=True, text=True, check=True)


@needs_previous
def test_the_none_columns_percent_solved_counts_tasks_solved_by_their_best_seed():
    """The thesis's definition (its 50% is 9 of 18 best-seed None values above 0), checked
    against SQL written here on the real published rows, not against the report's own code."""
    db = connect(PREVIOUS)
    best = db.execute(
        "SELECT j.task, max(e.mean_return) FROM evals e JOIN jobs j USING (job_id) "
        "WHERE j.teacher = 'none' AND e.step = j.teacher_steps - 1 AND e.task = j.task "
        "GROUP BY j.task"
    ).fetchall()
    jobs = db.execute("SELECT count(*) FROM jobs WHERE teacher = 'none'").fetchone()[0]
    assert len(best) == 18
    solved = sum(value > 0 for _, value in best)
    table = _tscl("report", "--table", "gridworld-best", *PREVIOUS_ARGS,
                  "--compare", "thesis").stdout  # fmt: skip
    row = next(line for line in table.splitlines() if line.startswith("| % environments solved"))
    none_cell = row.split("|")[2].strip()
    assert none_cell.startswith(f"{round(100 * solved / 18)}% ({jobs}/54 jobs)"), none_cell
    assert "(thesis 50%" in none_cell  # --compare thesis shows the published number


@needs_previous
def test_explain_goes_to_stderr_so_csv_stays_valid():
    import csv
    import io

    result = _tscl("report", "--table", "gridworld-best", *PREVIOUS_ARGS,
                   "--format", "csv", "--explain")  # fmt: skip
    rows = list(csv.reader(io.StringIO(result.stdout)))
    assert len({len(r) for r in rows}) == 1  # every line a row of the table
    assert "provenance of gridworld-best" in result.stderr


@needs_previous
@pytest.mark.parametrize(
    "args",
    [
        ("--table", "sample-efficiency"),
        ("--table", "gridworld-best", "--power"),
        ("--table", "gridworld-best", "--compare-columns", "LP,Uniform"),
    ],
)
def test_every_report_renders_in_every_format(args, monkeypatch):
    """One renderer for every table (tscl.reports.render.plain_table): --format is never
    ignored, as it was for sample-efficiency, nor refused. (In this process: the command line
    is the same, without three interpreters importing torch.)"""
    from typer.testing import CliRunner

    from tscl.cli import app

    monkeypatch.chdir(ROOT)  # the experiments file and the store, as from the repository
    shown = {}
    for fmt in ("md", "latex", "csv"):
        result = CliRunner().invoke(app, ["report", *args, *PREVIOUS_ARGS, "--format", fmt])
        assert result.exit_code in (0, 1), result.output  # 1: a table with missing cells
        shown[fmt] = result.stdout
    assert shown["md"].startswith("### ") and "|---|" in shown["md"]
    assert r"\begin{tabular}" in shown["latex"] and "|" not in shown["latex"].split("\n")[2]
    rows = list(csv.reader(io.StringIO(shown["csv"])))
    assert len(rows) >= 2 and len({len(r) for r in rows}) == 1


@needs_previous
def test_probability_of_improvement_of_two_teachers_on_the_published_rows():
    """LP over Uniform, every published seed of each: per task, over every pair of an LP run and
    a Uniform run, 1 if LP's return is higher, 1/2 if equal, 0 otherwise (the Mann-Whitney
    statistic over m x n), averaged over the 18 tasks; computed here in SQL from the rows."""
    db = connect(PREVIOUS)
    last = (
        "SELECT e.task, j.seed, e.mean_return FROM evals e JOIN jobs j USING (job_id) "
        "WHERE j.teacher = ? AND j.transfer = 'policy' AND e.step = j.teacher_steps - 1"
    )
    runs: dict[str, dict[str, list[float]]] = {"lp": {}, "uniform": {}}
    for teacher, per_task in runs.items():
        for task, _, value in db.execute(last, [teacher]).fetchall():
            per_task.setdefault(task, []).append(value)
    lp, uniform = runs["lp"], runs["uniform"]
    assert len(lp) == len(uniform) == 18

    def better(x: float, y: float) -> float:
        return 1.0 if x > y else 0.5 if x == y else 0.0

    expected = (
        sum(
            sum(better(x, y) for x in lp[t] for y in uniform[t]) / (len(lp[t]) * len(uniform[t]))
            for t in lp
        )
        / 18
    )
    text = _tscl("report", "--table", "gridworld-best", *PREVIOUS_ARGS,
                 "--compare-columns", "LP,Uniform", "--format", "csv").stdout  # fmt: skip
    import csv
    import io

    (row,) = list(csv.DictReader(io.StringIO(text)))
    assert (row["x"], row["y"], row["tasks"]) == ("LP", "Uniform", "18")
    assert float(row["p_x_better"]) == pytest.approx(expected)
    if all(len(v) == 1 for v in (*lp.values(), *uniform.values())):
        # one run per task: nothing to resample, so no interval (not a collapsed one)
        assert row["ci_low"] == row["ci_high"] == ""
    else:
        assert float(row["ci_low"]) <= expected <= float(row["ci_high"])


def test_one_run_per_task_gives_no_interval_rather_than_a_collapsed_one():
    """While the version-3 store's uniform teacher has one seed (the learned teacher one or
    more), there is no interval: the stratified bootstrap resamples runs within tasks, and
    one run of uniform per task leaves its variability out."""
    result = subprocess.run(
        [str(Path(sys.executable).parent / "tscl"), "report", "--table", "teacher-zoo",
         "--results", "results/published", "--compare-columns", "Learned,Uniform"],
        cwd=ROOT, capture_output=True, text=True,
    )  # fmt: skip
    assert result.returncode in (0, 1), result.stderr
    (line,) = [r for r in result.stdout.splitlines() if r.startswith("| Learned | Uniform |")]
    runs = min(int(n) for n in line.rstrip(" |").split(" | ")[-2:])
    if runs == 18:  # one run of either on each of the 18 tasks
        assert "none: 1 run per task" in line
    else:
        assert "[" in line


@needs_previous
def test_performance_profiles_of_the_published_rows(tmp_path):
    _tscl("report", "--table", "gridworld-best", *PREVIOUS_ARGS,
                   "--profile", "--out", str(tmp_path / "profiles"))  # fmt: skip
    assert (tmp_path / "profiles.png").stat().st_size > 10_000
    assert (tmp_path / "profiles.pdf").exists()


@needs_previous
def test_power_of_the_thesiss_closest_pair_from_its_own_spread():
    """PTR (4.44 ± 0.33) vs EMA (4.35 ± 0.42), the thesis's best two observations with policy
    transfer: the published store has one seed of neither, so sigma is the thesis's, pooled."""
    from tscl.reports.power import seeds_needed

    text = _tscl("report", "--table", "gridworld-transfer", "--power",
                 *PREVIOUS_ARGS).stdout  # fmt: skip
    row = next(line for line in text.splitlines() if line.startswith("| Policy | PTR | EMA |"))
    sigma = ((0.33**2 + 0.42**2) / 2) ** 0.5
    assert f"| +0.09 | {sigma:.2f} (thesis) | {seeds_needed(0.09, sigma)} | 3 (too few) |" in row


def test_power_of_a_table_beyond_the_thesis_comes_from_the_stores_own_totals():
    """teacher-zoo has no thesis totals to take differences from, so `--table teacher-zoo
    --power` answers as `--experiment teacher-zoo --power` does (it printed an empty table):
    the pair both name, Uniform against the PTR-observing learned teacher, reads the same."""
    if not job_dirs(PUBLISHED):
        pytest.skip("no published results in this checkout")
    by_table = _tscl("report", "--table", "teacher-zoo", "--power",
                     "--results", "results/published").stdout  # fmt: skip
    by_experiment = _tscl("report", "--experiment", "teacher-zoo", "--power",
                          "--results", "results/published").stdout  # fmt: skip
    assert "store difference" in by_table
    (table_row,) = [r for r in by_table.splitlines() if r.startswith("| Uniform | CMDP |")]
    (experiment_row,) = [r for r in by_experiment.splitlines()
                         if r.startswith("| teacher=uniform | teacher=ppo, observation=ptr |")]  # fmt: skip
    assert table_row.split(" | ")[2:] == experiment_row.split(" | ")[2:]


def test_the_pages_power_pairs_are_the_closest_totals_and_the_verdicts_pairs():
    """Against the per-seed totals computed here from the published rows: the pair of zoo
    columns (2+ seeds) with the closest mean totals comes first, then each learned teacher against
    Uniform and against the best heuristic, each a t-test's seeds at the pooled spread."""
    import itertools

    from tscl.reports.power import seeds_needed, seeds_text

    module = load_script("results_doc")
    jobs = load_jobs(ROOT / "experiments.toml", "thesis")
    totals = {c: t for c, t in module._zoo_totals(jobs, PUBLISHED.resolve()).items() if len(t) > 1}
    means = {c: sum(t) / len(t) for c, t in totals.items()}
    closest = min(itertools.combinations(totals, 2), key=lambda p: abs(means[p[0]] - means[p[1]]))
    pairs = module.power_pairs(jobs, PUBLISHED.resolve())
    assert set(pairs[0]) == set(closest) and means[pairs[0][0]] >= means[pairs[0][1]]
    assert all(any(c.startswith("Learned") for c in pair) for pair in pairs[1:])
    page = (ROOT / "docs" / "results.md").read_text()
    for x, y in pairs:
        a, b = np.array(totals[x]), np.array(totals[y])
        sigma = float(np.sqrt((a.var(ddof=1) + b.var(ddof=1)) / 2))
        needed = seeds_needed(float(a.mean() - b.mean()), sigma)
        assert f"{x} ({a.mean():.2f}) and {y} ({b.mean():.2f})" in page
        shown = seeds_text(needed)  # past 10,000: "more than 10,000"
        assert f"deviation of {sigma:.2f}: a two-sided t-test at alpha 0.05 needs {shown} " in page


@needs_previous
def test_under_the_optimality_gap_the_lowest_gap_and_the_most_solved_are_bold():
    text = _tscl("report", "--table", "gridworld-best", *PREVIOUS_ARGS,
                 "--stat", "optimality-gap").stdout  # fmt: skip
    rows = {line.split("|")[1].strip(): line.split("|")[2:-1] for line in text.splitlines()
            if line.startswith("| ")}  # fmt: skip

    def bold_is(row, pick):
        values = {i: float(c.strip(" *").split()[0].rstrip("%")) for i, c in enumerate(rows[row])
                  if c.strip()[0].isdigit() or c.strip().startswith("**")}  # fmt: skip
        bold = {i for i, c in enumerate(rows[row]) if "**" in c}
        return bold == {i for i, v in values.items() if v == pick(values.values())}

    assert bold_is("Optimality gap (lower is better)", min)
    assert bold_is("% runs x tasks solved", max)


def test_the_learned_teachers_stalled_seeds_are_those_whose_rows_stay_uniform():
    """The page's stalled seeds against a plain reading of the steps rows in SQL: a seed
    stalled if 100 or more consecutive CMDP steps have all task probabilities within 1e-4 of
    one another; and the stalled group's P against Uniform is the bootstrap's on their rows."""
    module = load_script("results_doc")
    longest_uniform_run = """
        WITH flagged AS (
          SELECT job_id, step,
                 list_max(action_probabilities) - list_min(action_probabilities) < 1e-4 AS flat
          FROM steps WHERE job_id = ?),
        grouped AS (
          SELECT flat, step - row_number() OVER (PARTITION BY flat ORDER BY step) AS run
          FROM flagged)
        SELECT coalesce(max(n), 0) FROM (
          SELECT count(*) AS n FROM grouped WHERE flat GROUP BY run)
    """
    db = connect(PUBLISHED)
    jobs = load_jobs(ROOT / "experiments.toml", "thesis")
    page = (ROOT / "docs" / "results.md").read_text()
    for column in module.LEARNED_COLUMNS:
        finished = module._column_jobs(jobs, PUBLISHED.resolve(), column)
        stalled = [j.spec.seed for j in finished
                   if db.execute(longest_uniform_run, [j.job_id]).fetchone()[0] >= 100]  # fmt: skip
        line = next(x for x in page.splitlines() if x.startswith(f"{column}: "))
        assert line.startswith(f"{column}: {len(stalled)} of {len(finished)} finished seeds")
        for seed in stalled:
            assert f"seed {seed} stayed uniform" in line
    # seeds 2 and 3 of the shared torso stalled, seed 1 did not (docs/teachers.md)
    assert "Learned: 2 of 3 finished seeds stopped learning" in page


def test_the_pages_curriculum_rows_name_each_job_by_what_it_ran():
    """The version-3 table of curriculum jobs against the thesis: one row per policy-transfer
    job, each under the name of what it ran, read here from the jobs rows (teacher, observation
    and the experiments declaring it), not from the table definitions the page uses: the PPO
    teacher of tab:teacherPPO is "CMDP", the learned teacher "Learned", its own-torso variant
    "Learned (own torso)" (all three are teacher "ppo")."""
    names = {"uniform": "Uniform", "lp": "LP", "thompson": "Thompson", "window": "Window",
             "plr": "PLR", "exp3": "EXP3", "exp3s": "Exp3.S", "learnability": "Learnability"}  # fmt: skip
    query = """
        SELECT j.teacher, j.observation, j.experiments, j.seed, sum(e.mean_return)
        FROM jobs j JOIN evals e USING (job_id)
        WHERE j.teacher <> 'none' AND j.transfer = 'policy' AND e.step = j.teacher_steps - 1
        GROUP BY ALL"""
    expected = []
    for teacher, observation, experiments, seed, total in (
        connect(PUBLISHED).execute(query).fetchall()
    ):
        declared = experiments.split(",")
        if "gridworld-learned-teacher-separate" in declared:
            name = "Learned (own torso)"
        elif "gridworld-learned-teacher" in declared:
            name = "Learned"
        elif teacher == "ppo" and observation == "ptr":
            name = "CMDP"
        else:
            name = names[teacher]
        expected.append((name, str(seed), f"{total:.2f}"))
    page = (ROOT / "docs" / "results.md").read_text()
    section = page.split("### The curriculum columns against the thesis, algorithm version 3")[1]
    rows = [line.split("|")[1:4] for line in section.split("\n\n")[2].splitlines()[2:]]
    assert sorted(tuple(cell.strip() for cell in row) for row in rows) == sorted(expected)


def test_the_pages_verdict_on_what_the_seeds_show_names_each_pair_once():
    """P(Uniform > Thompson) and P(Thompson > Uniform) are one comparison: the sentence that
    sorts the zoo's pairs into separated, not separated and unresolved lists each pair once."""
    page = (ROOT / "docs" / "results.md").read_text()
    sentence = re.search(r"What these seeds can show: (.*)\.\n", page).group(1)
    pairs = [
        frozenset(pair.split(" against "))
        for group in re.findall(r"\(([^()]*(?:\([^()]*\)[^()]*)*)\)", sentence)
        for pair in group.split("; ")
        if " against " in pair
    ]
    assert pairs and len(pairs) == len(set(pairs))


def test_the_page_says_each_sentence_of_prose_once():
    """The page's hand-written explanations once came in two copies that disagreed (one still
    cited a Stable-Baselines3 comparison the other called void): each sentence of prose, as
    opposed to table rows, headings and figures, appears once on the page."""
    page = (ROOT / "docs" / "results.md").read_text()
    prose = " ".join(
        " ".join(block.split())
        for block in page.split("\n\n")
        if block.strip() and not block.lstrip().startswith(("|", "#", "!["))
    )
    sentences = Counter(s for s in re.split(r"(?<=[.:])\s+(?=[A-Z*])", prose) if len(s) > 40)
    assert not sorted(s[:80] for s, n in sentences.items() if n > 1)


def test_what_stays_unexplained_is_said_from_the_totals_not_written_in():
    """The closing sentence of the verdict once quoted version 2's totals by hand: it is built
    from the store's best of three against the thesis, and says which baselines beat it."""
    module = load_script("results_doc")
    thesis = {"Uniform": 1.75, "LP": 2.71, "Thompson": 2.83, "Window": 2.27, "CMDP": 4.44}
    totals = {"Uniform": [3.1, 3.5], "LP": [2.0, 2.5], "Thompson": [4.8], "Window": [4.0]}
    assert module._unexplained(totals, thesis) == []  # no CMDP seed yet: nothing to compare
    totals["CMDP"] = [0.0, 2.37]
    (sentence, _) = module._unexplained(totals, thesis)
    assert "Uniform, Thompson, Window score above the thesis's" in sentence
    assert "Uniform 3.50, LP 2.50, Thompson 4.80, Window 4.00" in sentence
    assert "PPO teacher below its (2.37 against 4.44)" in sentence
    totals["LP"] = [2.8]
    assert "every baseline teacher scores above" in module._unexplained(totals, thesis)[0]


def test_the_pages_brief_says_what_its_sections_show():
    """The brief at the top is built apart from the sections it sums up: its curricula totals
    are the best-results table's (each column one run's, so no "±"), its separated zoo pairs
    the zoo's verdict sentence's."""
    page = (ROOT / "docs" / "results.md").read_text()
    brief = page.split("## In brief", 1)[1].split("\n## ", 1)[0]
    total_row = next(line for line in page.splitlines() if line.startswith("| Total mean return"))
    table = dict(zip(("Uniform", "LP", "Thompson", "Window", "CMDP"),
                     re.findall(r"\| \**(\d\.\d\d)\** \(", total_row), strict=True))  # fmt: skip
    here = re.search(r"here (.*?); in the thesis", brief).group(1)
    assert dict(re.findall(r"(\w+) (\d\.\d\d)", here)) == table
    shown = re.search(r"What these seeds can show: .*?separates the two teachers \((.*?)\);", page)
    pairs = {tuple(p.split(" against ")) for p in shown.group(1).split("; ")}
    said = set(re.findall(r"(?:separate \d+, | and )(.+?) (?:above|below) (.+?) \(P\(", brief))
    assert said == pairs and pairs
    module = load_script("results_doc")
    assert [module._ordinal(n) for n in (1, 2, 3, 4, 11, 13, 21, 112)] == [
        "1st", "2nd", "3rd", "4th", "11th", "13th", "21st", "112th"
    ]  # fmt: skip
