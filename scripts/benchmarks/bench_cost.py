"""Measure the cost model behind `tscl plan`'s estimates and `tscl run`'s confirmation and ETA
(tscl/planning/cost.py), and write it to tscl/planning/cost_model.json.

    python scripts/benchmarks/bench_cost.py                    # minigrid mlp and cnn, football: ~10 min
    python scripts/benchmarks/bench_cost.py --only minigrid/mlp

For each (suite, student network) it measures, on one core with an untrained student:
- train_s_per_step: seconds per student environment step of `train` (rollouts and PPO updates,
  the suite's default student), after one warm-up rollout;
- eval_s_per_step: seconds of `evaluate` over every task of the suite divided by the most
  environment steps it could have taken (episodes x the tasks' episode limits). An untrained
  student plays most episodes to the limit, so the estimate it gives is an upper bound for a
  student that learns (a trained minigrid student evaluates about 30% faster);
- job_overhead_s: starting a job (the worker, its suite, the first compilations);
- run_start_s (`--only run-start`): a `tscl run`'s own start-up, priced once per run: the
  command's wall time on a one-step job less the job's own wall time (its row's wall_s), the
  median of 3 runs, each in a fresh results folder.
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

from tscl.envs.suite import get_suite
from tscl.experiments.spec import suite_student
from tscl.foundation.seeding import torch_generator
from tscl.rl.evaluate import evaluate
from tscl.rl.student import student_on_task, train

OUT = Path(__file__).resolve().parents[2] / "tscl" / "planning" / "cost_model.json"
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


RUN_START = "run-start"
ONE_STEP_JOB = """
[scale.one]
teacher_steps = 1
student_steps = 10240
[experiment.start]
teacher = "none"
task = "Empty-5x5"
eval_episodes = 1
"""


def measure_run_start(repeats: int = 3) -> float:
    """A `tscl run`'s start-up: its wall time on a one-step job less the job's own."""
    import statistics
    import subprocess
    import sys
    import tempfile

    from tscl.job.store import JobStore, job_dirs

    starts = []
    for _ in range(repeats):
        with tempfile.TemporaryDirectory() as folder:
            grid = Path(folder) / "one.toml"
            grid.write_text(ONE_STEP_JOB)
            results = Path(folder) / "results"
            began = time.perf_counter()
            subprocess.run([sys.executable, "-m", "tscl", "run", str(grid), "--scale", "one",
                            "--results", str(results), "--jobs", "1"], check=True,
                           capture_output=True)  # fmt: skip
            wall = time.perf_counter() - began
            (job,) = job_dirs(results)
            starts.append(wall - JobStore(results, job.name).job_row()["wall_s"])
    return statistics.median(starts)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--only", nargs="+", choices=[*sorted(CASES), RUN_START],
                        default=[*sorted(CASES), RUN_START])  # fmt: skip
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
    if RUN_START in args.only:
        model["run_start_s"] = float(f"{measure_run_start():.3g}")
        measured[RUN_START] = note
        print(RUN_START, model["run_start_s"], flush=True)
    for name in [n for n in args.only if n in CASES]:
        costs = measure(*CASES[name])
        model["costs"][name] = {key: float(f"{value:.4g}") for key, value in costs.items()}
        measured[name] = note
        print(name, model["costs"][name], flush=True)
    model["measured"] = measured
    args.out.write_text(json.dumps(model, indent=2, sort_keys=True) + "\n")
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
