"""experiments.toml declares the thesis's grid-world experiments, and every kind of grid-world
job in it runs at smoke scale (real MiniGrid, real PPO, tiny budgets). Football jobs:
tests/test_football_job.py."""

from pathlib import Path

import pytest

from tscl.experiments.parser import load_jobs
from tscl.job.runner import DONE, run_job
from tscl.job.store import connect

EXPERIMENTS = Path(__file__).parent.parent / "experiments.toml"


def kind(job):
    s = job.spec
    return (
        s.teacher,
        s.observation if s.teacher == "ppo" else "-",
        s.transfer,
        s.reward,
        s.student.network,
        s.teacher_ppo.network if s.teacher == "ppo" else "-",
    )


def test_every_grid_world_experiment_of_the_thesis_is_declared():
    jobs = load_jobs(EXPERIMENTS, "thesis")
    names = {e for j in jobs for e in j.experiments}
    assert names >= {
        "gridworld-none", "gridworld-best", "gridworld-baselines", "gridworld-transfer",
        "gridworld-teacher-reward", "gridworld-alpha", "generality-curricula",
        "teacher-mlp-vs-lstm", "cnn-vs-mlp",
    }  # fmt: skip
    transfer = [j for j in jobs if "gridworld-transfer" in j.experiments]
    assert len(transfer) == 7 * 3 * 3
    assert {j.spec.teacher_steps for j in jobs} == {1000} and {
        j.spec.eval_episodes for j in jobs
    } == {100}


@pytest.mark.slow
def test_one_job_of_every_kind_runs_at_smoke_scale(tmp_path):
    chosen = {}
    for job in load_jobs(EXPERIMENTS, "smoke"):
        if job.spec.suite == "minigrid":
            chosen.setdefault(kind(job), job)
    assert len(chosen) >= 40
    for job in chosen.values():
        assert run_job(job.spec, tmp_path, job.experiments) == DONE, job
    db = connect(tmp_path)
    assert db.execute("SELECT count(*) FROM jobs WHERE status = 'done'").fetchone() == (
        len(chosen),
    )
    rows = db.execute(
        "SELECT j.teacher, j.observation, len(s.teacher_observation), list_sum(s.action_probabilities) "
        "FROM steps s JOIN jobs j USING (job_id) WHERE j.teacher = 'ppo'"
    ).fetchall()
    sizes = {"rh": 36, "ptr": 19, "lp": 18, "alp": 18, "ema": 18, "fs-ema": 18, "pca": 16}
    for _, observation, size, total in rows:
        assert size == sizes[observation] and total == pytest.approx(1.0)
