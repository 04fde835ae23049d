"""Run one job into the store: resume from its checkpoint, record every CMDP step, compact.

The same function runs in a local worker process and in a Ray task (tscl/executors/).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import logging
import math
import os
import platform
import socket
import time
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from tscl import ALGORITHM_VERSION, __version__, curriculum
from tscl.fault_injection import fault_point, keep_checkpoint
from tscl.rl.eval_shards import EvalPool
from tscl.spec import JobSpec
from tscl.store import JobStore

# (job_id, steps done, steps total)
ProgressCallback = Callable[[str, int, int], None]

DONE, FAILED, BUSY = "done", "failed", "busy"


def _versions() -> str:
    import importlib.metadata as md

    packages = ("torch", "numpy", "gymnasium", "minigrid", "pyarrow")
    found = {"python": platform.python_version()}
    for name in packages:
        with contextlib.suppress(md.PackageNotFoundError):
            found[name] = md.version(name)
    return json.dumps(found, sort_keys=True)


def _now() -> dt.datetime:
    return dt.datetime.now(dt.UTC).replace(microsecond=0)


def _nan_to_none(value: float) -> float | None:
    return None if math.isnan(value) else value


def _step_rows(job_id: str, record: curriculum.StepRecord) -> dict[str, list[dict[str, Any]]]:
    stats = record.train
    rows: dict[str, list[dict[str, Any]]] = {
        "steps": [
            {
                "job_id": job_id, "step": record.step, "task": record.task,
                "task_index": record.task_index,
                "teacher_reward": _nan_to_none(record.teacher_reward),
                "teacher_observation": np.asarray(record.teacher_observation, dtype=float).tolist(),
                "action_probabilities": np.asarray(record.action_probabilities, dtype=float).tolist(),
                "student_steps": record.student_steps,
            }
        ],
        "train": [
            {
                "job_id": job_id, "step": record.step, "task": record.task,
                "env_steps": stats.env_steps, "updates": stats.updates, "episodes": stats.episodes,
                "mean_episode_return": _nan_to_none(stats.mean_episode_return),
                "policy_loss": stats.policy_loss, "value_loss": stats.value_loss,
                "entropy": stats.entropy, "approx_kl": stats.approx_kl,
                "clip_fraction": stats.clip_fraction, "grad_norm": stats.grad_norm,
                "explained_variance": _nan_to_none(stats.explained_variance),
            }
        ],
        "evals": [
            {
                "job_id": job_id, "step": record.step, "student_steps": record.student_steps,
                "task": e.task, "mean_return": e.mean_return, "std_return": e.std_return,
                "episodes": e.episodes, "solved": e.solved,
            }
            for e in record.evals or []
        ],
    }  # fmt: skip
    return rows


class JobRow:
    """Builds the job's row of the `jobs` table as the run goes."""

    def __init__(self, spec: JobSpec, experiments: tuple[str, ...], previous: dict | None):
        self.base = {
            "job_id": spec.job_id, "experiment": experiments[0],
            "experiments": ",".join(experiments), "scale": spec.scale, "suite": spec.suite,
            "teacher": spec.teacher, "observation": spec.observation, "reward": spec.reward,
            "transfer": spec.transfer, "task": spec.task, "target": spec.target,
            "alpha": spec.alpha, "seed": spec.seed, "network": spec.student.network,
            "teacher_steps": spec.teacher_steps, "student_steps": spec.student_steps,
            "eval_episodes": spec.eval_episodes, "spec": spec.canonical_json(),
            "tscl_version": __version__, "algorithm_version": ALGORITHM_VERSION,
            "versions": _versions(), "host": socket.gethostname(),
        }  # fmt: skip
        # Wall time accumulates over resumed attempts; started_at is the first attempt's.
        self.started_at = (previous or {}).get("started_at") or _now()
        self.previous_wall = (previous or {}).get("wall_s") or 0.0
        self.attempt_start = time.monotonic()

    def make(self, status: str, steps_done: int, error: str | None = None) -> dict[str, Any]:
        finished = _now() if status in (DONE, FAILED) else None
        wall = self.previous_wall + time.monotonic() - self.attempt_start
        return {
            **self.base, "status": status, "steps_done": steps_done, "started_at": self.started_at,
            "finished_at": finished, "wall_s": wall, "error": error,
        }  # fmt: skip


