"""A sweep of the PPO teacher's settings on the simulated student (tscl/studies/simulated_student.py),
beside the heuristic teachers and a greedy oracle: which configuration of a learned teacher, if
any, beats uniform sampling (docs/teachers.md, "A learned teacher that works").

    .venv/bin/python scripts/studies/teacher_sweep.py --jobs 2                  # resumable
    .venv/bin/python scripts/studies/teacher_sweep.py --grid extended --jobs 2  # the second round
    .venv/bin/python scripts/studies/teacher_sweep.py --grid per-task --jobs 2  # the per-task network
    .venv/bin/python scripts/studies/teacher_sweep.py --grid progress --jobs 2  # the progress reward
    .venv/bin/python scripts/studies/teacher_sweep.py --grid separate --jobs 2  # the value's own torso
    .venv/bin/python scripts/studies/teacher_sweep.py --summary

Every configuration is tab:teacherPPO with some of: learning rate (0.03, 0.01, 0.003, 0.001,
0.0003), one torso shared by policy and value or one each (`shared_torso`), value-target
normalisation (`value_normalization`), epochs (4 or 1); PTR observation, source reward, 1,000
CMDP steps, seeds 0 to --seeds - 1. Per configuration: the mean total after the last step
(noise-free: ceiling x summed skills) over the seeds, the probability that a run of it beats
a uniform run, P(X > uniform), with its 95% bootstrap interval over the seeds, and the median
first step with more than 95% on one task. Each finished run is a line of --out (JSON), so an
interrupted sweep continues where it stopped.
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from tscl.foundation.lifetime import exit_with_parent

LEARNING_RATES = (0.03, 0.01, 0.003, 0.001, 0.0003)
HEURISTICS = ("uniform", "lp", "thompson", "window", "exp3", "exp3s", "plr", "learnability")


def configurations() -> dict[str, dict]:
    """name -> the teacher_ppo keys that differ from tab:teacherPPO ({} for a heuristic)."""
    found: dict[str, dict] = {name: {} for name in HEURISTICS}
    for rate, shared, normalised, epochs in itertools.product(
        LEARNING_RATES, (True, False), (False, True), (4, 1)
    ):
        name = (f"ppo lr={rate:g} {'shared' if shared else 'separate'}"
                f"{' value-norm' if normalised else ''} epochs={epochs}")  # fmt: skip
        found[name] = {"learning_rate": rate, "shared_torso": shared,
                       "value_normalization": normalised, "epochs": epochs}  # fmt: skip
    return found


def extended() -> dict[str, dict]:
    """The second round, around the first round's best (one epoch, value normalisation): the
    rollout's length, the discount, the observation and the entropy bonus."""
    found: dict[str, dict] = {}
    for rate, unroll, discount, observation, entropy in itertools.product(
        (0.01, 0.003), (4, 32), (1.0, 0.0), ("ptr", "lp"), (0.01, 0.1)
    ):
        name = (f"ppo lr={rate:g} separate value-norm epochs=1 unroll={unroll} "
                f"discount={discount:g} obs={observation} entropy={entropy:g}")  # fmt: skip
        found[name] = {"learning_rate": rate, "shared_torso": False, "value_normalization": True,
                       "epochs": 1, "unroll_length": unroll, "discount": discount,
                       "entropy_loss_coefficient": entropy, "observation": observation}  # fmt: skip
    return found


def per_task() -> dict[str, dict]:
    """The per-task network (one MLP scores every task from its own features): learning rate,
    the per-task observation, epochs and discount, with value normalisation."""
    found: dict[str, dict] = {}
    for rate, observation, epochs, discount in itertools.product(
        (0.01, 0.003, 0.001), ("ema", "rh", "fs-ema", "lp"), (1, 4), (1.0, 0.0)
    ):
        name = (f"ppo per-task lr={rate:g} obs={observation} epochs={epochs} "
                f"discount={discount:g} value-norm")  # fmt: skip
        found[name] = {"network": "per-task", "learning_rate": rate, "observation": observation,
                       "epochs": epochs, "discount": discount, "value_normalization": True}  # fmt: skip
    return found


def progress() -> dict[str, dict]:
    """The `progress` reward (the gain of the task just trained) instead of the source reward:
    with the per-task network over per-task observations, and with the thesis's network."""
    found: dict[str, dict] = {}
    for rate, observation, epochs in itertools.product((0.01, 0.003), ("lp", "ema", "alp"), (1, 4)):
        name = (f"ppo per-task lr={rate:g} obs={observation} epochs={epochs} discount=0 "
                "value-norm reward=progress")  # fmt: skip
        found[name] = {"network": "per-task", "learning_rate": rate, "observation": observation,
                       "epochs": epochs, "discount": 0.0, "value_normalization": True,
                       "reward": "progress"}  # fmt: skip
    for rate, epochs, discount in itertools.product((0.03, 0.003), (1, 4), (1.0, 0.0)):
        name = f"ppo lr={rate:g} shared epochs={epochs} discount={discount:g} reward=progress"
        found[name] = {"learning_rate": rate, "epochs": epochs, "discount": discount,
                       "reward": "progress"}  # fmt: skip
    return found


