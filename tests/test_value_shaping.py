"""fig:valuaFunctionViz from real (tiny) reward- and both-transfer jobs: the heat map is the
frozen shaping value function evaluated with the agent on each free cell."""

import numpy as np
import pytest
import torch

from tscl.experiments.parser import Document, expand
from tscl.job import loop as curriculum
from tscl.job.runner import DONE, run_job
from tscl.job.store import JobStore
from tscl.reports.value_shaping import TASKS, value_map, value_shaping

GRID = """
[scale.t]
teacher_steps = 2
student_steps = 64
eval_episodes = 1
final_eval_seeds = 0
student = {number_of_actors = 2, unroll_length = 32, hidden_sizes = [32]}
teacher_ppo = {unroll_length = 2}
[experiment.vs]
teacher = "ppo"
observation = "ptr"
transfer = ["reward", "both"]
seed = [1]
"""


def test_value_shaping_draws_the_shaping_value_of_both_transfers(tmp_path):
    jobs = expand(Document.parse(GRID), "t")
    for job in jobs:
        assert run_job(job.spec, tmp_path, job.experiments) == DONE
    fig, drawn = value_shaping(jobs, tmp_path, "t")
    assert drawn.missing == [] and drawn.series == {task: ["reward", "both"] for task in TASKS}
    assert len(fig.axes) == 8  # 4 heat maps and their colour bars

    job = jobs[0]
    store = JobStore(tmp_path, job.job_id)
    # a finished job keeps its final models and drops what only a resume needs
    assert store.final_path.exists() and not store.checkpoint_path.exists()
    _, previous = curriculum.load_final_models(job.spec, store.load_final())
    values = value_map(previous, "Empty-8x8")
    assert values.shape == (8, 8)
    assert np.isnan(values[0]).all() and np.isnan(values[6, 6])  # walls and the goal
    assert np.isfinite(values[1:7, 1:7]).sum() == 35
    # the map is v_prev at the agent's cell: recompute one cell by hand
    env = (
        __import__("tscl.envs", fromlist=["get_suite"])
        .get_suite("minigrid", "minigrid")  # the reference backend keeps the layout apart
        .make_vec(["Empty-8x8"], [0])
    )
    env.reset()
    obs = env._background.copy()
    obs[0, 3, 2] = (10, 0, 0)
    with torch.no_grad():
        # (a batch of one may round differently from the batch of 35 in the last bits)
        assert values[3, 2] == pytest.approx(previous.value(torch.from_numpy(obs)).item(), rel=1e-5)
