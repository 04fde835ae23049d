"""The `tscl` command end to end, on real (tiny) MiniGrid jobs."""

import json

from helpers import all_rows, tscl, write_grid


def plan_json(grid, results, *only: str) -> dict:
    """`tscl plan GRID --scale tiny -f json`, parsed."""
    return json.loads(
        tscl("plan", str(grid), "--scale", "tiny", "-r", str(results), *only, "-f", "json").stdout
    )


BAD = '[experiment.a]\nteacher = "ppo2"\n'


def test_bad_input_exits_2_with_the_location_and_writes_nothing(tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text(BAD)
    results = tmp_path / "results"
    for command in ("run", "plan"):
        done = tscl(command, str(bad), "--results", str(results))
        assert done.returncode == 2
        assert f"{bad}:2: experiment.a.teacher: unknown value 'ppo2'" in done.stderr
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
    assert lines[0] == "task,n" and len(lines) == 19  # 18 tasks
    assert all(line.endswith(",4") for line in lines[1:])  # 2 jobs x 2 evaluated steps
    rows = json.loads(
        tscl("query", "SELECT job_id, status FROM jobs", "-r", str(results), "-f", "json").stdout
    )
    assert [r["status"] for r in rows] == ["done", "done"]
    bad = tscl("query", "SELECT nope FROM evals", "-r", str(results))
    assert bad.returncode == 2 and "query failed" in bad.stderr

    only = plan_json(grid, results, "--only", "task=DoorKey-5x5")
    assert [j["task"] for j in only["jobs"]] == ["DoorKey-5x5"]
    assert len(all_rows(results)["steps"]) == 4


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
