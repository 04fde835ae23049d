"""Stepping real Gymnasium environments through tscl's vectorised path (the gymnasium suite's
VecEnv, tscl/envs/gymnasium/suite.py) against Gymnasium's own `SyncVectorEnv`, in one run.

Both step the same environments (`gymnasium.make(id)`, a batch of `--envs` per task) with the
same random actions and automatic reset (SyncVectorEnv in its same-step mode, which is tscl's
contract: the observation after an episode's end is the next episode's first). Rounds
alternate between the two so that a noisy machine slows both alike; the best round of each is
reported, then their ratio (the issue's target: tscl at most 1.2x SyncVectorEnv's time).

    .venv/bin/python scripts/benchmarks/bench_gymnasium.py [--envs 16] [--steps 2000] [--rounds 5] [--tasks ID ...]
"""

from __future__ import annotations

import argparse
import contextlib
import io
import time

import gymnasium
import minigrid  # noqa: F401  (registers MiniGrid's ids)
import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from tscl.envs.suite import TaskDefinition, get_suite

TASKS = ("CartPole-v1", "Acrobot-v1", "MiniGrid-DoorKey-5x5-v0", "BabyAI-GoToRedBallGrey-v0")


def stepping_time(batch, actions: np.ndarray) -> float:
    """Seconds to step a reset batch through `actions`, one row per batch step; closes it."""
    start = time.perf_counter()
    for row in actions:
        batch.step(row)
    elapsed = time.perf_counter() - start
    batch.close()
    return elapsed


def time_tscl(env_id: str, envs: int, actions: np.ndarray) -> float:
    suite = get_suite("gymnasium", tasks=(TaskDefinition(env_id, env_id),))
    batch = suite.make_vec([env_id] * envs, list(range(envs)))
    batch.reset()
    return stepping_time(batch, actions)


def time_sync(env_id: str, envs: int, actions: np.ndarray) -> float:
    batch = SyncVectorEnv(
        [lambda: gymnasium.make(env_id) for _ in range(envs)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )
    batch.reset(seed=list(range(envs)))
    return stepping_time(batch, actions)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--envs", type=int, default=16)
    parser.add_argument("--steps", type=int, default=2000, help="batch steps per round")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--tasks", nargs="+", default=list(TASKS), metavar="ID")
    args = parser.parse_args()
    print(f"{args.envs} environments x {args.steps} steps, best of {args.rounds} rounds")
    print(f"{'task':28} {'tscl steps/s':>13} {'Sync steps/s':>13} {'tscl / Sync time':>17}")
    for env_id in args.tasks:
        actions_n = gymnasium.make(env_id).action_space.n
        actions = np.random.default_rng(0).integers(0, actions_n, size=(args.steps, args.envs))
        ours, theirs = [], []
        # BabyAI prints each rejected level sample: dropped on both sides alike
        with contextlib.redirect_stdout(io.StringIO()):
            for _ in range(args.rounds):
                ours.append(time_tscl(env_id, args.envs, actions))
                theirs.append(time_sync(env_id, args.envs, actions))
        steps = args.steps * args.envs
        print(
            f"{env_id:28} {steps / min(ours):>13,.0f} {steps / min(theirs):>13,.0f} "
            f"{min(ours) / min(theirs):>17.2f}"
        )


if __name__ == "__main__":
    main()
