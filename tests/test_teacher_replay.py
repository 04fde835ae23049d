"""The steps table is a complete record of what a PPO teacher saw: replayed from a real job's
rows (scripts/studies/teacher_replay.py), a teacher rebuilt from the job's spec gives the
recorded distributions at every step, bit for bit; and the replay reports the torso's units."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from helpers import tscl

REPO = Path(__file__).resolve().parents[1]
GRID = """
[scale.tiny]
teacher_steps = 12
student_steps = 64
eval_episodes = 2
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 32
hidden_sizes = [16]

[experiment.learned]
teacher = "ppo"
observation = "lp"
reward = "progress"
tasks = ["Empty-5x5", "Empty-6x6", "DoorKey-5x5"]
seed = 1
teacher_ppo = { network = "per-task", discount = 0.0, value_normalization = true, learning_rate = 0.01 }
"""


@pytest.mark.slow
def test_a_replayed_teacher_gives_the_recorded_distributions_bit_for_bit(tmp_path):
    grid = tmp_path / "grid.toml"
    grid.write_text(GRID)
    results = tmp_path / "results"
    run = tscl("run", str(grid), "--scale", "tiny", "--results", str(results), "--jobs", "1")
    assert run.returncode == 0, run.stderr
    [job_id] = [p.name for p in (results / "jobs").iterdir()]
    script = REPO / "scripts" / "studies" / "teacher_replay.py"
    replay = subprocess.run([sys.executable, str(script), job_id, "--results", str(results)],
                            capture_output=True, text=True)  # fmt: skip
    assert replay.returncode == 0, replay.stderr
    rows = [line.split() for line in replay.stdout.splitlines()[2:]]
    assert [r[0] for r in rows] == ["4", "8", "12"], replay.stdout  # 3 updates of 4 steps
    assert all(float(r[1]) == 0.0 for r in rows), replay.stdout  # no step differs at all
    assert all(0.0 <= float(share) <= 1.0 for r in rows for share in r[2:5]), replay.stdout

    variant = subprocess.run([sys.executable, str(script), job_id, "--results", str(results),
                              "--variant", "shared_torso=false"], capture_output=True, text=True)  # fmt: skip
    assert variant.returncode == 0, variant.stderr
    assert "{'shared_torso': False}" in variant.stdout and "(variant)" in variant.stdout
