"""Learning curve of Stable-Baselines3 PPO under the thesis's student settings, evaluated with
tscl's own evaluation protocol, beside tscl's curve for the same task (issue: published results,
"compare learning curves with SB3 under identical settings").

    python scripts/studies/sb3_curve.py --task DoorKey-6x6 --steps 3000000 --every 1024000 \
        --compare results/published --out sb3-doorkey-6x6.json

SB3 trains with scripts/studies/sb3_baseline.py's setup (the same padded 25x25x3 observation, 6 actions,
tab:studentGWPPO hyperparameters, the 1875-192-192 shared torso). Every `--every` steps its
weights are copied into tscl's MLP student network (the same architecture, parameter for
parameter) and evaluated by tscl.rl.evaluate.evaluate on the task with `--episodes` episodes
(tscl's protocol: each episode its own level and action stream, here from `--seed`), so the two
curves differ in training, not in how they are measured. `--compare` prints the tscl job's curve
from a store.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from tscl.envs.suite import get_suite
from tscl.rl.evaluate import evaluate


def tscl_curve(store: Path, task: str) -> list[tuple[int, float]]:
    from tscl.job.store import connect

    return (
        connect(store)
        .execute(
            "SELECT e.total_student_steps, e.mean_return FROM evals e JOIN jobs j USING (job_id) "
            "WHERE j.teacher = 'none' AND j.task = ? AND e.task = ? AND j.seed = 1 ORDER BY e.step",
            [task, task],
        )
        .fetchall()
    )


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--task", default="DoorKey-6x6")
    parser.add_argument("--steps", type=int, default=3_072_000)
    parser.add_argument("--every", type=int, default=1_024_000)
    parser.add_argument("--episodes", type=int, default=100)
    parser.add_argument("--seed", type=int, default=1)
    parser.add_argument("--compare", type=Path, help="a store holding the tscl job of the task")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    torch.set_num_threads(1)
    from sb3_baseline import make_sb3_ppo, to_tscl  # scripts/ is on the path as a script

    model = make_sb3_ppo(args.task, seed=args.seed)
    suite, points, start = get_suite("minigrid"), [], time.perf_counter()
    while model.num_timesteps < args.steps:
        model.learn(args.every, reset_num_timesteps=False)
        result = evaluate(to_tscl(model.policy), suite, (args.task,), args.episodes, seed=args.seed)
        points.append((model.num_timesteps, result[0].mean_return))
        print(f"SB3 {args.task} {model.num_timesteps:>9} steps: mean return {result[0].mean_return:.3f}"
              f"  ({time.perf_counter() - start:.0f} s)", flush=True)  # fmt: skip
    ours = tscl_curve(args.compare, args.task) if args.compare else []
    for steps, value in ours:
        if steps <= args.steps:
            print(f"tscl {args.task} {steps:>9} steps: mean return {value:.3f}")
    if args.out:
        args.out.write_text(json.dumps({"task": args.task, "sb3": points, "tscl": ours}, indent=1))


if __name__ == "__main__":
    main()
