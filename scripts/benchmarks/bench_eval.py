"""Evaluation and CMDP-step cost, side by side in one run (one torch thread per process).

Measures the thesis-scale evaluation (100 episodes on each of the 18 tasks) of an untrained MLP
student and of one trained on Empty-8x8, on:

- before: the evaluation code of an earlier commit (default bdbb3fe, the last before the
  evaluation engine), run from a `git archive` of it in a subprocess on the same weights;
- minigrid: today's engine on the reference backend (minigrid's own environments), 1 process;
- arrays: today's engine on the default backend, 1 process, then 2 processes (EvalPool);

then one thesis-scale CMDP step (10,000 student steps on DoorKey-8x8 + that evaluation) and the
cost of every thesis-scale grid-world job of experiments.toml estimated from these numbers.

    .venv/bin/python scripts/benchmarks/bench_eval.py [--train-steps 200000] [--repeats 2] [--before bdbb3fe]

Run it on an otherwise idle machine: the numbers are wall times.
"""

from __future__ import annotations

import argparse
import io
import json
import math
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

import torch

from tscl.envs import get_suite
from tscl.experiments.parser import load_jobs
from tscl.foundation.seeding import torch_generator
from tscl.rl.config import StudentConfig
from tscl.rl.eval_shards import EvalPool
from tscl.rl.evaluate import evaluate, total_mean_return
from tscl.rl.student import make_student, student_on_task, train

ROOT = Path(__file__).resolve().parents[2]
EPISODES = 100

# Run inside the archived commit: load the weights, evaluate as that code did, print seconds.
_BEFORE = """
import sys, time, torch
import tscl
assert tscl.__file__.startswith(sys.argv[3]), tscl.__file__
torch.set_num_threads(1)
from tscl.envs import get_suite
from tscl.rl.config import StudentConfig
from tscl.rl.student import make_student
from tscl.rl.evaluate import evaluate
suite = get_suite("minigrid")
model = make_student(suite, StudentConfig(), torch.Generator().manual_seed(0)).model
model.load_state_dict(torch.load(sys.argv[1]))
evaluate(model, suite, suite.tasks, 1, seed=1)  # warm up: imports, compiled code, caches
best = float("inf")
for _ in range(int(sys.argv[2])):
    start = time.perf_counter()
    evaluate(model, suite, suite.tasks, 100, seed=0)
    best = min(best, time.perf_counter() - start)
print(best)
"""


def before_seconds(model: torch.nn.Module, commit: str, repeats: int) -> float | None:
    """The evaluation of `commit`'s code on `model`'s weights (None if the commit is unknown)."""
    archive = subprocess.run(
        ["git", "-C", str(ROOT), "archive", commit, "tscl"], capture_output=True, check=False
    )
    if archive.returncode != 0:
        return None
    with tempfile.TemporaryDirectory() as folder:
        with tarfile.open(fileobj=io.BytesIO(archive.stdout)) as tar:
            tar.extractall(folder, filter="data")
        weights = Path(folder) / "weights.pt"
        torch.save(model.state_dict(), weights)
        done = subprocess.run(
            [sys.executable, "-c", _BEFORE, str(weights), str(repeats), folder],
            capture_output=True, text=True, check=True, cwd=folder,  # so its tscl is imported
            env={"PYTHONPATH": folder, "OMP_NUM_THREADS": "1", "PATH": "/usr/bin:/bin"},
        )  # fmt: skip
        return float(done.stdout.split()[-1])


def best_of(repeats: int, function) -> tuple[float, object]:
    best, result = float("inf"), None
    for _ in range(repeats):
        start = time.perf_counter()
        result = function()
        best = min(best, time.perf_counter() - start)
    return best, result


def trained_student(steps: int):
    suite = get_suite("minigrid")
    config = StudentConfig()
    student, env = student_on_task(suite, "Empty-8x8", config, stream="bench-trained")
    train(student, env, steps, torch_generator(0, "bench-trained-train"))
    env.close()
    return student


def evaluation_row(label: str, model, args, pool: EvalPool) -> dict[str, float]:
    arrays_suite, reference_suite = (
        get_suite("minigrid", "arrays"),
        get_suite("minigrid", "minigrid"),
    )
    tasks = arrays_suite.tasks
    # warm up: the environment pools and the shard workers, as in a running job
    evaluate(model, arrays_suite, tasks, EPISODES, seed=1)
    evaluate(model, arrays_suite, tasks, EPISODES, seed=1, pool=pool)
    # Round-robin over the columns, best of `repeats` each: this VM's speed drifts by a third
    # from minute to minute, and interleaving lets every column see the same drift.
    columns = {
        "before": lambda: before_seconds(model, args.before, 1),
        "minigrid": lambda: evaluate(model, reference_suite, tasks, EPISODES, seed=0),
        "arrays": lambda: evaluate(model, arrays_suite, tasks, EPISODES, seed=0),
        "arrays x2": lambda: evaluate(model, arrays_suite, tasks, EPISODES, seed=0, pool=pool),
    }
    row = dict.fromkeys(columns, float("inf"))
    outputs = {}
    for _ in range(args.repeats):
        for name, run in columns.items():
            start = time.perf_counter()
            outputs[name] = run()
            seconds = time.perf_counter() - start
            if name == "before":  # timed inside its subprocess (None: unknown commit)
                seconds = outputs[name] if outputs[name] is not None else float("nan")
            row[name] = seconds if math.isnan(seconds) else min(row[name], seconds)
    results, sharded = outputs["arrays"], outputs["arrays x2"]
    assert sharded == results, "sharded evaluation must give the same rows"
    before = row["before"]
    print(
        f"{label:24} {before:8.2f} {row['minigrid']:9.2f} {row['arrays']:7.2f} "
        f"{row['arrays x2']:9.2f}   {before / row['arrays']:6.1f}x {row['arrays'] / row['arrays x2']:6.2f}x"
        f"   (total mean return {total_mean_return(results):.2f})",
        flush=True,
    )
    return row


