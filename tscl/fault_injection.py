"""Hooks for the crash tests, read from environment variables that are unset in normal use.

The crash tests kill a job at a chosen place instead of sleeping and hoping: the runner and the
local executor call `fault_point` where a real crash would hurt most, and it kills the process
when `TSCL_FAULT` names that place. Its value is space-separated key=value pairs:

    at=parts        where: `taken` (a worker received the job, before it says so),
                    `parts` (a CMDP step's rows are written, its checkpoint is not) or
                    `checkpoint` (the checkpoint is saved, the job row not updated)
    step=3          for `parts` and `checkpoint`: the CMDP step (0-based); any step if left out
    job=1a2b        only jobs whose id starts with this (default: every job)
    kill=worker     `worker`: SIGKILL the process running the job; `run`: SIGKILL its parent
                    (the `tscl run` process of the local executor) first, then itself
    once=PATH       fire only if PATH does not exist, creating it (so a retried job goes on)

`TSCL_KEEP_CHECKPOINT=1` keeps a finished job's full checkpoint (student, optimizer, teacher,
history) so a test can compare the whole final state of two runs, which `final_student.pt`
alone does not hold.
"""

from __future__ import annotations

import os
import signal

FAULT_VARIABLE = "TSCL_FAULT"
KEEP_CHECKPOINT_VARIABLE = "TSCL_KEEP_CHECKPOINT"
MOMENTS = ("taken", "parts", "checkpoint")


def fault_point(moment: str, job_id: str, step: int | None = None) -> None:
    """Kill this process here if `TSCL_FAULT` asks for it; otherwise do nothing."""
    text = os.environ.get(FAULT_VARIABLE)
    if not text:
        return
    plan = dict(item.split("=", 1) for item in text.split())
    if plan.get("at") not in MOMENTS:
        raise ValueError(f"{FAULT_VARIABLE}: at= must be one of {MOMENTS}, found {text!r}")
    if plan["at"] != moment or not job_id.startswith(plan.get("job", "")):
        return
    if "step" in plan and step != int(plan["step"]):
        return
    if "once" in plan:
        try:
            open(plan["once"], "x").close()
        except FileExistsError:
            return
    if plan.get("kill", "worker") == "run":
        os.kill(os.getppid(), signal.SIGKILL)
    os.kill(os.getpid(), signal.SIGKILL)


def keep_checkpoint() -> bool:
    return os.environ.get(KEEP_CHECKPOINT_VARIABLE) == "1"
