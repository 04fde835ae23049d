"""How fast the PPO teacher's task distribution collapses when its rewards carry no signal.

The teacher alone (no student): 18 tasks, PTR observation, every task's "evaluation return"
drawn uniformly from [0, 0.3] at every step, the reward their sum. For each configuration and
seed it prints the first CMDP step at which the teacher put more than 95% of its probability on
one task (None: not within --steps). Used in docs/results.md to explain the PPO teacher's
seed-1 result.

    .venv/bin/python scripts/studies/teacher_collapse.py [--steps 40] [--seeds 5]
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

from tscl.experiments.spec import JobSpec
from tscl.rl.config import TeacherPPOConfig
from tscl.teachers import History, make_teacher

TASKS = tuple(f"task{i}" for i in range(18))


def first_collapse(config: TeacherPPOConfig, seed: int, steps: int) -> int | None:
    spec = JobSpec(teacher="ppo", observation="ptr", teacher_ppo=config, seed=seed)
    teacher = make_teacher(spec, TASKS)
    rewards = np.random.default_rng(seed)
    chosen: list[int] = []
    returns: list[np.ndarray] = []
    for step in range(steps):
        history = History(tuple(chosen), np.array(returns) if returns else np.zeros((0, 18)))
        choice = teacher.choose(history, np.random.default_rng([seed, step]))
        if choice.probabilities.max() > 0.95:
            return step
        chosen.append(choice.task_index)
        returns.append(rewards.uniform(0.0, 0.3, len(TASKS)))
        teacher.update(History(tuple(chosen), np.array(returns)), float(returns[-1].sum()))
    return None


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--steps", type=int, default=40)
    parser.add_argument("--seeds", type=int, default=5)
    args = parser.parse_args()
    thesis = TeacherPPOConfig()  # tab:teacherPPO
    configurations = {
        "tab:teacherPPO (Adam, learning rate 0.03, advantages normalised)": thesis,
        "the same without advantage normalisation": dataclasses.replace(
            thesis, normalize_advantage=False
        ),
        "learning rate 0.003": dataclasses.replace(thesis, learning_rate=0.003),
    }
    for name, config in configurations.items():
        found = [first_collapse(config, seed, args.steps) for seed in range(args.seeds)]
        print(f"{name}: first step > 95% on one task, seeds 0-{args.seeds - 1}: {found}")


if __name__ == "__main__":
    main()
