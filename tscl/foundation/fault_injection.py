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

A second kind counts every filesystem change a job's process makes in its folder (a file opened
for writing, a rename, an unlink, a mkdir, ...: Python's audit events, so no write that goes
through Python escapes the count) and ends the process with `os._exit` right before one of
them, the crash tests' "kill before every filesystem change" (docs/testing.md):

    at=change n=17  end the job's process right before its 17th change (1-based), with
                    os._exit, or with SIGKILL where `kill=` is given (as above)
    errno=28        instead, fail that change and every later one that adds data (opening a
                    file for writing, a rename, a mkdir; not removals, which a full disk still
                    allows) with this OSError: a disk that filled up (28), went read-only (30)
                    or refuses this user (13) at that point
    log=PATH        append one line per change: the job, the change's number, the audit event
                    and the path in the job's folder ("1a2b... 17 os.rename .checkpoint.pt...")
    job=1a2b        as above

A third kind does the same for the writes of a job to object storage (tscl/remote/bucket.py:
every put and delete of the job's objects and lease, by the process running the job), the
object-storage crash tests' "kill before every request":

    at=request n=9  end the job's process (os._exit, or `kill=` as above) right before its
                    9th write request
    log=PATH        append one line per request: the job, its number, "put" or "delete", the key
    job=1a2b        as above

`TSCL_KEEP_CHECKPOINT=1` keeps a finished job's full checkpoint (student, optimizer, teacher,
history) so a test can compare the whole final state of two runs, which `final_student.pt`
alone does not hold.
"""

from __future__ import annotations

import os
import signal
import sys
from pathlib import Path

FAULT_VARIABLE = "TSCL_FAULT"
KEEP_CHECKPOINT_VARIABLE = "TSCL_KEEP_CHECKPOINT"
MOMENTS = ("taken", "parts", "checkpoint")
CHANGE = "change"
REQUEST = "request"
# The exit code of a process the change hook ended (what the executor records as its death).
KILLED_BEFORE_CHANGE_EXIT = 86
# Audit events that change a folder: (the event, the index of its path argument, of its dir_fd).
_CHANGE_EVENTS = {
    "open": (0, None),  # counted only when opened for writing (its flags say so)
    "os.rename": (0, 2),  # os.rename and os.replace
    "os.remove": (0, 1),  # os.remove and os.unlink, shutil.rmtree's files
    "os.rmdir": (0, 1),
    "os.mkdir": (0, 2),
    "os.truncate": (0, None),
    "os.link": (1, 3),
    "os.symlink": (1, 2),
    "os.chmod": (0, 2),
    "os.utime": (0, 3),
}
_REMOVALS = ("os.remove", "os.rmdir")
_WRITE_FLAGS = os.O_WRONLY | os.O_RDWR | os.O_CREAT | os.O_TRUNC | os.O_APPEND
_watch: dict = {"installed": False, "root": None, "job": "", "plan": None, "count": 0}


def fault_point(moment: str, job_id: str, step: int | None = None) -> None:
    """Kill this process here if `TSCL_FAULT` asks for it; otherwise do nothing."""
    text = os.environ.get(FAULT_VARIABLE)
    if not text:
        return
    plan = _plan(text)
    if plan["at"] != moment or not job_id.startswith(plan.get("job", "")):
        return
    if "step" in plan and step != int(plan["step"]):
        return
    if "once" in plan:
        try:
            open(plan["once"], "x").close()
        except FileExistsError:
            return
    _sigkill(plan.get("kill", "worker"))


def _sigkill(kill: str) -> None:
    if kill == "run":
        os.kill(os.getppid(), signal.SIGKILL)
    os.kill(os.getpid(), signal.SIGKILL)


def keep_checkpoint() -> bool:
    return os.environ.get(KEEP_CHECKPOINT_VARIABLE) == "1"


def _plan(text: str) -> dict[str, str]:
    plan = dict(item.split("=", 1) for item in text.split())
    if plan.get("at") not in (*MOMENTS, CHANGE, REQUEST):
        raise ValueError(
            f"{FAULT_VARIABLE}: at= must be one of {(*MOMENTS, CHANGE, REQUEST)}, found {text!r}"
        )
    return plan


def watch_changes(folder: Path, job_id: str) -> None:
    """Count this process's changes under `folder` from now on, if `TSCL_FAULT` has `at=change`
    for this job (the runner calls this as a job starts); otherwise do nothing. The count
    restarts at every call, so a process that runs several jobs counts each job's own."""
    text = os.environ.get(FAULT_VARIABLE)
    plan = _plan(text) if text else None
    if plan is None or plan["at"] != CHANGE or not job_id.startswith(plan.get("job", "")):
        _watch.update(root=None, plan=None)
        return
    _watch.update(root=os.path.abspath(folder), job=job_id, plan=plan, count=0)
    if not _watch["installed"]:  # an audit hook cannot be removed: one per process, switchable
        sys.addaudithook(_on_audit_event)
        _watch["installed"] = True


