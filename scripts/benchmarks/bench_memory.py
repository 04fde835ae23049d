"""Peak resident memory of the heavy parts of a job, each measured in a fresh process.

- football: one PPO minibatch (5,120 samples, tab:FixedHyperparameters) of the gfootball CNN,
  with the full rollout buffer of 40 actors x 512 steps of stacked Super Mini Map frames held in
  memory, for several `student.micro_batch` values (0 = the whole minibatch at once);
- minigrid: one thesis-scale CMDP step (training 10,240 steps, evaluation 100 x 18) of the MLP
  and of the appendix CNN student;
- with --football-job: a whole football job of one CMDP step at tab:FixedHyperparameters
  (40 actors x 512, one PPO update of 20,480 steps, the football default micro_batch = 128),
  then an evaluation of 8 episodes per scenario (two shards of 40 live engines, as at the
  thesis's scale), episodes cut at 200 frames so that it takes minutes, not hours (the rollout
  buffer and the engines are the same size for any episode length), run by `tscl run` exactly
  as a user runs it: `--football-job one` gives the job one core (one evaluation process, as
  under `tscl run --jobs N` with N the machine's cores), `--football-job all` every core of
  the machine (`--jobs 1`: one evaluation shard per core, each with its own engines). Its
  process tree (the `tscl run` coordinator, the job's worker, the engine's server processes) is
  sampled twice a second; the peak of the summed proportional set size (PSS: shared pages
  counted once) is the job's memory, and each process's own peak RSS is shown beside it.

    .venv/bin/python scripts/benchmarks/bench_memory.py [--micro-batches 0 256 128] [--skip-minigrid]
        [--football-job {one,all}] [--memory-gb 0 8 ...]

Without --football-job the numbers are the worker process alone, not the football engine's
server process.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

_FOOTBALL = """
import json, resource, sys, time, numpy as np, torch
torch.set_num_threads(1)
from tscl.envs import get_suite
from tscl.rl.ppo import Batch, _minibatch_losses
from tscl.experiments.spec import suite_student
from tscl.rl.student import make_student
micro = int(sys.argv[1])
suite = get_suite("football")
config = suite_student(suite.name, micro_batch=micro)
student = make_student(suite, config, torch.Generator().manual_seed(0))
n, size = config.batch_size, int(np.prod(suite.obs_shape))
rng = np.random.default_rng(0)
frames = np.empty((n, size), dtype=np.uint8)
for start in range(0, n, 512):  # in chunks: no temporary larger than the buffer itself
    frames[start : start + 512] = rng.integers(0, 2, (len(frames[start : start + 512]), size), dtype=np.uint8) * 255
obs = torch.from_numpy(frames)
batch = Batch(obs, torch.zeros(n, dtype=torch.int64), torch.full((n,), -2.9), torch.zeros(n),
              torch.randn(n), torch.randn(n))
idx = torch.arange(config.minibatch_size)
start = time.perf_counter()
_minibatch_losses(student.model, batch, idx, batch.advantages[idx], config)
seconds = time.perf_counter() - start
print(json.dumps({"peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20,
                  "seconds": seconds}))
"""

_MINIGRID = """
import json, resource, sys, torch
torch.set_num_threads(1)
from tscl.job import loop as curriculum
from tscl.rl.config import StudentConfig
from tscl.experiments.spec import JobSpec
spec = JobSpec(teacher="uniform", teacher_steps=1, student=StudentConfig(network=sys.argv[1]),
               final_eval_seeds=0)
for _ in curriculum.run(spec):
    pass
