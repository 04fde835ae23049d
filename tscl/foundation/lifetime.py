"""Child processes that end with their parent.

A worker process started by tscl (a job's worker, an evaluation shard) must not outlive the
process that started it, even when that one is killed with SIGKILL and can clean nothing up: a
thread in the child checks every half second whether its parent is still its parent.
"""

from __future__ import annotations

import os
import threading
import time


def exit_with_parent(parent_pid: int) -> None:
    """End this process (exit code 3) as soon as `parent_pid` is no longer its parent."""

    def watch() -> None:
        while True:
            if os.getppid() != parent_pid:
                os._exit(3)
            time.sleep(0.5)

    threading.Thread(target=watch, daemon=True, name="exit-with-parent").start()
