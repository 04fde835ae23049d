"""Environment and training throughput on this machine (one core, one torch thread).

Prints, per task: minigrid's own step with FullyObsWrapper (random actions, one env), tscl's
observation path alone (random actions, 40 envs in one MiniGridVecEnv), and tscl's PPO student
training end to end with the thesis settings (tab:studentGWPPO: 40 actors x 256 steps, 2 epochs,
MLP); plus batched evaluation of an untrained student.

    .venv/bin/python scripts/bench.py [--seconds 3] [--tasks Empty-5x5 DoorKey-8x8 ...]
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np
import torch
from minigrid.wrappers import FullyObsWrapper

from tscl.envs import get_suite
from tscl.envs.minigrid_suite import MINIGRID_TASKS
from tscl.rl.config import StudentConfig
from tscl.rl.evaluate import evaluate
from tscl.rl.student import make_student, train
from tscl.seeding import int_seeds, torch_generator

DEFAULT_TASKS = ["Empty-5x5", "DoorKey-8x8", "MultiRoom-N6-S10", "KeyCorridor-S3R3"]


def fully_obs_steps_per_second(task: str, seconds: float) -> float:
    env = FullyObsWrapper(gym.make(MINIGRID_TASKS[task]))
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for action in rng.integers(0, 6, 1000).tolist():
            _, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                env.reset()
        steps += 1000
    return steps / (time.perf_counter() - start)


def tscl_obs_steps_per_second(task: str, seconds: float, num_envs: int = 40) -> float:
    env = get_suite("minigrid").make_vec([task] * num_envs, int_seeds(0, "bench", count=num_envs))
    env.reset()
    rng = np.random.default_rng(0)
    actions = rng.integers(0, 6, (256, num_envs))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        for row in actions:
            env.step(row)
        steps += actions.size
    return steps / (time.perf_counter() - start)


def training_steps_per_second(task: str, updates: int = 3) -> float:
    suite = get_suite("minigrid")
    config = StudentConfig()
    student = make_student(suite, config, torch_generator(0, "init"))
    env = suite.make_vec(
        [task] * config.number_of_actors, int_seeds(0, "env", count=config.number_of_actors)
    )
    train(student, env, config.batch_size, torch_generator(0, "warmup"))  # warm up allocations
    start = time.perf_counter()
    stats = train(student, env, updates * config.batch_size, torch_generator(0, "train"))
    return stats.env_steps / (time.perf_counter() - start)


def evaluation(episodes: int) -> tuple[float, int]:
    suite = get_suite("minigrid")
    model = make_student(suite, StudentConfig(), torch_generator(0, "init")).model
    start = time.perf_counter()
    evaluate(model, suite, suite.tasks, episodes, seed=0)
    wall = time.perf_counter() - start
    upper = episodes * sum(suite.max_steps(t) for t in suite.tasks)
    return wall, upper


def thesis_cmdp_step() -> tuple[float, float]:
    """Wall time of one thesis-scale CMDP step for an untrained MLP student: 10,000 student
    steps (one 10,240-step rollout and update) on DoorKey-8x8, then 100 evaluation episodes on
    each of the 18 tasks. Returns (training seconds, evaluation seconds)."""
    suite = get_suite("minigrid")
    config = StudentConfig()
    student = make_student(suite, config, torch_generator(0, "init"))
    env = suite.make_vec(
        ["DoorKey-8x8"] * config.number_of_actors,
        int_seeds(0, "env", count=config.number_of_actors),
    )
    start = time.perf_counter()
    train(student, env, 10_000, torch_generator(0, "train"))
    training = time.perf_counter() - start
    start = time.perf_counter()
    evaluate(student.model, suite, suite.tasks, 100, seed=0)
    return training, time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--seconds", type=float, default=3.0, help="time per environment measurement"
    )
    parser.add_argument("--tasks", nargs="+", default=DEFAULT_TASKS)
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument(
        "--cmdp-step", action="store_true", help="also time one thesis-scale CMDP step"
    )
    args = parser.parse_args()
    torch.set_num_threads(1)
    print(
        f"{'task':18} {'FullyObsWrapper':>16} {'tscl obs path':>14} {'ratio':>6} {'PPO train':>10}  (steps/s)"
    )
    for task in args.tasks:
        reference = fully_obs_steps_per_second(task, args.seconds)
        ours = tscl_obs_steps_per_second(task, args.seconds)
        training = training_steps_per_second(task)
        print(
            f"{task:18} {reference:16,.0f} {ours:14,.0f} {ours / reference:6.1f} {training:10,.0f}",
            flush=True,
        )
    wall, upper = evaluation(args.eval_episodes)
    print(
        f"evaluation of an untrained MLP student: {args.eval_episodes} episodes x 18 tasks in {wall:.1f} s "
        f"(at most {upper:,} environment steps)"
    )
    if args.cmdp_step:
        training, evaluation_time = thesis_cmdp_step()
        total = training + evaluation_time
        print(
            f"thesis-scale CMDP step, untrained student: train 10,000 steps {training:.1f} s + "
            f"evaluate 100 episodes x 18 tasks {evaluation_time:.1f} s = {total:.1f} s; "
            f"x 1,000 steps = {total * 1000 / 3600:.1f} h"
        )


if __name__ == "__main__":
    main()
