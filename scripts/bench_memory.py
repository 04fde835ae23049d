"""Peak resident memory of the heavy parts of a job, each measured in a fresh process.

- football: one PPO minibatch (5,120 samples, tab:FixedHyperparameters) of the gfootball CNN,
  with the full rollout buffer of 40 actors x 512 steps of stacked Super Mini Map frames held in
  memory, for several `student.micro_batch` values (0 = the whole minibatch at once);
- minigrid: one thesis-scale CMDP step (training 10,240 steps, evaluation 100 x 18) of the MLP
  and of the appendix CNN student.

    .venv/bin/python scripts/bench_memory.py [--micro-batches 0 256 128] [--skip-minigrid]

The football engine's own server process (about 2.8 GB for 40 environments, measured before)
is not included: the numbers are the job's worker process.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys

_FOOTBALL = """
import json, resource, sys, time, numpy as np, torch
torch.set_num_threads(1)
from tscl.envs import get_suite
from tscl.rl.ppo import Batch, _minibatch_losses
from tscl.rl.student import make_student, suite_student_config
micro = int(sys.argv[1])
suite = get_suite("football")
config = suite_student_config(suite, micro_batch=micro)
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
from tscl import curriculum
from tscl.rl.config import StudentConfig
from tscl.spec import JobSpec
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


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--micro-batches", type=int, nargs="*", default=[0, 256, 128])
    parser.add_argument("--skip-minigrid", action="store_true")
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


if __name__ == "__main__":
    main()
