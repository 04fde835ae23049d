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

from tscl.curriculum import load_final_models
from tscl.envs import get_suite
from tscl.plan import matches
from tscl.reports.figures import Drawn
from tscl.reports.tables import PPO
from tscl.rl.networks import ActorCritic
from tscl.spec import PlannedJob
from tscl.store import JobStore

TASKS = ("Empty-8x8", "Empty-16x16")
_AGENT = (10, 0, 0)  # minigrid's agent (object 10, red), facing east


def value_map(model: ActorCritic, task: str) -> np.ndarray:
    """(width, height) values with the agent on each free cell; NaN on walls and the goal."""
    env = get_suite("minigrid", "minigrid").make_vec([task], [0])  # the reference's layout
    env.reset()
    background = env._background[0]
    grid = env.envs[0].grid
    cells = [
        (x, y) for x in range(grid.width) for y in range(grid.height) if grid.get(x, y) is None
    ]
    batch = np.repeat(background[None], len(cells), axis=0)
    for k, (x, y) in enumerate(cells):
        batch[k, x, y] = _AGENT
    with torch.no_grad():
        values = model.value(torch.from_numpy(batch)).numpy()
    out = np.full((grid.width, grid.height), np.nan)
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
        done = [
            j
            for j in candidates
            if (JobStore(results, j.job_id).job_row() or {}).get("status") == "done"
            and (
                JobStore(results, j.job_id).final_path.exists()
                or JobStore(results, j.job_id).checkpoint_path.exists()
            )
        ]
        if not done:
            missing.append(f"{transfer} transfer (PPO, PTR)")
            continue
        job = min(done, key=lambda j: j.spec.seed)
        student, previous = load_final_models(job.spec, JobStore(results, job.job_id).load_final())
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
