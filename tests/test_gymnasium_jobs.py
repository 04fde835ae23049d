"""Own environments through the whole pipeline (docs/suites.md): a gymnasium-suite grid and a
plugin suite run by the real `tscl run`, killed with SIGKILL mid-job and resumed bit for bit,
read back by `tscl report --experiment` and SQL; every teacher kind (a heuristic, the PPO
teacher, a plugin) and each transfer method on a suite that is not the thesis's."""

import json
import os
from pathlib import Path

import pytest
from helpers import (
    FAULT_VARIABLE,
    KEEP_CHECKPOINT_VARIABLE,
    all_rows,
    assert_same_state,
    final_states,
    ray_args,
    tscl,
    tscl_background,
)

from tscl.job.store import JobStore, job_dirs

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600), pytest.mark.xdist_group("gymnasium")]

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = {
    "PYTHONPATH": os.pathsep.join([str(ROOT / "examples"), os.environ.get("PYTHONPATH", "")])
}
GRID = """
[scale.tiny]
teacher_steps = 4
student_steps = 128
eval_episodes = 2
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 64
hidden_sizes = [32]
[scale.tiny.teacher_ppo]
unroll_length = 2

[experiment.carts]
suite = "gymnasium"
teacher = ["ppo", "weakest_task_teacher:WeakestTask"]
transfer = ["policy", "both"]
tasks = ["CartPole-v1", { id = "CartPole-v1", kwargs = { max_episode_steps = 40 }, name = "CartPole-40" }]
seed = 1

[experiment.grids]
suite = "gymnasium"
teacher = "lp"
transfer = "reward"
reward = "target"
tasks = ["MiniGrid-Empty-5x5-v0", { id = "MiniGrid-Empty-5x5-v0", kwargs = { size = 6 } }]
seed = 1

[experiment.corridor]
suite = "corridor_suite:CorridorSuite"
teacher = "uniform"
seed = 1
"""


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    folder = tmp_path_factory.mktemp("straight")
    grid = folder / "experiments.toml"
    grid.write_text(GRID)
    done = tscl("run", str(grid), "--scale", "tiny", "-r", str(folder / "results"), "--jobs", "2",
                env={KEEP_CHECKPOINT_VARIABLE: "1", **EXAMPLES})  # fmt: skip
    assert done.returncode == 0, done.stderr
    return grid, folder / "results"


def test_a_killed_gymnasium_job_resumes_bit_for_bit(tmp_path, straight):
    grid, reference = straight
    (ppo,) = [
        d.name for d in job_dirs(reference)
        if json.loads((d / "spec.json").read_text())["teacher"] == "ppo"
        and json.loads((d / "spec.json").read_text())["transfer"] == "both"
    ]  # fmt: skip
    results = tmp_path / "results"
    args = ("run", str(grid), "--scale", "tiny", "-r", str(results), "--jobs", "2")
    fault = f"at=checkpoint step=2 kill=run job={ppo}"
    killed = tscl_background(*args, log=tmp_path / "killed.log",
                             env={KEEP_CHECKPOINT_VARIABLE: "1", FAULT_VARIABLE: fault, **EXAMPLES})  # fmt: skip
    assert killed.wait(300) == -9, (tmp_path / "killed.log").read_text()
    assert JobStore(results, ppo).job_row()["status"] == "running"
    final = tscl(*args, env={KEEP_CHECKPOINT_VARIABLE: "1", **EXAMPLES})
    assert final.returncode == 0 and "resumed" in final.stderr, final.stderr
    assert all_rows(results) == all_rows(reference)
    assert_same_state(final_states(results), final_states(reference))


def test_reports_and_sql_read_own_tasks(straight):
    grid, results = straight
    report = tscl("report", "--experiment", "carts", "--experiments", str(grid), "--scale",
                  "tiny", "-r", str(results), env=EXAMPLES)  # fmt: skip
    assert report.returncode == 0, report.stderr
    assert (
        "| CartPole-40 |" in report.stdout and "weakest_task_teacher:WeakestTask" in report.stdout
    )
    counts = tscl("query", "SELECT suite, count(*) AS n FROM jobs GROUP BY suite ORDER BY suite",
                  "-r", str(results), "-f", "json")  # fmt: skip
    assert json.loads(counts.stdout) == [
        {"suite": "corridor_suite:CorridorSuite", "n": 1},
        {"suite": "gymnasium", "n": 5},
    ]
    evaluated = tscl("query", "SELECT DISTINCT task FROM evals ORDER BY task", "-r", str(results),
                     "-f", "csv").stdout.split()  # fmt: skip
    assert evaluated == ["task", "CartPole-40", "CartPole-v1", "MiniGrid-Empty-5x5-v0",
                         "MiniGrid-Empty-5x5-v0(size=6)", "corridor-16", "corridor-4",
                         "corridor-8"]  # fmt: skip


def test_own_suites_on_ray_give_the_local_executors_rows(tmp_path, straight):
    """The gymnasium suite and a plugin suite (with a plugin teacher) under Ray: its workers
    import the plugins through the driver's PYTHONPATH and compute the local executor's rows.
    (Here rather than in test_ray.py, to share this module's straight run.)"""
    pytest.importorskip("ray")
    grid, reference = straight
    on_ray = tscl(*ray_args(grid, tmp_path / "ray"), env=EXAMPLES)
    assert on_ray.returncode == 0, on_ray.stderr
    assert "6 done, 0 failed" in on_ray.stderr
    assert all_rows(tmp_path / "ray") == all_rows(reference)
