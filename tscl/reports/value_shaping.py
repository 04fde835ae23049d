"""fig:valuaFunctionViz: the reward that value-function shaping adds, per grid cell.

For the final checkpoint of a `reward` and a `both` transfer job (PPO teacher, PTR), the frozen
value function v_prev that shapes the reward (thesis "Transfer Method": r_i + v_prev(s_i)) is
evaluated with the agent on every free cell of Empty-8x8 and Empty-16x16 (facing east, the
episode layout of evaluation seed 0), and drawn as a heat map, walls masked.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import torch

from tscl.envs import get_suite
from tscl.experiments.spec import PlannedJob
from tscl.job.runner import finished_models
from tscl.planning.selection import matches
from tscl.reports.drawn import Drawn
from tscl.reports.tables import PPO
from tscl.rl.networks import ActorCritic

TASKS = ("Empty-8x8", "Empty-16x16")


def value_map(model: ActorCritic, task: str) -> np.ndarray:
    """(width, height) values with the agent on each free cell; NaN on walls and the goal."""
    suite = get_suite("minigrid", "minigrid")
    cells, observations, shape = suite.agent_on_every_cell(task, seed=0)  # the reference's layout
    with torch.no_grad():
        values = model.value(torch.from_numpy(observations)).numpy()
    out = np.full(shape, np.nan)
    for (x, y), value in zip(cells, values, strict=True):
        out[x, y] = value
    return out


def value_shaping(
    jobs: Sequence[PlannedJob], results: Path | str, scale: str
) -> tuple[plt.Figure, Drawn]:
    fig, axes = plt.subplots(len(TASKS), 2, figsize=(9, 4.2 * len(TASKS)), squeeze=False)
    drawn: dict[str, list[str]] = {task: [] for task in TASKS}
    missing: list[str] = []
    for column, transfer in enumerate(("reward", "both")):
        candidates = [
            j for j in jobs if matches(j, {**PPO, "observation": "ptr", "transfer": transfer})
        ]
        found = (
            (job, models)
            for job in sorted(candidates, key=lambda j: j.spec.seed)
            if (models := finished_models(results, job.spec)) is not None
        )
        job, models = next(found, (None, None))
        if job is None or models is None:
            missing.append(f"{transfer} transfer (PPO, PTR)")
            continue
        student, previous = models
        model = previous or student
        for row, task in enumerate(TASKS):
            ax = axes[row][column]
            image = ax.imshow(value_map(model, task).T, cmap="viridis")
            fig.colorbar(image, ax=ax, fraction=0.046)
            ax.set_title(f"{task}: {transfer} transfer (seed {job.spec.seed})")
            ax.set_xticks([]), ax.set_yticks([])
            drawn[task].append(transfer)
    fig.suptitle(f"Added reward v_prev(s) per cell (fig:valuaFunctionViz, scale {scale})")
    fig.tight_layout()
    return fig, Drawn(drawn, missing)
