"""A football curriculum job end to end through `tscl run` (envpool backend, real engine, real
PPO; a tiny budget and a 20-frame episode cap so it takes seconds)."""

from __future__ import annotations

import pytest
from helpers import all_rows, tscl

pytest.importorskip("envpool", reason="the envpool backend needs: pip install 'tscl[football]'")
pytestmark = pytest.mark.slow

GRID = """
[scale.tiny]
teacher_steps = 2
student_steps = 64
eval_episodes = 1
final_eval_seeds = 1
episode_limit = 20
[scale.tiny.student]
number_of_actors = 2
unroll_length = 32

[experiment.football]
suite = "football"
teacher = ["uniform", "ppo"]
observation = "ptr"
[experiment.football.teacher_ppo]
unroll_length = 2
"""


def test_a_football_grid_runs_and_stores_an_evaluation_of_every_scenario(tmp_path):
    from tscl.envs.football.suite import FOOTBALL_SCENARIOS
    from tscl.job.store import connect

    path = tmp_path / "experiments.toml"
    # uniform alone: the PPO teacher on football is the next test's (a second job here took
    # the slow part's other core for two minutes)
    path.write_text(GRID.replace('teacher = ["uniform", "ppo"]', 'teacher = "uniform"'))
    results = tmp_path / "results"
    done = tscl("run", str(path), "--scale", "tiny", "--results", str(results))
    assert done.returncode == 0, done.stderr
    db = connect(results)
    jobs = db.execute(
        "SELECT teacher, status, network, suite FROM jobs ORDER BY teacher"
    ).fetchall()
    assert jobs == [("uniform", "done", "gfootball-cnn", "football")]
    evals = db.execute("SELECT task, mean_return FROM evals").fetchall()
    assert len(evals) == 2 * 11  # CMDP steps x scenarios
    assert {task for task, _ in evals} == set(FOOTBALL_SCENARIOS)
    assert all(-20 <= value <= 1 for _, value in evals)
    chosen = {task for (task,) in db.execute("SELECT task FROM steps").fetchall()}
    assert chosen <= set(FOOTBALL_SCENARIOS)
    rows = all_rows(results)
    again = tscl("run", str(path), "--scale", "tiny", "--results", str(results))
    assert again.returncode == 0 and all_rows(results) == rows  # resumable: nothing to redo


def test_a_football_curriculum_over_two_scenarios(tmp_path):
    from tscl.job.store import connect

    path = tmp_path / "experiments.toml"
    subset = ["Empty Goal Close", "Run to Score"]
    path.write_text(
        GRID.replace(
            'teacher = ["uniform", "ppo"]', f'teacher = "ppo"\ntasks = {subset!r}'.replace("'", '"')
        )
    )
    results = tmp_path / "results"
    done = tscl("run", str(path), "--scale", "tiny", "--results", str(results))
    assert done.returncode == 0, done.stderr
    db = connect(results)
    assert {t for (t,) in db.execute("SELECT DISTINCT task FROM evals").fetchall()} == set(subset)
    sizes = db.execute(
        "SELECT DISTINCT len(action_probabilities), len(teacher_observation) FROM steps"
    ).fetchall()
    assert sizes == [(2, 3)]  # two scenarios; PTR: their one-hot and the chosen one's return


PARENT = """
import sys, time
from tscl.envs.football.engine_server import EngineClient
client = EngineClient(["academy_empty_goal_close"], [1], 1)
print(client._process.pid, flush=True)
time.sleep(600)
"""


def _alive(pid: int) -> bool:
    from pathlib import Path

    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except FileNotFoundError:
        return False


def test_the_engine_server_ends_when_its_parent_is_killed():
    """The server holds the engine's memory; a parent killed outright (SIGKILL, no cleanup)
    must not leave it running: it sees its socket's end and exits."""
    import signal
    import subprocess
    import sys
    import time

    parent = subprocess.Popen([sys.executable, "-c", PARENT], stdout=subprocess.PIPE, text=True)
    try:
        server = int(parent.stdout.readline())
        assert _alive(server)
    finally:
        parent.send_signal(signal.SIGKILL)
        parent.wait(30)
    deadline = time.monotonic() + 30
    while _alive(server) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _alive(server), f"engine server {server} outlived its parent"
