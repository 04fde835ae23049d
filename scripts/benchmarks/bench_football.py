"""Football benchmark: engine steps/s per backend and thread count, student training steps/s,
and the estimated wall time of one thesis-scale football job on this machine.

    python scripts/benchmarks/bench_football.py                      # envpool, 1 and 2 threads
    python scripts/benchmarks/bench_football.py --backend gfootball  # needs scripts/maintenance/install_gfootball.sh
    python scripts/benchmarks/bench_football.py --train --estimate   # also the student and the job estimate

Steps/s count environment steps (frames) of the tscl VecEnv (SMM frame stack and previous
action included) under uniformly random actions. The estimate multiplies measured costs by the
thesis's budget ("Google Football Experiments": 1,000 CMDP steps, one PPO update of 40 x 512
student steps each, an evaluation of 100 episodes on each of the 11 scenarios after every step)
and states the episode lengths it assumes.
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np
import torch

from tscl.envs.football.suite import FOOTBALL_SCENARIOS, FootballSuite
from tscl.envs.suite import get_suite
from tscl.experiments.parser import load_jobs
from tscl.experiments.spec import suite_student
from tscl.foundation.seeding import int_seeds
from tscl.planning.cost import StepCosts, job_core_seconds
from tscl.rl.student import make_student, train


def env_steps_per_second(
    backend: str, task: str, num_envs: int, threads: int, steps: int
) -> tuple[float, float]:
    """(steps/s of stepping, seconds to create the environments)."""
    os.environ["TSCL_FOOTBALL_THREADS"] = str(threads)
    suite = FootballSuite(backend)
    start = time.perf_counter()
    env = suite.make_vec([task] * num_envs, int_seeds(0, "bench", count=num_envs))
    env.reset()
    created = time.perf_counter() - start
    rng = np.random.default_rng(0)
    actions = rng.integers(0, suite.num_actions, (steps, num_envs))
    start = time.perf_counter()
    for t in range(steps):
        env.step(actions[t])
    rate = steps * num_envs / (time.perf_counter() - start)
    getattr(env, "close", lambda: None)()
    return rate, created


def training_steps_per_second(task: str, actors: int, unroll: int, updates: int) -> float:
    suite = FootballSuite()
    config = suite_student(suite.name, number_of_actors=actors, unroll_length=unroll)
    student = make_student(suite, config, torch.Generator().manual_seed(0))
    env = suite.make_vec([task] * actors, int_seeds(0, "bench-train", count=actors))
    start = time.perf_counter()
    stats = train(student, env, actors * unroll * updates, torch.Generator().manual_seed(1))
    return stats.env_steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--backend", default="envpool", choices=("envpool", "gfootball"))
    parser.add_argument("--threads", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--envs", type=int, default=8, help="environments per batch")
    parser.add_argument("--steps", type=int, default=200, help="batch steps per measurement")
    parser.add_argument("--tasks", nargs="+", default=["Empty Goal Close", "11 vs 11 easy"])
    parser.add_argument("--train", action="store_true", help="also time student training")
    parser.add_argument("--estimate", action="store_true", help="thesis-scale job estimate")
    args = parser.parse_args()
    torch.set_num_threads(1)
    rates: dict[str, float] = {}
    for task in args.tasks:
        for threads in args.threads if args.backend == "envpool" else [1]:
            rate, created = env_steps_per_second(args.backend, task, args.envs, threads, args.steps)
            rates.setdefault(task, rate)
            print(
                f"{args.backend:9s} {task:22s} ({FOOTBALL_SCENARIOS[task]}) envs={args.envs} "
                f"threads={threads}: {rate:7.0f} steps/s, created in {created:.1f} s",
                flush=True,
            )
    if args.train or args.estimate:
        train_rate = training_steps_per_second("Empty Goal Close", actors=8, unroll=128, updates=2)
        print(f"student training (gfootball-cnn, PPO of tab:FixedHyperparameters, 8 actors x 128, "
              f"1 torch thread): {train_rate:.0f} steps/s", flush=True)  # fmt: skip
    if args.estimate:
        estimate(rates, train_rate)


def estimate(rates: dict[str, float], train_rate: float) -> None:
    """One thesis-scale football job at the rates just measured, by the cost model's own
    formula (tscl.planning.cost.job_core_seconds): training at `train_rate`, every evaluation episode at
    its scenario's time limit (an upper bound: the full games and the lazy 11 vs 11 run their
    3,000 frames), the academy scenarios at the Empty Goal Close rate, the games at 11 vs 11's.
    """
    academy_rate = rates.get("Empty Goal Close")
    game_rate = rates.get("11 vs 11 easy")
    if academy_rate is None or game_rate is None:
        print("estimate needs --tasks 'Empty Goal Close' '11 vs 11 easy'")
        return
    (job,) = [
        j for j in load_jobs("experiments.toml", "thesis")
        if j.spec.suite == "football" and j.spec.teacher == "uniform"
    ][:1]  # fmt: skip
    suite = get_suite("football")
    limits = {task: suite.max_steps(task) for task in suite.tasks}
    eval_s = sum(n / (game_rate if n >= 3000 else academy_rate) for n in limits.values())
    costs = StepCosts(1 / train_rate, eval_s / sum(limits.values()), 0.0)
    seconds = job_core_seconds(job.spec, costs=costs)
    print(
        f"thesis-scale football job {job.job_id} (uniform teacher; upper bound, environment "
        f"stepping and training only): {seconds / 3600:.0f} core-hours = "
        f"{seconds / 86400:.1f} days on one core"
    )


if __name__ == "__main__":
    main()
