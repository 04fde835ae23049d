"""Every query the reports run on the store, in one place: the SQL, and the rows it returns.

Each reads the store's DuckDB views (tscl.job.store.connect) of one scale; the tables and figures
build on these rows only, so what a report cell is made of can be read here (and rerun by hand
with `tscl query`, docs/reports.md).
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

from tscl.job.store import connect

# Per done job of the scale: the per-task mean returns of the evaluation after its last step.
LAST_STEP = """
SELECT e.job_id, e.task, e.mean_return
FROM evals e JOIN jobs j USING (job_id)
WHERE j.status = 'done' AND j.scale = ? AND e.step = j.teacher_steps - 1
"""
# Per done job of the scale: the per-task mean returns of each seed of its final evaluation.
FINAL = """
SELECT f.job_id, f.eval_seed, f.task, f.mean_return
FROM final f JOIN jobs j USING (job_id)
WHERE j.status = 'done' AND j.scale = ?
"""
# The chosen jobs' evaluations after every evaluated step, with the student steps so far.
CURVES = """
SELECT e.job_id, e.step, any_value(e.total_student_steps) AS total_student_steps, e.task, e.mean_return
FROM evals e JOIN jobs j USING (job_id)
WHERE j.scale = ? AND j.job_id IN (SELECT unnest(?))
GROUP BY ALL ORDER BY e.job_id, e.step
"""
# The chosen jobs' teacher distributions and rewards, step by step.
SAMPLING = """
SELECT s.job_id, s.step, s.action_probabilities, s.teacher_reward
FROM steps s JOIN jobs j USING (job_id)
WHERE j.scale = ? AND s.job_id IN (SELECT unnest(?))
ORDER BY s.job_id, s.step
"""


def last_step_returns(results: Path | str, scale: str) -> list[tuple[str, str, float]]:
    """(job, task, mean return) after the last CMDP step of every done job of `scale`."""
    return connect(results).execute(LAST_STEP, [scale]).fetchall()


def final_returns(results: Path | str, scale: str) -> list[tuple[str, int, str, float]]:
    """(job, evaluation seed, task, mean return) of every done job's final evaluation."""
    return connect(results).execute(FINAL, [scale]).fetchall()


def curves(results: Path | str, scale: str, job_ids: Sequence[str]) -> list[tuple[Any, ...]]:
    """(job, step, student steps so far, task, mean return) of the jobs `job_ids`."""
    return connect(results).execute(CURVES, [scale, list(job_ids)]).fetchall()


def sampling(results: Path | str, scale: str, job_ids: Sequence[str]) -> list[tuple[Any, ...]]:
    """(job, step, action probabilities, teacher reward) of the jobs `job_ids`."""
    return connect(results).execute(SAMPLING, [scale, list(job_ids)]).fetchall()
