"""The CPUs this process may use: what `--jobs` and a job's evaluation processes are sized by.

`os.cpu_count()` counts the host's CPUs. A process pinned to some of them (`taskset`, a batch
scheduler's affinity) or given a CPU quota (a container's `--cpus`, a Kubernetes limit, a Ray
worker's cgroup) may use fewer, and starting one process per host CPU there only makes them
wait for each other. The usable count is the smallest of the affinity mask's size and the
cgroup quota (rounded up: a quota of 1.5 CPUs keeps two processes busy half the time), at
least 1.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

CGROUP_MOUNT = Path("/sys/fs/cgroup")
PROC_CGROUP = Path("/proc/self/cgroup")


def affinity_cpus() -> int:
    """The CPUs this process may be scheduled on (all of the host's where affinity is unknown)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):  # not Linux
        return os.cpu_count() or 1


def _read(path: Path) -> str | None:
    try:
        return path.read_text().strip()
    except (OSError, ValueError):
        return None


def _ancestors(mount: Path, relative: str) -> list[Path]:
    """The cgroup's folder and every folder above it up to the mount: a quota anywhere above a
    process limits it too."""
    folder = mount / relative.strip("/")
    found = [folder]
    while folder != mount and mount in folder.parents:
        folder = folder.parent
        found.append(folder)
    return found


def quota_cpus(mount: Path = CGROUP_MOUNT, membership: Path = PROC_CGROUP) -> float | None:
    """The smallest CPU quota (quota / period, in CPUs) of this process's cgroup and those above
    it, cgroup v2 (`cpu.max`: "QUOTA PERIOD" or "max PERIOD") or v1 (`cpu.cfs_quota_us`, -1
    for none); None where there is none or it cannot be read."""
    quotas = []
    for line in (_read(membership) or "").splitlines():
        _, controllers, relative = line.split(":", 2)
        if controllers == "":  # v2: one hierarchy
            for folder in _ancestors(mount, relative):
                quota, _, period = (_read(folder / "cpu.max") or "max").partition(" ")
                if quota != "max" and period:
                    quotas.append(int(quota) / int(period))
        elif "cpu" in controllers.split(","):  # v1: the cpu controller's hierarchy
            for folder in _ancestors(mount / controllers, relative):
                quota = _read(folder / "cpu.cfs_quota_us")
                period = _read(folder / "cpu.cfs_period_us")
                if quota and period and int(quota) > 0:
                    quotas.append(int(quota) / int(period))
    return min(quotas) if quotas else None


def usable_cpus() -> int:
    """The CPUs this process may use: its affinity, within its cgroup's quota; at least 1."""
    cpus = affinity_cpus()
    quota = quota_cpus()
    if quota is not None:
        cpus = min(cpus, math.ceil(quota))
    return max(1, cpus)
