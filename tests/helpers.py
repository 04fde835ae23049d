"""Shared by the end-to-end tests: a small grid and a way to run the real `tscl` command."""

from __future__ import annotations

import contextlib
import importlib.util
import os
import signal
import subprocess
import sys
from pathlib import Path

import duckdb

from tscl.foundation.fault_injection import FAULT_VARIABLE, KEEP_CHECKPOINT_VARIABLE

__all__ = ["FAULT_VARIABLE", "KEEP_CHECKPOINT_VARIABLE"]

ROOT = Path(__file__).resolve().parent.parent


def load_script(name: str):
    """scripts/maintenance/NAME.py as a module (the scripts are files, not a package)."""
    spec = importlib.util.spec_from_file_location(
        name, ROOT / "scripts" / "maintenance" / f"{name}.py"
    )
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


# Two real single-task jobs, each a few CMDP steps of real MiniGrid training and evaluation.
SMALL_GRID = """
[scale.tiny]
teacher_steps = {steps}
student_steps = 128
eval_episodes = 1
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 64
hidden_sizes = [64]

[experiment.small]
teacher = "none"
task = ["Empty-5x5", "DoorKey-5x5"]
seed = {seeds}
{evaluated}"""
# two tasks, not all 18: a job of this grid takes 3 s instead of 9
TWO_TASKS = """tasks = ["Empty-5x5", "DoorKey-5x5"]
eval_tasks = ["Empty-5x5", "DoorKey-5x5"]
"""


# A PPO-teacher job over two tasks whose teacher updates every 2 CMDP steps, so a job killed
# after step 2 has a teacher that has learned (weights, optimizer moments, update count).
PPO_EXPERIMENT = """
[experiment.curriculum]
teacher = "ppo"
observation = "ptr"
tasks = ["Empty-5x5", "DoorKey-5x5"]
eval_tasks = ["Empty-5x5", "DoorKey-5x5"]
seed = 1
[experiment.curriculum.teacher_ppo]
unroll_length = 2
"""


def write_grid(
    folder: Path, steps: int = 3, seeds: str = "[1]", ppo: bool = False, every_task: bool = False
) -> Path:
    """The small grid (two single-task jobs), and with `ppo` the PPO-teacher job as well; each
    job evaluates Empty-5x5 and DoorKey-5x5 only, or with `every_task` all 18 tasks (the
    built-in default: what a test of the cost of a thesis-budget job needs)."""
    path = folder / "experiments.toml"
    evaluated = "" if every_task else TWO_TASKS
    text = SMALL_GRID.format(steps=steps, seeds=seeds, evaluated=evaluated)
    path.write_text(text + (PPO_EXPERIMENT if ppo else ""))
    return path


def tscl(*args: str, env: dict[str, str] | None = None, **kwargs) -> subprocess.CompletedProcess:
    """`tscl ARGS`, waited for; `env`: variables added to this process's environment."""
    return subprocess.run(
        [sys.executable, "-m", "tscl", *args], capture_output=True, text=True,
        env={**os.environ, "COLUMNS": "200", **(env or {})}, **kwargs,
    )  # fmt: skip


def tscl_background(*args: str, log: Path, env: dict[str, str] | None = None) -> subprocess.Popen:
    """`tscl ARGS` in the background, in a session of its own (see `kill_session`)."""
    handle = open(log, "w")  # noqa: SIM115  (closed by the process's end)
    return subprocess.Popen(
        [sys.executable, "-m", "tscl", *args],
        stdout=handle,
        stderr=subprocess.STDOUT,
        start_new_session=True,
        env={**os.environ, **(env or {})},
    )


def session_processes(session: int) -> list[int]:
    """The pids still alive (not zombies) in a session, e.g. one `tscl_background` started."""
    found = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (FileNotFoundError, ProcessLookupError):
            continue
        if fields[0] != "Z" and int(fields[3]) == session:
            found.append(int(stat.parent.name))
    return found


