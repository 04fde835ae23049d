"""Measure the cost model behind `tscl plan`'s estimates and `tscl run`'s confirmation and ETA
(tscl/cost.py), and write it to tscl/cost_model.json.

    python scripts/benchmarks/bench_cost.py                    # minigrid mlp and cnn, football: ~10 min
    python scripts/benchmarks/bench_cost.py --only minigrid/mlp

For each (suite, student network) it measures, on one core with an untrained student:
- train_s_per_step: seconds per student environment step of `train` (rollouts and PPO updates,
  the suite's default student), after one warm-up rollout;
- eval_s_per_step: seconds of `evaluate` over every task of the suite divided by the most
  environment steps it could have taken (episodes x the tasks' episode limits). An untrained
  student plays most episodes to the limit, so the estimate it gives is an upper bound for a
  student that learns (a trained minigrid student evaluates about 30% faster);
- job_overhead_s: starting a job (the worker, its suite, the first compilations).
"""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import time
from pathlib import Path

import torch

from tscl.dsl import suite_student
from tscl.envs.suite import get_suite
from tscl.rl.evaluate import evaluate
from tscl.rl.student import student_on_task, train
from tscl.seeding import torch_generator

OUT = Path(__file__).resolve().parents[2] / "tscl" / "cost_model.json"
# (suite, network, episode limit used to bound the measurement, evaluation episodes per task,
#  training rollouts, training task)
CASES = {
    "minigrid/mlp": ("minigrid", "mlp", 0, 100, 3, "DoorKey-8x8"),
    "minigrid/cnn": ("minigrid", "cnn", 0, 5, 1, "DoorKey-8x8"),
    "football/gfootball-cnn": ("football", "gfootball-cnn", 100, 2, 1, "Empty Goal Close"),
}


def measure(suite_name: str, network: str, limit: int, episodes: int, rollouts: int, task: str):
    start = time.perf_counter()
    suite = get_suite(suite_name, episode_limit=limit)
    config = suite_student(suite.name, network=network)
    student, env = student_on_task(suite, task, config)
    train(student, env, config.batch_size, torch_generator(0, "warmup"))
    overhead = time.perf_counter() - start
    start = time.perf_counter()
    stats = train(student, env, rollouts * config.batch_size, torch_generator(0, "train"))
    train_s = (time.perf_counter() - start) / stats.env_steps
    env.close()
    evaluate(student.model, suite, suite.tasks[:1], 1, seed=1)  # warm-up (compilation)
    start = time.perf_counter()
    evaluate(student.model, suite, suite.tasks, episodes, seed=0)
    wall = time.perf_counter() - start
    bound = episodes * sum(suite.max_steps(t) for t in suite.tasks)
    return {"train_s_per_step": train_s, "eval_s_per_step": wall / bound,
            "job_overhead_s": overhead}  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", nargs="+", choices=sorted(CASES), default=sorted(CASES))
    parser.add_argument("--out", type=Path, default=OUT)
    parser.add_argument("--note", default="", help='how the machine was, e.g. "idle"')
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = json.loads(args.out.read_text()) if args.out.exists() else {"costs": {}}
    # where and when each case was measured (a run of --only keeps the others' notes)
    measured = model.get("measured", {})
    if isinstance(measured, str):  # one note for every case, as the model first had it
        measured = dict.fromkeys(model["costs"], measured)
    note = (
        f"{dt.date.today()} by scripts/benchmarks/bench_cost.py on {platform.machine()}, "
        f"{os.cpu_count()} cores, torch {torch.__version__}, one thread"
        + (f"; {args.note}" if args.note else "")
    )
    for name in args.only:
        costs = measure(*CASES[name])
        model["costs"][name] = {key: float(f"{value:.4g}") for key, value in costs.items()}
        measured[name] = note
        print(name, model["costs"][name], flush=True)
    model["measured"] = measured
    args.out.write_text(json.dumps(model, indent=2, sort_keys=True) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