print(json.dumps({"peak_gb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2**20}))
"""


def measure(code: str, *args: str) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", code, *args], capture_output=True, text=True, check=True
    )
    return json.loads(done.stdout.strip().splitlines()[-1])


_FOOTBALL_JOB = """
[scale.memory]
teacher_steps = 1
student_steps = 10000     # one PPO update of 40 x 512 = 20,480 steps, as at the thesis's scale
eval_episodes = 8         # 88 episodes: two shards of 40 live engines, as at the thesis's scale
final_eval_seeds = 0
episode_limit = 200       # frames: short games, the same buffers (memory does not grow with them)

[experiment.memory]
suite = "football"
teacher = "uniform"
"""


def _children(pid: int) -> list[int]:
    found = []
    for task in Path(f"/proc/{pid}/task").glob("*/children"):
        found += [int(child) for child in task.read_text().split()]
    return found


def _tree(pid: int) -> list[int]:
    pids, queue = [], [pid]
    while queue:
        current = queue.pop()
        pids.append(current)
        with contextlib.suppress(OSError):  # ended between the listing and the read
            queue += _children(current)
    return pids


def _memory_kb(pid: int) -> tuple[int, int, str]:
    """(RSS, PSS) in kB and the command line of `pid`, from /proc (Linux)."""
    rollup = Path(f"/proc/{pid}/smaps_rollup").read_text().splitlines()
    fields = {line.split()[0]: int(line.split()[1]) for line in rollup[1:] if line.split()}
    command = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ").decode()[:60]
    return fields.get("Rss:", 0), fields.get("Pss:", 0), command


def football_job(cores: str, memory_gb: float = 0.0) -> None:
    """One whole football job through `tscl run`, its process tree sampled for memory; on one
    core ("one") or on every core of the machine ("all"); `memory_gb` > 0 declares the job's
    memory (`resources.memory_gb`), which caps its evaluation processes."""
    workers = str(os.cpu_count() or 1) if cores == "one" else "1"
    declared = f"resources = {{ memory_gb = {memory_gb} }}\n" if memory_gb > 0 else ""
    with tempfile.TemporaryDirectory() as folder:
        grid = Path(folder) / "experiments.toml"
        grid.write_text(_FOOTBALL_JOB + declared)
        from tscl.executors.local import eval_processes
        from tscl.experiments.parser import load_jobs

        (planned,) = load_jobs(grid, "memory")
        processes = eval_processes(planned, int(workers))  # what `tscl run` will give it
        command = [
            sys.executable, "-m", "tscl", "run", str(grid), "--scale", "memory", "--yes",
            "--results", str(Path(folder) / "results"), "--jobs", workers,
        ]  # fmt: skip
        start = time.perf_counter()
        job = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
        peak_pss, peak_rss = 0, {}
        while job.poll() is None:
            total = 0
            for pid in _tree(job.pid):
                try:
                    rss, pss, name = _memory_kb(pid)
                except OSError:
                    continue
                total += pss
                peak_rss[pid] = max(peak_rss.get(pid, (0, name))[0], rss), name
            peak_pss = max(peak_pss, total)
            time.sleep(0.5)
        seconds = time.perf_counter() - start
        if job.returncode != 0:
            logs = "".join(p.read_text() for p in Path(folder).glob("results/jobs/*/log.txt"))
            raise SystemExit(f"the football job failed:\n{job.stderr.read().decode()}\n{logs}")
    limit = f", resources.memory_gb = {memory_gb}" if memory_gb > 0 else ""
    print(
        f"football job, one CMDP step at tab:FixedHyperparameters, {cores} core(s){limit}, "
        f"{processes} evaluation process(es) ({seconds:.0f} s): "
        f"peak {peak_pss / 2**20:.2f} GB in all (summed PSS of its processes)"
    )
    for rss, name in sorted(peak_rss.values(), reverse=True):
        if rss > 50 * 2**10:
            print(f"  {rss / 2**20:5.2f} GB peak RSS  {name}")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--micro-batches", type=int, nargs="*", default=[0, 256, 128])
    parser.add_argument("--skip-minigrid", action="store_true")
    parser.add_argument(
        "--football-job",
        choices=("one", "all"),
        help="a whole football job too, on one core or all",
    )
    parser.add_argument(
        "--memory-gb",
        type=float,
        nargs="*",
        default=[0.0],
        help="with --football-job: the job's declared memory, one job per value (0: none)",
    )
    args = parser.parse_args()
    print("peak resident memory of the worker process (GB = 2**30 bytes)")
    for micro in args.micro_batches:
        found = measure(_FOOTBALL, str(micro))
        print(
            f"football PPO minibatch of 5,120, micro_batch {micro:4}: {found['peak_gb']:5.2f} GB "
            f"({found['seconds']:.0f} s forward and backward)",
            flush=True,
        )
    if not args.skip_minigrid:
        for network in ("mlp", "cnn"):
            found = measure(_MINIGRID, network)
            print(f"minigrid thesis-scale CMDP step, {network} student: {found['peak_gb']:5.2f} GB")
    if args.football_job:
        for memory_gb in args.memory_gb:
            football_job(args.football_job, memory_gb)


if __name__ == "__main__":
    main()