def _job_logger(store: JobStore) -> logging.Logger:
    logger = logging.getLogger(f"tscl.job.{store.job_id}")
    logger.setLevel(logging.INFO)
    logger.propagate = False
    for handler in list(logger.handlers):
        logger.removeHandler(handler)
        handler.close()
    handler = logging.FileHandler(store.dir / "log.txt")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    logger.addHandler(handler)
    return logger


def run_job(
    spec: JobSpec,
    results: Path | str,
    experiments: tuple[str, ...] = ("",),
    progress: ProgressCallback | None = None,
    eval_processes: int = 1,
) -> str:
    """Run (or resume) `spec` into the store at `results`. Returns "done", "failed" or "busy"
    (another process holds the job's lock). A failure is recorded, never raised.
    `eval_processes`: cores to spread each evaluation over (the rows do not depend on it)."""
    store = JobStore(results, spec.job_id)
    with store.lock() as acquired:
        if not acquired:
            return BUSY
        previous = store.job_row()
        if previous and previous["status"] == DONE:
            return DONE
        store.remove_temporary_files()
        store.write_spec(spec.canonical_json())
        log = _job_logger(store)
        row = JobRow(spec, experiments, previous)
        steps_done = 0
        pool: EvalPool | None = None
        try:
            pool = EvalPool(eval_processes)
            saved = store.load_checkpoint()
            state = (
                curriculum.load_state(spec, saved, store.dir)
                if saved
                else curriculum.initial_state(spec, store.dir)
            )
            steps_done = state.step
            store.drop_parts_from(state.step)
            store.write_job_row(row.make("running", state.step))
            log.info(
                "%s job %s at CMDP step %d/%d (pid %d on %s)",
                "resuming" if saved else "starting",
                spec.job_id,
                state.step,
                spec.teacher_steps,
                os.getpid(),
                socket.gethostname(),
            )
            if progress:
                progress(spec.job_id, state.step, spec.teacher_steps)
            log.info("evaluating on %d process(es)", eval_processes)
            for _, record in curriculum.run(spec, state, pool=pool):
                for table, rows in _step_rows(spec.job_id, record).items():
                    if rows:
                        store.write_part(table, record.step, rows)
                fault_point("parts", spec.job_id, record.step)
                store.save_checkpoint(curriculum.state_dict(state))
                fault_point("checkpoint", spec.job_id, record.step)
                steps_done = state.step
                store.write_job_row(row.make("running", state.step))
                log.info(
                    "step %d task=%s student_steps=%d teacher_reward=%s entropy=%.3f",
                    record.step, record.task, record.student_steps, record.teacher_reward, record.train.entropy,
                )  # fmt: skip
                if progress:
                    progress(spec.job_id, state.step, spec.teacher_steps)
            final_rows = [
                {"job_id": spec.job_id, "eval_seed": k, "task": e.task, "mean_return": e.mean_return,
                 "std_return": e.std_return, "episodes": e.episodes, "solved": e.solved}
                for k, e in curriculum.final_evaluation(state, spec, pool)
            ]  # fmt: skip
            if final_rows:
                store.write_part("final", spec.teacher_steps, final_rows)
            store.compact()
            store.save_final(curriculum.final_models(state))
            store.write_job_row(row.make(DONE, spec.teacher_steps))
            if not keep_checkpoint():
                store.drop_resume_files()  # killed before this: `tscl prune` finishes it
            log.info("done in %.1f s", row.make(DONE, 0)["wall_s"])
            return DONE
        except Exception as error:  # recorded as the job's failure; the other jobs go on
            message = f"{type(error).__name__}: {error}"
            log.error("failed: %s\n%s", message, traceback.format_exc())
            store.write_job_row(row.make(FAILED, steps_done, message))
            return FAILED
        finally:
            if pool is not None:
                pool.close()
