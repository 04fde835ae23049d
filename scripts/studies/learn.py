"""Heavier learning checks with the thesis's student settings (tab:studentGWPPO), not in CI.

Trains the MLP student on each task alone for --steps environment steps and prints its learning
curve (mean evaluation return on that task every --interval steps). The thesis trains 10 million
steps per task ("No Curriculum Experiments"); the default here is 2 million.

    .venv/bin/python scripts/studies/learn.py --tasks DoorKey-8x8 Empty-16x16 FourRooms --steps 2000000
    .venv/bin/python scripts/studies/learn.py --suite football --tasks "Empty Goal Close" --steps 204800 \
        --interval 20480 --episodes 50   # the football student (tab:FixedHyperparameters)
"""

from __future__ import annotations

import argparse
import time

import torch

from tscl.experiments.spec import JobSpec, suite_student
from tscl.job.loop import learning_curve


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=["DoorKey-8x8", "Empty-16x16", "FourRooms"])
    parser.add_argument("--steps", type=int, default=2_000_000)
    parser.add_argument("--interval", type=int, default=204_800)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--suite", default="minigrid")
    parser.add_argument("--actors", type=int, help="override the suite's number_of_actors")
    parser.add_argument("--unroll", type=int, help="override the suite's unroll_length")
    args = parser.parse_args()
    torch.set_num_threads(1)
    student = None
    if args.actors or args.unroll:
        changes = {"number_of_actors": args.actors, "unroll_length": args.unroll}
        config = suite_student(args.suite, **{k: v for k, v in changes.items() if v})
        student = JobSpec(student=config)
        print(f"student: {config}", flush=True)
    for task in args.tasks:
        start = time.perf_counter()
        print(
            f"{task}: thesis student settings of suite {args.suite}, seed {args.seed}", flush=True
        )
        for point in learning_curve(
            task,
            args.steps,
            args.interval,
            eval_episodes=args.episodes,
            seed=args.seed,
            suite=args.suite,
            student=student,
            tasks=[task],
        ):
            result = point.evals[0]
            print(
                f"  {point.total_student_steps:>10,} steps  mean return {result.mean_return:.3f} ± {result.std_return:.3f}"
                f"  ({time.perf_counter() - start:,.0f} s)",
                flush=True,
            )


if __name__ == "__main__":
    main()
