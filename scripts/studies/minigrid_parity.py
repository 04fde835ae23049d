"""The arrays backend against the reference (minigrid) backend under random actions, for as many
steps as you ask: observations, rewards, terminated, truncated and changed cells identical at
every step, with automatic resets. tests/test_minigrid_arrays.py runs a short version of this.

    .venv/bin/python scripts/studies/minigrid_parity.py [--steps 1000000] [--envs 16] [--tasks ...]

Prints, per task family, the steps compared, the episodes ended and the rewarded ones.
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from tscl.envs.minigrid.arrays import ArrayMiniGridVecEnv
from tscl.envs.minigrid.encoding import MINIGRID_TASKS
from tscl.envs.minigrid.reference import MiniGridVecEnv
from tscl.foundation.seeding import int_seeds

# more grid-changing actions than uniform, so pickups, drops and toggles happen often
ACTION_PROBABILITIES = [0.15, 0.15, 0.3, 0.14, 0.12, 0.14]


def compare(task: str, steps: int, envs: int, seed: int) -> tuple[int, int]:
    """(episodes ended, episodes rewarded) over `steps` environment steps of `task`."""
    ids = [MINIGRID_TASKS[task]] * envs
    seeds = int_seeds(seed, "parity", task, count=envs)
    reference, arrays = MiniGridVecEnv(ids, seeds), ArrayMiniGridVecEnv(ids, seeds)
    if not np.array_equal(arrays.reset(), reference.reset()):
        raise AssertionError(f"{task}: first observations differ")
    rng = np.random.default_rng(seeds[0])
    ended = rewarded = 0
    for t in range(steps // envs):
        actions = rng.choice(6, size=envs, p=ACTION_PROBABILITIES)
        ours, theirs = arrays.step(actions), reference.step(actions)
        done = theirs[2] | theirs[3]
        same = all(np.array_equal(a, b) for a, b in zip(ours, theirs, strict=True))
        same = same and np.array_equal(arrays.changed_cells[~done], reference.changed_cells[~done])
        if not same:
            raise AssertionError(f"{task}: step {t} differs")
        ended += int(done.sum())
        rewarded += int((theirs[1] > 0).sum())
    return ended, rewarded


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=1_000_000, help="per task family")
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tasks", nargs="+", default=list(MINIGRID_TASKS))
    args = parser.parse_args()
    families = defaultdict(list)
    for task in args.tasks:
        families[task.split("-")[0]].append(task)
    for family, tasks in families.items():
        start = time.perf_counter()
        per_task = args.steps // len(tasks)
        ended = rewarded = 0
        for task in tasks:
            e, r = compare(task, per_task, args.envs, args.seed)
            ended, rewarded = ended + e, rewarded + r
        print(
            f"{family:12} {per_task * len(tasks):>10,} steps identical over {len(tasks)} tasks: "
            f"{ended:,} episodes ended, {rewarded:,} rewarded ({time.perf_counter() - start:.0f} s)",
            flush=True,
        )


if __name__ == "__main__":
    main()