def kill_session(process: subprocess.Popen) -> None:
    """Kill whatever the process left behind in its session (e.g. Ray's agents after its driver
    was killed), so a test leaves no processes running."""
    with contextlib.suppress(ProcessLookupError):
        os.killpg(process.pid, signal.SIGKILL)


# Columns that legitimately differ between two runs of the same job: when and where it ran, and
# how many attempts it took (docs/store.md, "jobs").
TIMING_COLUMNS = {"started_at", "finished_at", "wall_s", "attempts", "host"}


def all_rows(results: Path) -> dict[str, list[tuple]]:
    """Every row of every table, sorted, timing columns left out."""
    from tscl.job.store import connect

    connection: duckdb.DuckDBPyConnection = connect(results)
    rows = {}
    for table in ("jobs", "steps", "evals", "train", "final"):
        columns = [d[0] for d in connection.execute(f"SELECT * FROM {table} LIMIT 0").description]
        keep = ", ".join(c for c in columns if c not in TIMING_COLUMNS)
        rows[table] = connection.execute(f"SELECT {keep} FROM {table} ORDER BY ALL").fetchall()
    return rows


def straight_run(
    folder: Path, steps: int, ppo: bool = False, changes: Path | None = None
) -> tuple[Path, dict[str, list[tuple]]]:
    """Write the small grid with `steps` CMDP steps, run it uninterrupted with the local
    executor, and return (the grid file, all its rows): the reference a crash test compares to.
    Finished jobs keep their full checkpoints here (`final_states`). `changes`: a file for the
    change hook's log of every job's filesystem changes (tscl/foundation/fault_injection.py)."""
    grid = write_grid(folder, steps=steps, ppo=ppo)
    logged = {FAULT_VARIABLE: f"at=change log={changes}"} if changes else {}
    done = tscl(
        "run", str(grid), "--scale", "tiny", "-r", str(folder / "results"), "--jobs", "2",
        env={KEEP_CHECKPOINT_VARIABLE: "1", **logged},
    )  # fmt: skip
    assert done.returncode == 0, done.stderr
    return grid, all_rows(folder / "results")


def final_states(results: Path) -> dict[str, dict]:
    """Per job: its final checkpoint (student weights and optimizer, teacher state, history,
    v_prev) and its saved final models; needs the run to have kept checkpoints."""
    import torch

    from tscl.job.store import job_dirs

    return {
        d.name: {
            name: torch.load(d / name, weights_only=False)
            for name in ("checkpoint.pt", "final_student.pt")
        }
        for d in job_dirs(results)
    }


