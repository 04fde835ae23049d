"""Environment and training throughput on this machine (one core, one torch thread).

Prints, per task: minigrid's own step with FullyObsWrapper (random actions, one env), tscl's
observation path alone (random actions, 40 envs in one MiniGridVecEnv), and tscl's PPO student
training end to end with the thesis settings (tab:studentGWPPO: 40 actors x 256 steps, 2 epochs,
MLP); plus batched evaluation of an untrained student.

    .venv/bin/python scripts/benchmarks/bench.py [--seconds 3] [--tasks Empty-5x5 DoorKey-8x8 ...]
"""

from __future__ import annotations

import argparse
import cProfile
import io
import pstats
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np
import torch
from minigrid.wrappers import FullyObsWrapper

from tscl.envs import get_suite
from tscl.envs.minigrid.encoding import MINIGRID_TASKS
from tscl.foundation.seeding import int_seeds, torch_generator
from tscl.rl.config import StudentConfig
from tscl.rl.evaluate import evaluate
from tscl.rl.student import make_student, student_on_task, train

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
    student, env = student_on_task(suite, task, config)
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


def _fixed_fully_obs(steps: int) -> None:
    env = FullyObsWrapper(gym.make(MINIGRID_TASKS["DoorKey-8x8"]))
    env.reset(seed=0)
    for action in np.random.default_rng(0).integers(0, 6, steps).tolist():
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()


def _fixed_tscl(rows: int) -> None:
    env = get_suite("minigrid").make_vec(["DoorKey-8x8"] * 40, list(range(40)))
    env.reset()
    for row in np.random.default_rng(0).integers(0, 6, (rows, 40)):
        env.step(row)


def thesis_cmdp_step() -> tuple[float, float]:
    """Wall time of one thesis-scale CMDP step for an untrained MLP student: 10,000 student
    steps (one 10,240-step rollout and update) on DoorKey-8x8, then 100 evaluation episodes on
    each of the 18 tasks. Returns (training seconds, evaluation seconds)."""
    suite = get_suite("minigrid")
    config = StudentConfig()
    student, env = student_on_task(suite, "DoorKey-8x8", config)
    start = time.perf_counter()
    train(student, env, 10_000, torch_generator(0, "train"))
    training = time.perf_counter() - start
    start = time.perf_counter()
    evaluate(student.model, suite, suite.tasks, 100, seed=0)
    return training, time.perf_counter() - start


def sb3_steps_per_second(task: str, updates: int = 3) -> tuple[float, int]:
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "studies"))  # sb3_baseline
    from sb3_baseline import make_sb3_ppo, parameter_count

    model = make_sb3_ppo(task)
    model.learn(10_240)  # warm up, as for tscl
    start = time.perf_counter()
    model.learn(updates * 10_240, reset_num_timesteps=False)
    return updates * 10_240 / (time.perf_counter() - start), parameter_count(model)


def geometric_mean(values: list[float]) -> float:
    return float(np.exp(np.mean(np.log(values))))


def profile(label: str, function, lines: int = 12) -> None:
    """cProfile summary of one call: the functions with the most own time."""
    profiler = cProfile.Profile()
    profiler.runcall(function)
    stream = io.StringIO()
    pstats.Stats(profiler, stream=stream).sort_stats("tottime").print_stats(lines)
    body = stream.getvalue()
    print(f"--- profile: {label}")
    print(body[body.index("ncalls") :].rstrip() if "ncalls" in body else body)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--seconds", type=float, default=3.0, help="time per environment measurement"
    )
    parser.add_argument("--tasks", nargs="+", default=DEFAULT_TASKS, help="tasks of the main table")
    parser.add_argument("--eval-episodes", type=int, default=10)
    parser.add_argument(
        "--all-tasks", action="store_true", help="observation paths on all 18 tasks"
    )
    parser.add_argument("--sb3", action="store_true", help="Stable-Baselines3 PPO beside tscl's")
    parser.add_argument("--cmdp-step", action="store_true", help="one thesis-scale CMDP step")
    parser.add_argument("--profile", action="store_true", help="cProfile of both observation paths")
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
    if args.all_tasks:
        ratios = []
        print(
            f"{'task':18} {'FullyObsWrapper':>16} {'tscl obs path':>14} {'ratio':>6}  (steps/s, random actions)"
        )
        for task in MINIGRID_TASKS:
            reference = fully_obs_steps_per_second(task, args.seconds)
            ours = tscl_obs_steps_per_second(task, args.seconds)
            ratios.append(ours / reference)
            print(f"{task:18} {reference:16,.0f} {ours:14,.0f} {ours / reference:6.1f}", flush=True)
        print(f"geometric mean of the ratio over the 18 tasks: {geometric_mean(ratios):.1f}")
    if args.sb3:
        for task in ("Empty-5x5", "DoorKey-8x8"):
            ours = training_steps_per_second(task)
            theirs, weights = sb3_steps_per_second(task)
            print(
                f"PPO training {task}: tscl {ours:,.0f} steps/s, Stable-Baselines3 {theirs:,.0f} steps/s "
                f"(its network: {weights:,} weights), ratio {ours / theirs:.1f}",
                flush=True,
            )
    if args.cmdp_step:
        training, evaluation_time = thesis_cmdp_step()
        total = training + evaluation_time
        print(
            f"thesis-scale CMDP step, untrained student: train 10,000 steps {training:.1f} s + "
            f"evaluate 100 episodes x 18 tasks {evaluation_time:.1f} s = {total:.1f} s; "
            f"x 1,000 steps = {total * 1000 / 3600:.1f} h"
        )
    if args.profile:
        profile(
            "FullyObsWrapper, 20,000 random steps on DoorKey-8x8", lambda: _fixed_fully_obs(20_000)
        )
        profile(
            "tscl observation path, 512 x 40 random steps on DoorKey-8x8", lambda: _fixed_tscl(512)
        )


if __name__ == "__main__":
    main()
