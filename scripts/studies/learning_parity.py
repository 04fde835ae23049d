"""Learning parity: tscl's student beside Stable-Baselines3's PPO, the reference learner, with
the same network, observation, hyperparameters and seeds, both evaluated by tscl's own
evaluation (the same levels and action streams at every point). A standing check for anyone
who changes the PPO code (docs/ppo.md has its last table).

    pip install -e ".[reference]"
    .venv/bin/python scripts/studies/learning_parity.py --jobs 2                 # 64 runs, resumable
    .venv/bin/python scripts/studies/learning_parity.py --learners sb3-no-bootstrap --tasks DoorKey-5x5
    .venv/bin/python scripts/studies/learning_parity.py --summary --figure docs/figures/learning_parity.png

Each run trains one learner on one task alone for the task's budget, evaluating every 10,240
steps (`--episodes` episodes); its score is the mean of its last three evaluations. Per task
the summary gives each learner's mean score and the probability that a tscl run beats an SB3
run, P(tscl > SB3), with its 95% bootstrap interval over the seeds (tscl.reports.statistics, the
statistic of `tscl report --compare-columns`). The target: every interval contains 0.5 or lies
above it.

Learners: `tscl` (tscl.job.loop.learning_curve, the "None" job's fold),
`tscl-halved-value-loss` (the same with c1 / 2: algorithm version 2's update, docs/ppo.md), `sb3`
(scripts/studies/sb3_baseline.py) and `sb3-no-bootstrap` (SB3 with truncations as terminations, as
tscl treats them). Settings (`--settings fast`, the default): 8 actors x 128 steps, 4 epochs,
4 minibatches, learning rate 1e-3, discount 0.99, the rest tab:studentGWPPO, so that DoorKey
learns in minutes; `--settings thesis` is tab:studentGWPPO itself (40 x 256, 2 epochs, 1
minibatch, 3e-4, 0.999) and learns far slower. Each finished run is a JSON file under
`--out`; running again skips them, so an interrupted sweep continues where it stopped.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from multiprocessing import get_context
from pathlib import Path

import numpy as np

from tscl.foundation.lifetime import exit_with_parent
from tscl.rl.config import StudentConfig

LEARNERS = ("tscl", "tscl-halved-value-loss", "sb3", "sb3-no-bootstrap")
# environment steps per task: each learns visibly within its budget at the fast settings
BUDGETS = {
    "Empty-5x5": 51_200,
    "DoorKey-5x5": 153_600,
    "DoorKey-6x6": 307_200,
    "FourRooms": 307_200,
}
INTERVAL = 10_240  # steps between evaluations: 10 rollouts of 8 x 128
LAST = 3  # a run's score: the mean of its last LAST evaluations
SETTINGS = {
    "fast": StudentConfig(
        number_of_actors=8, unroll_length=128, epochs=4, minibatches=4, learning_rate=1e-3,
        discount=0.99,
    ),
    "thesis": StudentConfig(),
}  # fmt: skip


def run_file(out: Path, settings: str, learner: str, task: str, seed: int) -> Path:
    return out / settings / learner / task / f"seed-{seed}.json"


def train(learner: str, task: str, seed: int, steps: int, settings: str, episodes: int) -> dict:
    """One run: its curve [(environment steps, mean evaluation return)] and its wall time."""
    import torch

    torch.set_num_threads(1)
    config, start = SETTINGS[settings], time.perf_counter()
    if learner.startswith("tscl"):
        from tscl.experiments.spec import JobSpec
        from tscl.job.loop import learning_curve

        if learner == "tscl-halved-value-loss":
            config = dataclasses.replace(
                config, value_loss_coefficient=config.value_loss_coefficient / 2
            )
        curve = [
            (p.total_student_steps, p.evals[0].mean_return)
            for p in learning_curve(task, steps, INTERVAL, eval_episodes=episodes, seed=seed,
                                    student=JobSpec(student=config), tasks=[task])
        ]  # fmt: skip
    else:
        from sb3_baseline import make_sb3_ppo, to_tscl

        from tscl.envs.suite import get_suite
        from tscl.experiments.spec import JobSpec
        from tscl.job.loop import eval_seed
        from tscl.rl.evaluate import evaluate

        model = make_sb3_ppo(task, seed, config, bootstrap_truncation=learner == "sb3")
        suite, curve = get_suite("minigrid"), []
        for point in range(max(1, steps // INTERVAL)):
            model.learn(INTERVAL, reset_num_timesteps=False)
            # the evaluation seed of the tscl job's same point: the same levels and actions
            (result,) = evaluate(to_tscl(model.policy, config), suite, (task,), episodes,
                                 eval_seed(JobSpec(seed=seed), point))  # fmt: skip
            curve.append((model.num_timesteps, result.mean_return))
    return {
        "learner": learner, "task": task, "seed": seed, "settings": settings,
        "config": dataclasses.asdict(config), "episodes": episodes, "curve": curve,
        "wall_s": time.perf_counter() - start,
    }  # fmt: skip


def _work(args: tuple) -> tuple[Path, dict]:
    path, *rest = args
    return path, train(*rest)


def score(record: dict) -> float:
    return float(np.mean([value for _, value in record["curve"][-LAST:]]))


def load(out: Path, settings: str) -> dict[tuple[str, str], list[dict]]:
    """{(learner, task): the finished runs' records, by seed}."""
    runs: dict[tuple[str, str], list[dict]] = {}
    for path in sorted((out / settings).glob("*/*/seed-*.json")):
        record = json.loads(path.read_text())
        runs.setdefault((record["learner"], record["task"]), []).append(record)
    return runs


# the comparisons of the summary: the target, then what each variant is measured to be worth
COMPARISONS = (("tscl", "sb3"), ("tscl", "tscl-halved-value-loss"), ("sb3", "sb3-no-bootstrap"))


def summary(runs: dict[tuple[str, str], list[dict]], tasks: list[str]) -> str:
    from tscl.reports.statistics import probability_of_improvement

    learners = [name for name in LEARNERS if any(key[0] == name for key in runs)]
    pairs = [(x, y) for x, y in COMPARISONS if x in learners and y in learners]
    head = ["task", *(f"{name} (seeds)" for name in learners),
            *(f"P({x} > {y}) [95% CI]" for x, y in pairs), "target"]  # fmt: skip
    lines = ["| " + " | ".join(head) + " |", "|" + " --- |" * len(head)]
    for task in tasks:
        scores = {name: [score(r) for r in runs.get((name, task), [])] for name in learners}
        cells = [
            f"{np.mean(s):.2f} ({len(s)})" if s else "-" for s in (scores[n] for n in learners)
        ]
        verdict = "-"
        for x, y in pairs:
            if not (scores[x] and scores[y]):
                cells.append("-")
                continue
            found = probability_of_improvement({task: scores[x]}, {task: scores[y]})
            cells.append(f"{found.value:.2f} [{found.low:.2f}, {found.high:.2f}]")
            if (x, y) == ("tscl", "sb3"):
                verdict = "met" if found.high >= 0.5 else "**not met**"
        lines.append("| " + " | ".join([task, *cells, verdict]) + " |")
    return "\n".join(lines)


def figure(runs: dict[tuple[str, str], list[dict]], tasks: list[str], path: Path) -> None:
    import matplotlib.pyplot as plt

    fig = draw(runs, tasks)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    print(f"wrote {path}")


def draw(runs: dict[tuple[str, str], list[dict]], tasks: list[str]):
    """A panel per task: each learner's mean curve over its seeds with a min-max band."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FuncFormatter, MaxNLocator

    from tscl.reports.style import REFERENCE_ZORDER, series_style, shared_legend

    fig, axes = plt.subplots(1, len(tasks), figsize=(4 * len(tasks), 3.8), squeeze=False,
                             layout="constrained")  # fmt: skip
    for ax, task in zip(axes[0], tasks, strict=True):
        for index, name in enumerate(LEARNERS):  # a learner looks alike in every panel
            records = runs.get((name, task))
            if not records:
                continue
            style = series_style(index, len(LEARNERS))
            steps = np.array([s for s, _ in records[0]["curve"]])
            values = np.array([[v for _, v in r["curve"]] for r in records])
            # the seed count goes in the title: in the label it made one learner two entries
            ax.plot(steps, values.mean(0), label=name, **style)
            ax.fill_between(steps, values.min(0), values.max(0), alpha=0.12, linewidth=0,
                            color=style["color"], zorder=REFERENCE_ZORDER)  # fmt: skip
        counts = sorted({len(runs[(n, task)]) for n in LEARNERS if runs.get((n, task))})
        ax.set_title(f"{task} ({'/'.join(map(str, counts))} seeds)" if counts else task)
        ax.set_xlabel("environment steps")
        ax.xaxis.set_major_locator(MaxNLocator(4))
        ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x / 1000:g}k"))
        ax.set_ylim(-0.02, 1.0)
    axes[0][0].set_ylabel("mean evaluation return")
    shared_legend(fig, list(axes[0]))
    fig.suptitle("tscl vs Stable-Baselines3 PPO: mean over seeds, band min to max", fontsize=10)
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--tasks", nargs="+", default=list(BUDGETS), choices=list(BUDGETS))
    parser.add_argument("--learners", nargs="+", default=["tscl", "sb3"], choices=LEARNERS)
    parser.add_argument("--seeds", type=int, default=8, help="seeds 1..N (default 8)")
    parser.add_argument("--settings", default="fast", choices=list(SETTINGS))
    parser.add_argument("--episodes", type=int, default=50, help="per evaluation (default 50)")
    parser.add_argument("--jobs", type=int, default=1, help="runs at once, one core each")
    parser.add_argument("--out", type=Path, default=Path("results/parity"))
    parser.add_argument("--summary", action="store_true", help="only summarise finished runs")
    parser.add_argument("--figure", type=Path, help="also draw the curves into this PNG")
    args = parser.parse_args()
    sys.path.insert(0, str(Path(__file__).resolve().parent))  # sb3_baseline, in the workers too

    todo = [
        (run_file(args.out, args.settings, learner, task, seed), learner, task, seed,
         BUDGETS[task], args.settings, args.episodes)
        for task in args.tasks for learner in args.learners for seed in range(1, args.seeds + 1)
    ]  # fmt: skip
    todo = [] if args.summary else [item for item in todo if not item[0].exists()]
    if todo:
        steps = sum(item[4] for item in todo)
        print(f"{len(todo)} runs to train ({steps:,} environment steps) on {args.jobs} "
              f"process(es); finished runs go to {args.out}/{args.settings}", flush=True)  # fmt: skip
    from tscl.foundation.atomic import atomic_write_bytes

    try:
        with ProcessPoolExecutor(
            args.jobs, get_context("spawn"), exit_with_parent, (os.getpid(),)
        ) as pool:
            futures = [pool.submit(_work, item) for item in todo]
            for done, future in enumerate(as_completed(futures), 1):
                path, record = future.result()
                path.parent.mkdir(parents=True, exist_ok=True)
                atomic_write_bytes(path, json.dumps(record, indent=1).encode())
                print(f"[{done}/{len(todo)}] {record['learner']} {record['task']} seed "
                      f"{record['seed']}: score {score(record):.3f} ({record['wall_s']:.0f} s)",
                      flush=True)  # fmt: skip
    except KeyboardInterrupt:
        print("stopped; finished runs are kept: run the same command again to continue")
        raise SystemExit(130) from None
    runs = load(args.out, args.settings)
    print(f"\nsettings {args.settings}: {SETTINGS[args.settings]}\n")
    print(summary(runs, args.tasks))
    if args.figure:
        figure(runs, args.tasks, args.figure)


if __name__ == "__main__":
    main()