def _resolved(path: object, dir_fd: object) -> str | None:
    if isinstance(path, int) or path is None:
        return None  # an open file descriptor: not a new change to a path
    path = os.fsdecode(os.fspath(path))
    if isinstance(dir_fd, int) and not os.path.isabs(path):
        path = os.path.join(os.readlink(f"/proc/self/fd/{dir_fd}"), path)
    return os.path.abspath(path)


def _on_audit_event(event: str, args: tuple) -> None:
    root = _watch["root"]
    if root is None or event not in _CHANGE_EVENTS:
        return
    if event == "open" and not (isinstance(args[2], int) and args[2] & _WRITE_FLAGS):
        return
    path_index, fd_index = _CHANGE_EVENTS[event]
    dir_fd = args[fd_index] if fd_index is not None and fd_index < len(args) else None
    path = _resolved(args[path_index], dir_fd)
    if path is None or not (path == root or path.startswith(root + os.sep)):
        return
    _watch["count"] += 1
    plan = _watch["plan"]
    if "log" in plan:
        _watch["root"] = None  # the log's own writes are not the job's
        try:
            with open(plan["log"], "a") as log:
                where = os.path.relpath(path, root)
                log.write(f"{_watch['job']} {_watch['count']} {event} {where}\n")
        finally:
            _watch["root"] = root
    if "errno" in plan:
        if _watch["count"] >= int(plan.get("n", "1")) and event not in _REMOVALS:
            code = int(plan["errno"])
            raise OSError(code, os.strerror(code), path)
    elif "n" in plan and _watch["count"] == int(plan["n"]):
        if "kill" in plan:  # a SIGKILL, as at the moments above
            _sigkill(plan["kill"])
        os._exit(KILLED_BEFORE_CHANGE_EXIT)


_requests: dict = {"job": None, "plan": None, "count": 0}


def watch_requests(job_id: str) -> None:
    """Count this process's write requests for `job_id` from now on, if `TSCL_FAULT` has
    `at=request` for it (tscl/remote/location.py calls this as a job starts in a bucket)."""
    text = os.environ.get(FAULT_VARIABLE)
    plan = _plan(text) if text else None
    if plan is None or plan["at"] != REQUEST or not job_id.startswith(plan.get("job", "")):
        _requests.update(job=None, plan=None)
        return
    _requests.update(job=job_id, plan=plan, count=0)


def request_point(kind: str, key: str) -> None:
    """Called before each write request to object storage (`kind` "put" or "delete")."""
    job_id, plan = _requests["job"], _requests["plan"]
    if plan is None or job_id not in key:
        return
    _requests["count"] += 1
    if "log" in plan:
        with open(plan["log"], "a") as log:
            log.write(f"{job_id} {_requests['count']} {kind} {key}\n")
    if "n" in plan and _requests["count"] == int(plan["n"]):
        if "kill" in plan:
            _sigkill(plan["kill"])
        os._exit(KILLED_BEFORE_CHANGE_EXIT)