def training_seconds(backend: str, repeats: int, network: str = "mlp") -> float:
    suite = get_suite("minigrid", backend)
    config = StudentConfig(network=network)
    student, env = student_on_task(suite, "DoorKey-8x8", config)
    train(student, env, 10_000, torch_generator(0, "warm"))
    seconds, _ = best_of(repeats, lambda: train(student, env, 10_000, torch_generator(0, "train")))
    return seconds


def cnn_seconds(repeats: int) -> tuple[float, float]:
    """(training 10,000 steps, evaluation 100 x 18 scaled from 30 x 18: an upper bound, the
    per-step overhead scales less than the episodes) of the untrained CNN student."""
    train_s = training_seconds("arrays", repeats, "cnn")
    suite = get_suite("minigrid")
    model = make_student(suite, StudentConfig(network="cnn"), torch.Generator().manual_seed(0))
    evaluate(model.model, suite, suite.tasks, 2, seed=1)
    eval_s, _ = best_of(1, lambda: evaluate(model.model, suite, suite.tasks, 30, seed=0))
    return train_s, eval_s * EPISODES / 30


def study_estimate(costs: dict[str, tuple[float, float]]) -> tuple[int, float, float]:
    """(jobs, core-hours of the thesis-scale grid-world study, of its largest job), counting
    for each job its CMDP steps' training and its evaluations; costs: network -> (training
    seconds per CMDP step, seconds per evaluation)."""
    jobs = load_jobs(ROOT / "experiments.toml", scale="thesis")
    seconds = []
    for job in (j for j in jobs if j.spec.suite == "minigrid"):
        spec = job.spec
        train_s, eval_s = costs[spec.student.network]
        evaluations = -(-spec.teacher_steps // spec.eval_every) + spec.final_eval_seeds
        seconds.append(spec.teacher_steps * train_s + evaluations * eval_s)
    return len(seconds), sum(seconds) / 3600, max(seconds) / 3600


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--train-steps", type=int, default=200_000, help="the trained student")
    parser.add_argument("--repeats", type=int, default=2, help="best of this many runs")
    parser.add_argument("--before", default="bdbb3fe", help="commit of the 'before' column")
    parser.add_argument("--json", type=Path, help="also write the numbers here")
    args = parser.parse_args()
    torch.set_num_threads(1)

    suite = get_suite("minigrid")
    untrained = make_student(suite, StudentConfig(), torch.Generator().manual_seed(0)).model
    trained = trained_student(args.train_steps).model
    print(
        f"thesis-scale evaluation: {EPISODES} episodes x 18 tasks, seconds (best of {args.repeats})"
    )
    print(
        f"{'student':24} {'before':>8} {'minigrid':>9} {'arrays':>7} {'arrays x2':>9}   "
        f"{'speed-up':>7} {'2 cores':>7}"
    )
    rows = {}
    with EvalPool(2) as pool:
        rows["untrained"] = evaluation_row("untrained", untrained, args, pool)
        rows["trained"] = evaluation_row(
            f"trained {args.train_steps // 1000}k on Empty-8x8", trained, args, pool
        )
    train_s = {
        backend: training_seconds(backend, args.repeats) for backend in ("minigrid", "arrays")
    }
    print(
        f"training 10,000 student steps on DoorKey-8x8: minigrid {train_s['minigrid']:.2f} s, "
        f"arrays {train_s['arrays']:.2f} s"
    )
    for label, eval_key in (("1 core", "arrays"), ("2 cores", "arrays x2")):
        for student in ("untrained", "trained"):
            step = train_s["arrays"] + rows[student][eval_key]
            print(f"thesis-scale CMDP step, {label}, {student} student: {step:.2f} s")
    before_step = train_s["minigrid"] + rows["untrained"]["before"]
    print(f"thesis-scale CMDP step before (untrained student): {before_step:.2f} s")
    cnn = cnn_seconds(args.repeats)
    print(
        f"CNN student: training 10,000 steps {cnn[0]:.1f} s, evaluation 100 x 18 (untrained, "
        f"scaled from 30 x 18) {cnn[1]:.1f} s"
    )
    for label, student in (("untrained (upper bound)", "untrained"), ("trained", "trained")):
        costs = {"mlp": (train_s["arrays"], rows[student]["arrays"]), "cnn": cnn}
        count, total, largest = study_estimate(costs)
        print(
            f"grid-world study at thesis scale, MLP evaluation as the {label} student, 1 core "
            f"per job: {count} jobs, {total:,.0f} core-hours; the largest job {largest:.1f} h"
        )
    if args.json:
        numbers = {"evaluation": rows, "training": train_s, "cnn": cnn}
        args.json.write_text(json.dumps(numbers, indent=2))


if __name__ == "__main__":
    main()
