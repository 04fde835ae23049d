"""Replay a finished PPO-teacher job's teacher from its rows, and look inside its network.

The steps table keeps, per CMDP step, the teacher's observation, the task it chose and the
reward it got. Fed to a teacher rebuilt from the job's spec, in the same order, they give back
the teacher's network step by step; the script first checks that the rebuilt teacher gives
the recorded distributions (largest difference printed), then prints, at a few steps, the
share of the torso's ReLUs that are on for the inputs seen so far and the spread of the task
scores (largest minus smallest logit). A torso whose units have all switched off scores every
task the same: the distribution is uniform and no update can change it (docs/teachers.md,
"A learned teacher that stopped learning").

    .venv/bin/python scripts/studies/teacher_replay.py f1a9835e53a56528 --results results/published
    .venv/bin/python scripts/studies/teacher_replay.py f1a9835e53a56528 --variant shared_torso=false

`--variant KEY=VALUE` (teacher_ppo keys, values as in TOML; repeatable) replays the same recorded steps through a
teacher built with those changes. That replay is off-policy: the variant's own choices would
have differed, and with them the student and the rewards, so only what happens to its network
under the recorded stream is shown, not what it would have scored.

Only the per-task and MLP networks (not the LSTM). The exact replay needs one thread in every
BLAS library from the import on, as tscl's workers have (tscl/executors/local.py): with more
threads torch picks other kernels and the numbers drift by about 1e-8 per update.
"""

from __future__ import annotations

import os

for _variable in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ[_variable] = "1"  # before torch is imported (see the docstring)

import argparse  # noqa: E402
import dataclasses  # noqa: E402
import json  # noqa: E402
import tomllib  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

from tscl.experiments.spec import JobSpec  # noqa: E402
from tscl.job.loop import resolve  # noqa: E402
from tscl.job.store import JobStore  # noqa: E402
from tscl.teachers.registry import make_teacher  # noqa: E402

SHOWN = (4, 8, 16, 32, 64, 100, 200, 300, 500, 1000)  # after this many steps


def _active_share(model: torch.nn.Module, inputs: np.ndarray) -> list[float]:
    """Per ReLU layer of the torso, the share of units on, over `inputs` (one row per input
    of the torso: one per task and step for the per-task network)."""
    width = model.features_per_task if hasattr(model, "features_per_task") else inputs.shape[-1]
    x = torch.as_tensor(inputs, dtype=torch.float32).reshape(-1, width)
    shares = []
    with torch.no_grad():
        for layer in model.torso:
            x = layer(x)
            if isinstance(layer, torch.nn.ReLU):
                shares.append(float((x > 0).float().mean()))
    return shares


def replay(spec: JobSpec, rows: list[dict], check: bool) -> None:
    teacher = make_teacher(spec, resolve(spec).teacher_tasks)
    worst = 0.0
    print("steps  max |p - recorded|  ReLUs on per layer (inputs so far)  logit spread")
    for i, row in enumerate(rows):
        observation = np.asarray(row["teacher_observation"], dtype=float)
        inputs = teacher._input(observation)
        with torch.no_grad():
            logits, value = teacher.model(inputs[None])
        log_probs = torch.log_softmax(logits[0], -1)
        probabilities = log_probs.double().exp().numpy()
        probabilities /= probabilities.sum()
        if check:
            recorded = np.asarray(row["action_probabilities"], dtype=float)
            worst = max(worst, float(np.abs(probabilities - recorded).max()))
        action = row["task_index"]
        estimate = teacher._denormalised(float(value[0]))
        teacher.pending = (inputs, action, float(log_probs[action]), estimate,
                           teacher.recurrent_state)  # fmt: skip
        following = rows[i + 1]["teacher_observation"] if i + 1 < len(rows) else observation
        teacher.observation = lambda history, o=following: np.asarray(o, dtype=float)
        reward = row["teacher_reward"]
        teacher.update(None, float("nan") if reward is None else reward)
        if i + 1 in SHOWN or i + 1 == len(rows):
            seen = np.array([r["teacher_observation"] for r in rows[: i + 1]], dtype=float)
            shares = " ".join(f"{s:.3f}" for s in _active_share(teacher.model, seen))
            with torch.no_grad():
                spread = float(np.ptp(teacher.model(inputs[None])[0][0].numpy()))
            shown = f"{worst:.1e}" if check else "(variant)"
            print(f"{i + 1:5d}  {shown:>18}  {shares:>34}  {spread:.2e}")


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("job", help="the job id (a PPO-teacher job)")
    parser.add_argument("--results", type=Path, default=Path("results/published"))
    parser.add_argument("--variant", action="append", default=[], metavar="KEY=VALUE",
                        help="a teacher_ppo key to change (off-policy; repeatable)")  # fmt: skip
    args = parser.parse_args()
    torch.set_num_threads(1)
    store = JobStore(args.results, args.job)
    job_row = store.job_row()
    if job_row is None:
        parser.error(f"no job {args.job} in {args.results}")
    spec = JobSpec.from_dict(json.loads(job_row["spec"]))
    if spec.teacher != "ppo" or spec.teacher_ppo.network == "lstm":
        parser.error(f"job {args.job}: not a PPO teacher with the MLP or per-task network")
    rows = sorted(store.rows("steps").to_pylist(), key=lambda r: r["step"])
    changes = {}
    keys = {f.name for f in dataclasses.fields(spec.teacher_ppo)}
    for item in args.variant:
        key, _, text = item.partition("=")
        if key not in keys:
            parser.error(
                f"--variant {item}: {key!r} is not a teacher_ppo key ({', '.join(sorted(keys))})"
            )
        changes[key] = tomllib.loads(f"value = {text}")["value"]  # TOML's values: 0.003, false
    if changes:
        changed = dataclasses.replace(spec.teacher_ppo, **changes)
        spec = dataclasses.replace(spec, teacher_ppo=changed)
    print(f"job {args.job}: {len(rows)} steps; teacher_ppo "
          f"{changes or 'as run'}")  # fmt: skip
    replay(spec, rows, check=not changes)


if __name__ == "__main__":
    main()
