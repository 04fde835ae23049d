"""The `tscl` command end to end, on real (tiny) MiniGrid jobs."""

import json
import shlex
import subprocess
import sys

import pytest
from helpers import all_rows, tscl, write_grid

TSCL_COMMAND = [sys.executable, "-m", "tscl"]


def plan_json(grid, results, *only: str) -> dict:
    """`tscl plan GRID --scale tiny -f json`, parsed."""
    return json.loads(
        tscl("plan", str(grid), "--scale", "tiny", "-r", str(results), *only, "-f", "json").stdout
    )


BAD = '[experiment.a]\nteacher = "ppo2"\n'


@pytest.mark.slow
def test_bad_input_exits_2_with_the_location_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD)
    results = tmp_path / "results"
    for command in ("run", "plan"):
        done = tscl(command, str(bad), "--results", str(results))
        assert done.returncode == 2
        assert f"{bad}:2: experiment.a.teacher: unknown teacher 'ppo2'" in done.stderr
        assert done.stdout == ""
    assert not results.exists()
    grid = write_grid(tmp_path)
    for args in (
        ["--scale", "huge"],
        ["--only", "task=Nope"],
        ["--only", "colour=red"],
        ["--only", "task"],
    ):
        done = tscl("run", str(grid), "--results", str(results), *args)
        assert done.returncode == 2, (args, done.stderr)
        assert "error:" in done.stderr
    assert not results.exists()
    missing = tscl("plan", str(tmp_path / "missing.toml"))
    assert missing.returncode == 2 and "cannot read" in missing.stderr


