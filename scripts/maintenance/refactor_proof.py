"""Proof that a refactor changed no result: the ids of every job of experiments.toml at every
built-in scale, and the rows of a set of small jobs of every kind (each teacher, observation,
transfer, reward, teacher network, a task subset, a Gymnasium task set, a plugin teacher and a
plugin suite), as one digest per job, for the tree it runs from.

    PYTHONPATH=. .venv/bin/python scripts/maintenance/refactor_proof.py > after.json
    git worktree add /tmp/before OLD && (cd /tmp/before && PYTHONPATH=. \\
        /work/main/.venv/bin/python /work/main/scripts/maintenance/refactor_proof.py) > before.json
    diff before.json after.json && echo same

A job's digest is a hash of its rows (evals, steps, train, final) without the columns that
record when and where it ran. The grid runs with `tscl run` in a temporary folder (about 3
minutes on two cores).
"""

from __future__ import annotations

import hashlib
import json
import os
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import pyarrow.parquet as pq

ROOT = Path.cwd()  # the tree under test: its tscl, its experiments.toml and examples
GRID = """
[scale.proof]
teacher_steps = 3
student_steps = 64
eval_episodes = 2
final_eval_seeds = 1
student.unroll_length = 16
student.number_of_actors = 2
teacher_ppo.unroll_length = 2

[defaults]
tasks = ["Empty-5x5", "DoorKey-5x5", "Empty-6x6"]
seed = 1

[experiment.heuristics]
teacher = ["none", "uniform", "lp", "thompson", "window", "plr", "exp3", "exp3s", "learnability"]
transfer = ["policy", "reward", "both"]

[experiment.sequence]
teacher = "sequence"
teacher_params = {sequence = ["Empty-5x5", "DoorKey-5x5", "Empty-6x6"], switch_every = 1}

[experiment.observations]
teacher = "ppo"
observation = ["rh", "ptr", "lp", "alp", "ema", "fs-ema", "pca"]
teacher_params = {pca_components = 2, pca_rounds = 1}

[experiment.rewards]
teacher = "ppo"
reward = ["source", "target", "progress"]
target = "Empty-6x6"

[experiment.networks]
teacher = "ppo"
observation = "lp"
teacher_ppo.network = ["lstm", "per-task"]

[experiment.separate-torso]
teacher = "ppo"
observation = "ema"
alpha = 0.3
teacher_ppo.shared_torso = false
teacher_ppo.value_normalization = true
"""
OWN_SUITES = """
[scale.proof]
teacher_steps = 2
student_steps = 32
eval_episodes = 2
final_eval_seeds = 1
student.unroll_length = 16
student.number_of_actors = 2

[experiment.gymnasium]
suite = "gymnasium"
teacher = "lp"
tasks = [{name = "small", id = "MiniGrid-Empty-5x5-v0"}, {name = "doorkey", id = "MiniGrid-DoorKey-5x5-v0"}]

[experiment.plugin-teacher]
teacher = "weakest_task_teacher:WeakestTask"
tasks = ["Empty-5x5", "DoorKey-5x5"]

[experiment.plugin-suite]
suite = "corridor_suite:CorridorSuite"
teacher = "uniform"
"""
WHEN_AND_WHERE = ("wall", "time", "_at", "host", "seconds", "versions", "attempts", "pid")


def load_jobs(path: Path, scale: str) -> list:
    try:
        from tscl.experiments.parser import load_jobs as load
    except ImportError:  # the layout before the packages
        from tscl.dsl import load_jobs as load
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return load(path, scale)


def digest(job_dir: Path) -> str:
    found = hashlib.sha256()
    for table in ("evals", "steps", "train", "final"):
        path = job_dir / f"{table}.parquet"
        if not path.exists():
            continue
        rows = pq.read_table(path).to_pylist()
        for row in rows:
            kept = {k: v for k, v in row.items() if not any(w in k for w in WHEN_AND_WHERE)}
            found.update(json.dumps(kept, sort_keys=True, default=str).encode())
    return found.hexdigest()[:16]


def run_grid(text: str, folder: Path) -> dict[str, str]:
    grid = folder / "grid.toml"
    grid.write_text(text)
    results = folder / "results"
    env = {**os.environ, "PYTHONPATH": f"{ROOT}:{ROOT / 'examples'}"}
    subprocess.run(
        [sys.executable, "-m", "tscl", "run", str(grid), "--scale", "proof", "-r", str(results),
         "--yes", "--jobs", "2"],
        check=True, env=env, cwd=folder, stdout=subprocess.DEVNULL,
    )  # fmt: skip
    return {d.name: digest(d) for d in sorted((results / "jobs").iterdir())}


def main() -> None:
    sys.path[:0] = [str(ROOT), str(ROOT / "examples")]
    ids = {
        scale: sorted(j.job_id for j in load_jobs(ROOT / "experiments.toml", scale))
        for scale in ("smoke", "mini", "thesis")
    }
    with tempfile.TemporaryDirectory(prefix="tscl-proof-") as name:
        folder = Path(name)
        (folder / "a").mkdir()
        (folder / "b").mkdir()
        rows = {**run_grid(GRID, folder / "a"), **run_grid(OWN_SUITES, folder / "b")}
    json.dump({"ids": ids, "rows": rows}, sys.stdout, indent=1, sort_keys=True)
    print()


if __name__ == "__main__":
    main()