def separate() -> dict[str, dict]:
    """The learned teacher of experiments.toml (per-task network, LP observation, progress
    reward, discount 0, value normalisation) with a torso of its own for the value: at the
    thesis's budget its shared torso died in seed 2 (docs/teachers.md, "A learned teacher that
    stopped learning"). With the shared torso beside it, as the reference."""
    found: dict[str, dict] = {}
    for rate, shared, epochs in itertools.product((0.01, 0.003), (True, False), (4, 1)):
        name = (f"ppo per-task lr={rate:g} obs=lp epochs={epochs} discount=0 value-norm "
                f"reward=progress {'shared' if shared else 'separate'}")  # fmt: skip
        found[name] = {"network": "per-task", "learning_rate": rate, "observation": "lp",
                       "epochs": epochs, "discount": 0.0, "value_normalization": True,
                       "reward": "progress", "shared_torso": shared}  # fmt: skip
    return found


GRIDS = {"first": configurations, "extended": extended, "per-task": per_task, "progress": progress,
         "separate": separate}  # fmt: skip


def run(name: str, changes: dict, seed: int, steps: int) -> dict:
    import torch

    from tscl.experiments.spec import JobSpec
    from tscl.rl.config import TeacherPPOConfig
    from tscl.studies.simulated_student import SimulatedStudent, simulate_spec

    torch.set_num_threads(1)
    teacher = "ppo" if name.startswith("ppo") else name
    changes = dict(changes)
    observation = changes.pop("observation", "ptr")
    reward = changes.pop("reward", "source")
    spec = JobSpec(teacher=teacher, observation=observation, reward=reward, seed=seed,
                   teacher_steps=steps, teacher_ppo=TeacherPPOConfig(**changes))  # fmt: skip
    start = time.perf_counter()
    sim = simulate_spec(spec, SimulatedStudent())
    return {"name": name, "seed": seed, "total": sim.final_total,
            "collapse": sim.first_collapse(), "wall_s": time.perf_counter() - start,
            "final_max_probability": float(np.max(sim.probabilities[-1]))}  # fmt: skip


def _work(item):
    return run(*item)


def load(out: Path) -> dict[str, dict[int, dict]]:
    runs: dict[str, dict[int, dict]] = {}
    if out.exists():
        for line in out.read_text().splitlines():
            try:
                record = json.loads(line)
            except json.JSONDecodeError:  # a line cut off by a kill: that run runs again
                continue
            runs.setdefault(record["name"], {})[record["seed"]] = record
    return runs


def summary(runs: dict[str, dict[int, dict]], steps: int) -> str:
    from tscl.planning.collapse import median_step
    from tscl.reports.statistics import probability_of_improvement
    from tscl.studies.simulated_student import SimulatedStudent, greedy_oracle

    uniform = [r["total"] for r in runs.get("uniform", {}).values()]
    rows = []
    for name, by_seed in runs.items():
        totals = [r["total"] for r in by_seed.values()]
        middle = median_step([r["collapse"] for r in by_seed.values()])
        median = "never" if middle is None else f"{middle:g}"
        if uniform and name != "uniform":
            p = probability_of_improvement({"sim": totals}, {"sim": uniform})
            versus = f"{p.value:.2f} [{p.low:.2f}, {p.high:.2f}]"
        else:
            versus = "-"
        rows.append((np.mean(totals), name, len(totals), versus, median))
    oracle = greedy_oracle(SimulatedStudent(), steps).final_total
    lines = [
        f"Simulated student, {steps} CMDP steps; greedy oracle (sees the skills): {oracle:.2f}",
        "",
        "| teacher | seeds | mean total | P(X > uniform) [95% CI] | median first step > 95% on one task |",
        "| --- | --- | --- | --- | --- |",
    ]
    for mean, name, count, versus, median in sorted(rows, reverse=True):
        lines.append(f"| {name} | {count} | {mean:.2f} | {versus} | {median} |")
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=1000)
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--out", type=Path, default=Path("results/teacher_sweep.jsonl"))
    parser.add_argument("--summary", action="store_true", help="only summarise finished runs")
    parser.add_argument("--grid", choices=list(GRIDS), default="first",
                        help="first: learning rate x torso x value normalisation x epochs; "
                        "extended: around the first's best; per-task: the per-task network; "
                        "progress: the progress reward; separate: the learned teacher with "
                        "the value's own torso")  # fmt: skip
    args = parser.parse_args()
    done = load(args.out)
    todo = [
        (name, changes, seed, args.steps)
        for name, changes in GRIDS[args.grid]().items() for seed in range(args.seeds)
        if seed not in done.get(name, {})
    ]  # fmt: skip
    if todo and not args.summary:
        print(f"{len(todo)} runs to go, {args.jobs} at a time; finished runs go to {args.out}")
        args.out.parent.mkdir(parents=True, exist_ok=True)
        try:
            with ProcessPoolExecutor(
                args.jobs, get_context("spawn"), exit_with_parent, (os.getpid(),)
            ) as pool:
                futures = [pool.submit(_work, item) for item in todo]
                with args.out.open("a") as sink:
                    for count, future in enumerate(as_completed(futures), 1):
                        record = future.result()
                        sink.write(json.dumps(record) + "\n")
                        sink.flush()
                        if count % 20 == 0:
                            print(f"  {count}/{len(todo)} runs", flush=True)
        except KeyboardInterrupt:
            print("stopped; finished runs are kept: run the same command again to continue")
            raise SystemExit(130) from None
    print(summary(load(args.out), args.steps))


if __name__ == "__main__":
    main()
