"""What a job costs before it runs: core-hours from measured per-step costs.

`tscl plan` prints these estimates per experiment and in total, `tscl run` asks before starting
more than `CONFIRM_ABOVE_CORE_HOURS` (tscl/cli/run_command.py), and the progress ETA is the model's remaining
cost, scaled by how fast this run has gone so far (tscl/planning/display.py).

The model (docs/experiments.md, "What a run costs"): per (suite, student network), measured by
scripts/benchmarks/bench_cost.py into tscl/planning/cost_model.json,

    cost = overhead + CMDP steps x student steps (whole rollouts) x train_s_per_step
         + evaluations x episodes x sum over the evaluated tasks of their episode limit
           x eval_s_per_step

per job, and a run's start-up (`run_start_s`) once per run. On a machine whose finished jobs
ran faster or slower than that, the estimate is scaled by their measured ratio
(tscl/planning/calibration.py, RESULTS/calibration.json) and says so.

where evaluations = the CMDP steps evaluated (every `eval_every`-th and the last) plus the final
evaluation's `final_eval_seeds`. Evaluation is priced as if every episode ran to its limit (an
untrained student, measured that way), so for a student that learns it is an upper bound.
"""

from __future__ import annotations

import functools
import json
from collections.abc import Iterable
from dataclasses import dataclass
from importlib import resources
from typing import TYPE_CHECKING

if TYPE_CHECKING:  # the CLI imports this module for its help text: keep that import light
    from tscl.experiments.spec import JobSpec
    from tscl.planning.calibration import Calibration

# A run estimated above this asks for confirmation on a terminal and needs --yes elsewhere.
CONFIRM_ABOVE_CORE_HOURS = 2.0


@dataclass(frozen=True)
class StepCosts:
    train_s_per_step: float
    eval_s_per_step: float
    job_overhead_s: float


@functools.cache
def cost_model() -> dict:
    """tscl/planning/cost_model.json: {"measured": {"suite/network": where and when}, "costs":
    {"suite/network": {...}}}."""
    return json.loads(resources.files("tscl.planning").joinpath("cost_model.json").read_text())


def cost_key(suite: str, network: str) -> str:
    """The model's key of a job's costs (and of its calibration): its suite and network."""
    return f"{suite}/{network}"


def step_costs(suite: str, network: str) -> StepCosts | None:
    """The measured costs of `suite` with a `network` student (None: never measured)."""
    found = cost_model()["costs"].get(cost_key(suite, network))
    return None if found is None else StepCosts(**found)


def evaluations(spec: JobSpec) -> int:
    """Full evaluations a job runs: the evaluated CMDP steps and the final evaluation's seeds."""
    evaluated = spec.teacher_steps // spec.eval_every
    if spec.teacher_steps % spec.eval_every:
        evaluated += 1  # the last step is always evaluated (tscl.job.loop.is_evaluated)
    return evaluated + spec.final_eval_seeds


def _student_steps(spec: JobSpec) -> int:
    from tscl.rl.config import trained_steps  # light: no torch

    return trained_steps(spec.student_steps, spec.student)


@functools.cache
def _evaluation_steps(suite_name: str, episode_limit: int, tasks: tuple[str, ...]) -> int:
    """The most environment steps one episode on each of `tasks` can take."""
    from tscl.envs.suite import get_suite

    suite = get_suite(suite_name, episode_limit=episode_limit)
    return sum(suite.max_steps(task) for task in tasks)


def job_core_seconds(
    spec: JobSpec, from_step: int = 0, costs: StepCosts | None = None
) -> float | None:
    """Estimated core-seconds of `spec` from CMDP step `from_step` to the end (None: no costs
    measured for its suite and network). `costs`: per-step costs to use instead of the model's
    (a benchmark's fresh measurement: the one formula of a job's cost either way)."""
    costs = costs or step_costs(spec.suite, spec.student.network)
    if costs is None:
        return None
    remaining = max(0, spec.teacher_steps - from_step)
    fraction = remaining / spec.teacher_steps if spec.teacher_steps else 0.0
    from tscl.experiments.spec import evaluation_tasks

    training = remaining * _student_steps(spec) * costs.train_s_per_step
    per_evaluation = (
        spec.eval_episodes
        * _evaluation_steps(spec.suite, spec.episode_limit, evaluation_tasks(spec))
        * costs.eval_s_per_step
    )
    evaluating = evaluations(spec) * fraction * per_evaluation
    overhead = costs.job_overhead_s if remaining else 0.0
    return overhead + training + evaluating


def rough_core_seconds(spec: JobSpec, from_step: int = 0) -> float:
    """A guess at a job whose suite has no measured costs (a gymnasium task set, a plugin
    suite): its student's training alone, priced at MiniGrid's measured training cost for the
    same network (the MLP's where MiniGrid has none). It is only a size, so that `tscl run`
    asks before hours of such jobs: the environment's own stepping and the evaluations are not
    in it, and a small network on small observations trains faster than MiniGrid's."""
    costs = step_costs("minigrid", spec.student.network) or step_costs("minigrid", "mlp")
    assert costs is not None  # the model always has minigrid/mlp
    remaining = max(0, spec.teacher_steps - from_step)
    return remaining * _student_steps(spec) * costs.train_s_per_step