def assert_same_state(a, b, where: str = "") -> None:
    """Equal bit for bit, recursively: tensors and arrays element by element (NaN = NaN)."""
    import numpy as np
    import torch

    assert type(a) is type(b), where
    if isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for key in a:
            assert_same_state(a[key], b[key], f"{where}/{key}")
    elif isinstance(a, list | tuple):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b, strict=True)):
            assert_same_state(x, y, f"{where}[{k}]")
    elif isinstance(a, torch.Tensor):
        assert a.dtype == b.dtype and a.shape == b.shape, where
        if a.is_floating_point():
            assert torch.equal(a.isnan(), b.isnan()), where
            a, b = a.nan_to_num(), b.nan_to_num()
        assert torch.equal(a, b), where
    elif isinstance(a, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    elif isinstance(a, float) and a != a:
        assert b != b, where
    else:
        assert a == b, where


def replay_alone(
    model, suite, task: str, level_seed: int, action_seed: int, greedy: bool = False
) -> tuple[float, int]:
    """One evaluation episode by hand, from the definition (tscl/rl/evaluate.py), with the
    model's plain forward pass: level `level_seed`; at step t the action is the first a with
    u_t < cdf(a) of softmax(logits), u_t the t-th uniform of the episode's own stream
    numpy_generator(action_seed), or (`greedy`) the first a of the largest logit. Returns
    (return, steps)."""
    import numpy as np
    import torch

    from tscl.foundation.seeding import numpy_generator

    env = suite.make_vec([task], [level_seed])
    uniforms = numpy_generator(action_seed).random(suite.max_steps(task))
    obs, total, t = env.reset(), 0.0, 0
    try:
        while True:
            with torch.no_grad():
                logits = model(torch.from_numpy(obs))[0][0].double()
            cdf = torch.cumsum(torch.softmax(logits, 0), 0).numpy()
            if greedy:
                action = int(np.argmax(logits.numpy()))
            else:
                action = min(int(np.searchsorted(cdf, uniforms[t], side="right")), len(cdf) - 1)
            obs, reward, term, trunc = env.step(np.array([action]))
            total += float(reward[0])
            t += 1
            if term[0] or trunc[0]:
                return total, t
    finally:
        env.close()


def install_entry_points(folder: Path, package: str, entry_points: str) -> None:
    """What `pip install` leaves for a package declaring entry points: a .dist-info folder with
    entry_points.txt (`entry_points`, its text), found on sys.path (`folder`) by
    importlib.metadata."""
    info = folder / f"{package}-1.0.dist-info"
    info.mkdir()
    (info / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {package}\nVersion: 1.0\n")
    (info / "entry_points.txt").write_text(entry_points)


def patience() -> float:
    """How many times longer than on an idle machine a wall-clock bound may take now: the load
    per usable CPU, at least 1 (2 beside two busy loops on 2 cores, 10 at load 20). The tests'
    waits and time bounds are multiplied by it, so that a busy laptop's `make test` waits
    longer instead of failing, while an idle machine keeps the bounds as written."""
    from tscl.foundation.cpus import usable_cpus

    return max(1.0, os.getloadavg()[0] / usable_cpus())


def wait_for(condition, timeout: float = 120.0, what: str = "the condition") -> None:
    """Poll `condition` until true; fails after `timeout` s times `patience()`."""
    import time

    limit = timeout * patience()
    deadline = time.monotonic() + limit
    while not condition():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {limit:.0f} s waiting for {what}")
        time.sleep(0.05)


def ray_args(grid: Path, results: Path) -> tuple[str, ...]:
    """`tscl run` of the small grid on a local Ray cluster of 2 CPUs."""
    return ("run", str(grid), "--scale", "tiny", "-r", str(results), "--executor", "ray",
            "--jobs", "2")  # fmt: skip


def write_curve_job(root, job, steps: int, value, probabilities, student_steps: int = 100) -> None:
    """SYNTHETIC rows of a done curriculum job, through the real store API: after CMDP step t
    (of `steps`, each `student_steps` long) every task's mean return is value(t) and the
    teacher's distribution over the 18 MiniGrid tasks probabilities(t), its reward 18 x value(t)."""
    import numpy as np

    from tscl.job.rows import JobRowBuilder
    from tscl.job.store import JobStore
    from tscl.reports.tables import TASKS

    store = JobStore(root, job.job_id)
    for step in range(steps):
        returned, chosen = value(step), np.asarray(probabilities(step), dtype=float)
        done = student_steps * (step + 1)
        store.write_part("evals", step, [
            {"job_id": job.job_id, "step": step, "total_student_steps": done, "task": task,
             "mean_return": returned, "std_return": 0.0, "episodes": 5, "solved": returned > 0}
            for task in TASKS
        ])  # fmt: skip
        store.write_part("steps", step, [
            {"job_id": job.job_id, "step": step, "task": TASKS[step], "task_index": step,
             "teacher_reward": 18 * returned, "teacher_observation": [],
             "action_probabilities": chosen.tolist(), "total_student_steps": done,
             "teacher_entropy": float(-(chosen * np.log(chosen)).sum()),
             "teacher_max_probability": float(chosen.max()), "teacher_value": None,
             "teacher_approx_kl": None, "teacher_clip_fraction": None}
        ])  # fmt: skip
    store.compact()
    store.write_job_row(JobRowBuilder(job.spec, job.experiments, None).make("done", steps))
