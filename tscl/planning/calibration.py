"""The cost model as this machine runs it: each finished job's measured core-seconds beside the
model's estimate, kept in RESULTS/calibration.json per kind of machine, so that the next
estimate on the same kind of machine follows it (tscl/planning/cost.py `estimate`, `tscl plan`).

tscl/planning/cost_model.json's per-step prices were measured on one CPU; another CPU, or a machine
that other work shares, runs the same job faster or slower by a roughly constant factor. A
`tscl run` records the jobs it finished (`record`); `load` gives, per suite and student network,
the ratio of their measured to their estimated core-seconds, over the jobs estimated at
MINIMUM_JOB_S or more each, used once their estimates add up to MINIMUM_ESTIMATED_S. A smaller
job says little of a larger one: `make demo`'s 69 smoke jobs of about 3 s (one evaluation
episode per task where the model prices each to its episode limit) ran at 0.45x their estimates
and would have priced a thesis-scale job at half its cost.

A machine is its kind (architecture, CPU model, usable CPUs), not its host name: the fresh VMs
of a cluster or a CI service are the same machine to the model. Entries are per job, so a job
that two runs on the folder both saw done counts once. The file is a hint, never data: a
damaged one is ignored, and two runs finishing at once may each keep only their own entries.
"""

from __future__ import annotations

import contextlib
import json
import platform
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path

from tscl.foundation.atomic import atomic_write_bytes
from tscl.foundation.cpus import usable_cpus

FILE_NAME = "calibration.json"
MINIMUM_JOB_S = 60.0  # a job's own estimate: shorter ones are start-up and noise
MINIMUM_ESTIMATED_S = 600.0  # the estimates a ratio rests on, in all


def machine_kind() -> str:
    """What the model's speed depends on: architecture, CPU model and usable CPUs."""
    model = platform.processor() or "unknown CPU"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{platform.machine()}, {model}, {usable_cpus()} CPUs"


@dataclass(frozen=True)
class Calibration:
    """This machine's measured/estimated ratio per cost key, with the jobs behind each."""

    machine: str
    ratios: dict[str, tuple[float, int]]  # key -> (measured / estimated, jobs)
    path: Path | None = None

    def factor(self, key: str) -> float:
        return self.ratios.get(key, (1.0, 0))[0]

    def describe(self, keys: Iterable[str]) -> str:
        """The words for an estimate that used it ("" where it used none)."""
        used = [(key, *self.ratios[key]) for key in dict.fromkeys(keys) if key in self.ratios]
        if not used:
            return ""
        parts = ", ".join(f"{key} x{ratio:.2f} ({jobs} job{'s' if jobs != 1 else ''})"
                          for key, ratio, jobs in used)  # fmt: skip
        return f"calibrated to this machine's finished jobs: {parts}, from {self.path}"


NONE = Calibration("", {})


def _read(path: Path) -> dict:
    try:
        found = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}  # none yet, or damaged: the model as measured
    return found if isinstance(found, dict) else {}


def load(results: Path | str) -> Calibration:
    """This machine's calibration from RESULTS/calibration.json (none: the model as it is)."""
    path = Path(results) / FILE_NAME
    kind = machine_kind()
    jobs = _read(path).get(kind, {})
    sums: dict[str, list[float]] = {}
    for entry in jobs.values() if isinstance(jobs, dict) else ():
        try:
            key, measured, estimated = str(entry[0]), float(entry[1]), float(entry[2])
        except (TypeError, ValueError, IndexError):
            continue
        if estimated < MINIMUM_JOB_S:
            continue
        total = sums.setdefault(key, [0.0, 0.0, 0])
        total[0] += measured
        total[1] += estimated
        total[2] += 1
    ratios = {
        key: (measured / estimated, int(count))
        for key, (measured, estimated, count) in sums.items()
        if estimated >= MINIMUM_ESTIMATED_S
    }
    return Calibration(kind, ratios, path)


def record(results: Path | str, finished: Iterable[tuple[str, str, float, float]]) -> None:
    """Add (job id, cost key, measured core-seconds, estimated core-seconds) of finished jobs to
    RESULTS/calibration.json under this machine's kind."""
    finished = list(finished)
    if not finished:
        return
    path = Path(results) / FILE_NAME
    document = _read(path)
    kind = machine_kind()
    jobs = document.get(kind) if isinstance(document.get(kind), dict) else {}
    for job_id, key, measured, estimated in finished:
        jobs[job_id] = [key, round(measured, 3), round(estimated, 3)]
    document[kind] = jobs
    # a hint for the next estimate: never a reason for a finished run to fail
    with contextlib.suppress(OSError):
        atomic_write_bytes(path, (json.dumps(document, indent=1, sort_keys=True) + "\n").encode())