def run_start_seconds() -> float:
    """A run's own start-up, before its first job starts (the command's imports, the plan,
    the workers' start and imports): measured into tscl/planning/cost_model.json with the per-step
    prices, priced once per run."""
    return float(cost_model().get("run_start_s", 0.0))


@dataclass(frozen=True)
class CostEstimate:
    core_hours: float  # of the jobs whose cost is known, with the run's start-up
    jobs: int
    unknown: int  # jobs with no measured costs (suite/network not in the model)
    rough_core_hours: float = 0.0  # the unknown jobs' rough_core_seconds, in hours
    calibrated: str = ""  # how this machine's finished jobs scaled it ("": not at all)

    def describe(self) -> str:
        return (
            format_core_hours(self.core_hours)
            + " core-hours"
            + unknown_cost_text(self.unknown, self.rough_core_hours)
            + (f" ({self.calibrated})" if self.calibrated else "")
        )

    @property
    def needs_confirmation(self) -> bool:
        """Whether `tscl run` asks first (rough guesses count: hours of a suite of one's own
        must not start by surprise either)."""
        return self.core_hours + self.rough_core_hours > CONFIRM_ABOVE_CORE_HOURS


def unknown_cost_text(unknown: int, rough_core_hours: float) -> str:
    """The words for jobs of unknown cost after a total ("" when there are none)."""
    if not unknown:
        return ""
    size = (
        "under 0.01" if rough_core_hours < 0.01 else f"about {format_core_hours(rough_core_hours)}"
    )
    return (
        f" (+ {unknown} job{'s' if unknown != 1 else ''} of unknown cost: {size} core-hours of "
        "training at MiniGrid's cost per step)"
    )


def calibrated_core_seconds(
    spec: JobSpec, from_step: int = 0, calibration: Calibration | None = None
) -> float | None:
    """job_core_seconds scaled by this machine's measured ratio for the job's suite and network
    (tscl/planning/calibration.py); as measured where there is none."""
    seconds = job_core_seconds(spec, from_step)
    if seconds is None or calibration is None:
        return seconds
    return seconds * calibration.factor(cost_key(spec.suite, spec.student.network))


def estimate(
    specs: Iterable[tuple[JobSpec, int]], calibration: Calibration | None = None
) -> CostEstimate:
    """The total cost of (spec, steps already done) pairs, with the run's start-up, scaled by
    `calibration` (this machine's finished jobs) where it has a ratio."""
    total, rough, jobs, unknown = 0.0, 0.0, 0, 0
    keys = []
    for spec, done in specs:
        jobs += 1
        seconds = calibrated_core_seconds(spec, done, calibration)
        if seconds is None:
            unknown += 1
            rough += rough_core_seconds(spec, done)
        else:
            total += seconds
            keys.append(cost_key(spec.suite, spec.student.network))
    if jobs:
        total += run_start_seconds()
    used = calibration.describe(keys) if calibration is not None else ""
    return CostEstimate(total / 3600, jobs, unknown, rough / 3600, used)


def format_core_hours(hours: float) -> str:
    if hours < 0.01:
        return "<0.01"
    if hours < 10:
        return f"{hours:.2f}"
    return f"{hours:,.0f}"


# A run's measured core-hours this far from the model's estimate make the summary say so, for
# runs estimated at CALIBRATION_MINIMUM_S or more (below, start-up and noise decide).
CALIBRATION_TOLERANCE = 0.3
CALIBRATION_MINIMUM_S = 600.0


def calibration(finished: Iterable[tuple[JobSpec, float, float]]) -> str | None:
    """What the run summary says of the cost model, from the jobs a run finished: (spec, wall
    seconds over all its attempts, the cpus it asked for). None while the measured core-hours
    are within CALIBRATION_TOLERANCE of the estimate, or the estimate is below
    CALIBRATION_MINIMUM_S (a few small jobs: start-up and noise decide); else one line
    with both, so that a stale tscl/planning/cost_model.json (or a loaded machine) shows."""
    measured = estimated = 0.0
    jobs = 0
    for spec, wall_s, cpus in finished:
        estimate_s = job_core_seconds(spec)
        if estimate_s is None or not estimate_s > 0 or wall_s is None:
            continue
        measured += wall_s * cpus
        estimated += estimate_s
        jobs += 1
    if estimated < CALIBRATION_MINIMUM_S or abs(measured / estimated - 1) <= CALIBRATION_TOLERANCE:
        return None
    return (
        f"cost model: the {jobs} finished job{'s' if jobs != 1 else ''} took "
        f"{format_core_hours(measured / 3600)} core-hours against an estimate of "
        f"{format_core_hours(estimated / 3600)} ({measured / estimated:.2f}x) on this machine as "
        "it was loaded; the next estimate on this kind of machine follows the finished jobs "
        "(RESULTS/calibration.json, docs/experiments.md); re-measure tscl/planning/cost_model.json with "
        "scripts/benchmarks/bench_cost.py on an idle machine if that persists"
    )