@pytest.mark.slow
def test_run_plan_query_and_rerun(tmp_path):
    grid = write_grid(tmp_path, steps=2)
    results = tmp_path / "results"
    plan = plan_json(grid, results)
    assert plan["counts"]["pending"] == 2 and plan["total"] == 2

    done = tscl("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "2")
    assert done.returncode == 0, done.stderr
    assert "2 done, 0 failed" in done.stderr and done.stdout == ""

    plan = plan_json(grid, results)
    assert plan["counts"]["done"] == 2
    assert {j["task"] for j in plan["jobs"]} == {"Empty-5x5", "DoorKey-5x5"}
    # the run left its jobs' measured and estimated core-seconds for the next estimate
    from tscl.planning.calibration import machine_kind

    measured = json.loads((results / "calibration.json").read_text())[machine_kind()]
    assert sorted(measured) == sorted(j["job_id"] for j in plan["jobs"])
    for key, used, estimated in measured.values():
        assert key == "minigrid/mlp" and used > 0 and estimated > 0
    # jobs of a minute or more, ten minutes in all: `plan` scales its estimate by their ratio
    # (as if each had been a 10-minute job: the tiny jobs' own entries are too small to count)
    faster = {job_id: [key, 0.5 * 600.0, 600.0] for job_id, (key, _, _) in measured.items()}
    (results / "calibration.json").write_text(json.dumps({machine_kind(): faster}))
    (tmp_path / "more").mkdir()
    more = write_grid(tmp_path / "more", steps=2, seeds="[1, 2]")  # seed 2: to run
    calibrated = plan_json(more, results)
    (results / "calibration.json").unlink()
    plain = plan_json(more, results)
    assert "minigrid/mlp x0.50 (2 jobs)" in calibrated["core_hours"]["calibrated"]
    assert plain["core_hours"]["calibrated"] == ""
    for scaled, measured_as in zip(calibrated["jobs"], plain["jobs"], strict=True):
        if scaled["status"] == "pending":
            assert scaled["core_hours"] == pytest.approx(0.5 * measured_as["core_hours"])
    table = tscl("plan", str(grid), "--scale", "tiny", "-r", str(results))
    assert "2 jobs: 2 done" in table.stderr
    # in a pipe the table is tab-separated, with whole 16-character ids
    header, *lines = table.stdout.splitlines()
    assert header.split("\t") == ["job", "experiment", "task", "status"]
    assert sorted(line.split("\t")[0] for line in lines) == sorted(
        j["job_id"] for j in plan["jobs"]
    )

    again = tscl("run", str(grid), "--scale", "tiny", "-r", str(results))
    assert again.returncode == 0 and "nothing to run" in again.stderr

    csv = tscl(
        "query",
        "SELECT task, count(*) AS n FROM evals GROUP BY task ORDER BY task",
        "-r",
        str(results),
        "-f",
        "csv",
    )
    lines = csv.stdout.strip().splitlines()
    assert lines == ["task,n", "DoorKey-5x5,4", "Empty-5x5,4"]  # the 2 evaluated tasks
    # (each: 2 jobs x 2 evaluated steps)
    rows = json.loads(
        tscl("query", "SELECT job_id, status FROM jobs", "-r", str(results), "-f", "json").stdout
    )
    assert [r["status"] for r in rows] == ["done", "done"]
    bad = tscl("query", "SELECT nope FROM evals", "-r", str(results))
    assert bad.returncode == 2 and "query failed" in bad.stderr
    # a reader that stops early (`| head -1`) ends the query normally: exit 0, no message
    for form in ("table", "csv", "json"):
        command = (
            f"set -o pipefail; {shlex.join(TSCL_COMMAND)} query 'SELECT * FROM range(300000)' "
            f"-r {shlex.quote(str(results))} -f {form} | head -1"
        )
        closed = subprocess.run(["bash", "-c", command], capture_output=True, text=True)
        assert (closed.returncode, closed.stderr) == (0, ""), form

    only = plan_json(grid, results, "--only", "task=DoorKey-5x5")
    assert [j["task"] for j in only["jobs"]] == ["DoorKey-5x5"]
    assert len(all_rows(results)["steps"]) == 4


@pytest.mark.slow
def test_a_failing_job_does_not_stop_the_others_and_exits_1(tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text(
        write_grid(tmp_path).read_text()
        + "student.learning_rate = [3e-4, 1e9]  # 1e9 makes the loss overflow: the job fails\n"
    )
    results = tmp_path / "results"
    done = tscl("run", str(grid), "--scale", "tiny", "-r", str(results), "--only", "task=Empty-5x5")
    assert done.returncode == 1
    assert "1 done, 1 failed" in done.stderr
    plan = plan_json(grid, results, "--only", "task=Empty-5x5")
    failed = [j for j in plan["jobs"] if j["status"] == "failed"]
    assert len(failed) == 1 and "NonFiniteLossError" in failed[0]["error"]
    assert plan["counts"]["done"] == 1


def test_help_keeps_brackets_shows_real_defaults_and_teaches_with_examples():
    run_help = tscl("run", "--help").stdout
    assert "[scale.NAME]" in run_help and "'tscl[ray]'" in run_help  # not eaten as markup
    assert "[default: (the CPUs this process may use)" in " ".join(run_help.split())
    assert "--scale NAME" in run_help and "--only KEY=VALUE" in run_help
    for command in ("run", "plan", "query", "report", "tasks", "prune"):
        text = tscl(command, "--help").stdout
        assert "Examples:" in text, command
        assert "<bool>" not in text and "<list[str]>" not in text, command


@pytest.mark.slow
def test_a_damaged_done_job_is_named_and_the_printed_rerun_repairs_it(tmp_path):
    from pathlib import Path

    experiments = str(Path(__file__).resolve().parents[1] / "experiments.toml")
    results = tmp_path / "results"
    selection = ("--scale", "smoke", "--only", "experiment=gridworld-none", "--only", "seed=1")
    assert tscl("run", experiments, *selection, "-r", str(results)).returncode == 0
    victim = sorted((results / "jobs").iterdir())[0]
    (victim / "evals.parquet").unlink()  # store damage: the job row still says done
    (victim / "final.parquet").unlink()
    report = tscl(
        "report", "-t", "gridworld-best", "--experiments", experiments, "-r", str(results)
    )
    assert "marked done but their rows are missing" in report.stderr, report.stderr
    [command] = [line.strip() for line in report.stderr.splitlines() if "--rerun" in line]
    assert command == f"tscl run {experiments} --scale smoke --rerun job={victim.name}"
    # the other missing jobs (seeds 2 and 3, and the curricula: every transfer method of the
    # baselines, whose best the table takes, and the PPO teacher) get the shortest selection
    [fill] = [line for line in report.stderr.splitlines() if "--only" in line]
    assert sorted(f.strip() for f in fill.split("--only ")[1:]) == [
        "experiment=first-result",
        "experiment=gridworld-baselines",
        "experiment=gridworld-none",
    ], fill
    repaired = tscl(*command.split()[1:], *selection, "-r", str(results))
    assert repaired.returncode == 0, repaired.stderr
    assert (victim / "evals.parquet").exists()
    again = tscl("report", "-t", "gridworld-best", "--experiments", experiments, "-r", str(results))
    assert "marked done" not in again.stderr


def test_the_fill_hint_is_the_shortest_selection():
    from tscl.experiments.parser import Document, expand
    from tscl.planning.selection import shortest_selection

    jobs = expand(Document.parse("""
    [experiment.a]
    teacher = "none"
    task = ["Empty-5x5", "Empty-6x6"]
    seed = [1, 2, 3]
    [experiment.b]
    teacher = "uniform"
    seed = [1, 2, 3]
    """), "thesis")  # fmt: skip
    done = {j.job_id: "done" for j in jobs if j.spec.seed != 2}
    wanted = [j for j in jobs if j.spec.seed == 2]  # one of a's tasks, one of b's
    assert shortest_selection(wanted, jobs, done) == ["experiment=a", "experiment=b"]
    # all of experiment a is wanted but seed 2 of b is not: --only experiment=a is enough
    wanted = [j for j in jobs if "a" in j.experiments and j.spec.seed == 2]
    assert shortest_selection(wanted, jobs, {}) == ["experiment=a", "seed=2"]
    # a single job: its id is shorter than any selection
    assert shortest_selection(wanted[:1], jobs, {}) == [f"job={wanted[0].job_id}"]


@pytest.mark.slow
def test_finished_jobs_keep_only_what_they_need_and_prune_cleans_older_stores(tmp_path):
    import torch

    from tscl.experiments.parser import load_jobs
    from tscl.job import loop as curriculum
    from tscl.job.store import JobStore

    grid = write_grid(tmp_path, steps=2)
    results = tmp_path / "results"
    assert tscl("run", str(grid), "--scale", "tiny", "-r", str(results)).returncode == 0
    job = load_jobs(grid, "tiny")[0]
    store = JobStore(results, job.job_id)
    assert store.final_path.exists() and not store.checkpoint_path.exists()
    final = store.load_final()
    # a store written before: a finished job with its full checkpoint and no final models
    state = curriculum.initial_state(job.spec)
    state.student.model.load_state_dict(final["student"])
    store.save_checkpoint(curriculum.state_dict(state))
    store.final_path.unlink()
    pruned = tscl("prune", "-r", str(results))
    assert pruned.returncode == 0 and "pruned 1 finished jobs" in pruned.stderr, pruned.stderr
    assert not store.checkpoint_path.exists()
    student, previous = curriculum.load_final_models(job.spec, store.load_final())
    for name, tensor in final["student"].items():
        assert torch.equal(student.state_dict()[name], tensor)
    assert previous is None  # policy transfer: no shaping value function


@pytest.mark.slow
def test_report_reads_the_stores_only_scale_and_an_empty_figure_says_so(tmp_path):
    grid = write_grid(tmp_path, steps=2)
    results = tmp_path / "results"
    assert tscl("run", str(grid), "--scale", "tiny", "-r", str(results)).returncode == 0
    figure = tscl("report", "--figure", "teacher-sampling", "--out", str(tmp_path / "f"),
                  "--experiments", str(grid), "-r", str(results), "--strict")  # fmt: skip
    # the store holds scale "tiny" only: no --scale needed; no PPO-teacher job: nothing to draw
    assert figure.returncode == 1, figure.stderr
    assert "figure teacher-sampling: no data (no done job at scale tiny)" in figure.stderr
    assert (tmp_path / "f.png").exists()
    # without --scale the file's own values hold: the built-in (thesis) budget, so it is
    # refused (four such jobs: above 2 core-hours whatever the cost model's per-step costs)
    (tmp_path / "big").mkdir()
    big = write_grid(tmp_path / "big", steps=2, seeds="[1, 2, 3, 4]", every_task=True)
    refused = tscl("run", str(big), "-r", str(results))
    assert refused.returncode == 2 and "core-hours" in refused.stderr, refused.stderr
    # a second scale in the store: the report asks which
    other = tmp_path / "other.toml"
    other.write_text(grid.read_text().replace("[scale.tiny]", "[scale.tiny2]").replace(
        "[scale.tiny.student]", "[scale.tiny2.student]"))  # fmt: skip
    assert tscl("run", str(other), "--scale", "tiny2", "-r", str(results)).returncode == 0
    both = tscl("report", "-t", "gridworld-best", "--experiments", str(grid), "-r", str(results))
    assert both.returncode == 2 and "several scales (tiny, tiny2)" in both.stderr, both.stderr
    missing = tscl("report", "-t", "gridworld-best", "-r", str(tmp_path / "nowhere"))
    assert missing.returncode == 2 and "no such folder" in missing.stderr


@pytest.mark.slow
def test_progress_names_a_job_by_what_varies_in_the_run(tmp_path):
    grid = write_grid(tmp_path, steps=1)
    run = tscl("run", str(grid), "--scale", "tiny", "-r", str(tmp_path / "r"))
    finished = [line for line in run.stderr.splitlines() if line.startswith("done ")]
    assert len(finished) == 2
    for line in finished:  # only the task varies in this grid
        assert " task=" in line and "teacher=" not in line and "small" not in line, line


def test_learning_curve_reports_its_progress():
    from tscl.experiments.parser import Document, expand
    from tscl.job.loop import learning_curve

    tiny = expand(Document.parse(
        '[experiment.a]\nstudent = { number_of_actors = 2, unroll_length = 32, hidden_sizes = [[16]] }'
    ), "thesis")[0].spec  # fmt: skip
    calls = []
    points = list(learning_curve("Empty-5x5", steps=192, eval_interval=64, eval_episodes=1,
                                 student=tiny, tasks=["Empty-5x5"],
                                 progress=lambda done, total: calls.append((done, total))))  # fmt: skip
    assert len(points) == 3 and calls == [(0, 3), (1, 3), (2, 3), (3, 3)]
