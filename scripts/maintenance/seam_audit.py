"""Plant seam bugs one at a time and see whether the quick tests catch each (docs/testing.md,
"Seams").

Each bug is the kind a contributor could write where two modules meet: a parameter dropped
between them, a rule applied to the wrong row of a history, a path only one network takes. For
each, the script copies the committed tree to a scratch folder (never touching this checkout,
whose code running jobs may import), applies the one-line change, runs the test files that
cover the changed module and says whether a test failed.

    .venv/bin/python scripts/maintenance/seam_audit.py              # every bug (make seam-audit), ~6 minutes
    .venv/bin/python scripts/maintenance/seam_audit.py --list
    .venv/bin/python scripts/maintenance/seam_audit.py --only 3 7

The bugs here are the ones the seams tests were written against, so a score here is a floor
check, not the measure: a reviewer's fresh set is (the seams issue's target: 13 of 14).
"""

from __future__ import annotations

import argparse
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


@dataclass(frozen=True)
class Bug:
    what: str
    path: str
    old: str
    new: str
    tests: tuple[str, ...]  # the test files that cover the changed module


SUITE_KIND_TESTS = (
    "tests/test_seams_suite_kinds.py",
    "tests/test_dsl.py",
    "tests/test_task_subsets.py",
)
EVALUATION_TESTS = ("tests/test_eval_paths.py", "tests/test_eval_shards.py")

BUGS = (
    Bug("an evaluation shard rebuilds the suite without its episode limit",
        "tscl/rl/eval_shards.py",
        "request = (buffer.getvalue(), registry_key(suite), episodes, greedy, batch_cap)",
        "request = (buffer.getvalue(), (*registry_key(suite)[:2], 0, registry_key(suite)[3]), episodes, greedy, batch_cap)",
        ("tests/test_eval_shards.py", "tests/test_eval_paths.py", "tests/test_seams_parameters.py")),
    Bug("the cost model prices the teacher's tasks, not the evaluated ones",
        "tscl/planning/cost.py", "* _evaluation_steps(spec.suite, spec.episode_limit, evaluation_tasks(spec))",
        "* _evaluation_steps(spec.suite, spec.episode_limit, spec.tasks or evaluation_tasks(spec))",
        ("tests/test_cost.py", "tests/test_seams_parameters.py")),
    Bug("the cost model ignores the episode limit",
        "tscl/planning/cost.py", "suite = get_suite(suite_name, episode_limit=episode_limit)",
        "suite = get_suite(suite_name)", ("tests/test_cost.py", "tests/test_seams_parameters.py")),
    Bug("a CMDP step evaluates the teacher's tasks instead of the evaluation tasks",
        "tscl/job/loop.py", "evaluated = tuple(eval_tasks) if eval_tasks else job.evaluation_tasks",
        "evaluated = tuple(eval_tasks) if eval_tasks else job.teacher_tasks",
        ("tests/test_runner.py", "tests/test_task_subsets.py", "tests/test_task_combinations.py",
         "tests/test_seams_parameters.py")),
    Bug("the target must be one of the teacher's tasks (a held-out target refused)",
        "tscl/experiments/parser.py", '("target", evaluated, "the evaluated tasks",',
        '("target", tasks, "the evaluated tasks",',
        ("tests/test_dsl.py", "tests/test_dsl_errors.py", "tests/test_task_subsets.py",
         "tests/test_task_combinations.py")),
    Bug("FS-EMA's slow average uses the fast alpha",
        "tscl/teachers/observations.py",
        "return ema(returns, fast_alpha, num_tasks) - ema(returns, slow_alpha, num_tasks)",
        "return ema(returns, fast_alpha, num_tasks) - ema(returns, fast_alpha, num_tasks)",
        ("tests/test_observations.py", "tests/test_ppo_teacher.py",
         "tests/test_teachers_long_histories.py")),
    Bug("learnability reads the mean success rate of every evaluation, not the latest",
        "tscl/teachers/learnability.py", "success = rates[-1]", "success = rates.mean(axis=0)",
        ("tests/test_teacher_zoo.py", "tests/test_teachers_long_histories.py")),
    Bug("the bandits' return gain is measured from the first evaluation, not the previous",
        "tscl/teachers/progress.py", "evaluated[-1, task] - evaluated[-2, task]",
        "evaluated[-1, task] - evaluated[0, task]",
        ("tests/test_teacher_zoo.py", "tests/test_teachers_long_histories.py")),
    Bug("Thompson's buffers keep every learning-progress value, not the last buffer_size",
        "tscl/teachers/heuristics.py", "progress = np.diff(returns, axis=0)[-self.buffer_size :]",
        "progress = np.diff(returns, axis=0)", ("tests/test_heuristics.py",
                                                "tests/test_teachers_long_histories.py")),
    Bug("the sequence's threshold switch also fires after unevaluated steps",
        "tscl/teachers/heuristics.py",
        "and history.last_evaluated_step() == len(history.chosen) - 1\n", "\n",
        ("tests/test_heuristics.py", "tests/test_teachers_long_histories.py")),
    Bug("a resumed job's row restarts its wall time",
        "tscl/job/rows.py", 'self.previous_wall = (previous or {}).get("wall_s") or 0.0',
        "self.previous_wall = 0.0", ("tests/test_runner.py", "tests/test_store.py")),
    Bug("a resumed job's row takes the new attempt's start",
        "tscl/job/rows.py", 'self.started_at = (previous or {}).get("started_at") or _now()',
        "self.started_at = _now()", ("tests/test_runner.py", "tests/test_store.py")),
    Bug("the simulated student ignores eval_every (every step evaluated)",
        "tscl/studies/simulated_student.py", "if is_evaluated(spec, t):", "if True:",
        ("tests/test_simulated_student.py", "tests/test_seams_parameters.py")),
    Bug("the PPO teacher's learning-rate schedule decays over the default 1,000 steps",
        "tscl/teachers/ppo_teacher.py",
        "total_updates = max(1, self.teacher_steps // self.config.unroll_length)",
        "total_updates = max(1, 1000 // self.config.unroll_length)",
        ("tests/test_ppo_teacher.py", "tests/test_seams_parameters.py")),
    # second round: the parser's defaults per kind of suite (tests/test_seams_suite_kinds.py)
    Bug("a task set's default target is its first task, not its last",
        "tscl/experiments/parser.py", 'values = {"task": tasks[0], "target": tasks[-1], **values}',
        'values = {"task": tasks[0], "target": tasks[0], **values}', SUITE_KIND_TESTS),
    Bug("a task set's single-task default is its last task",
        "tscl/experiments/parser.py", 'values = {"task": tasks[0], "target": tasks[-1], **values}',
        'values = {"task": tasks[-1], "target": tasks[-1], **values}', SUITE_KIND_TESTS),
    Bug("a plugin suite's version is not recorded (its jobs keep their id when its code changes)",
        "tscl/experiments/parser.py", '    values["suite_version"] = suite_version(values["suite"])\n    return values',
        '    values["suite_version"] = ""\n    return values', SUITE_KIND_TESTS),
    Bug("the parser leaves out football's own student (its suite's defaults)",
        "tscl/experiments/parser.py", "    return suite_defaults(suite)\n",
        '    return {k: v for k, v in suite_defaults(suite).items() if not k.startswith("student.")}\n',
        SUITE_KIND_TESTS),
    Bug("an evaluated task named like one of a task set's tasks is read as an environment id",
        "tscl/experiments/parser.py", 'if key == "eval_tasks" and isinstance(entry, str) and entry in definitions',
        'if key == "eval_tasks" and isinstance(entry, str) and entry in ()', SUITE_KIND_TESTS),
    # second round: an evaluation's options on every path (tests/test_eval_paths.py)
    Bug("an evaluation shard plays sampled actions whatever `greedy` says",
        "tscl/rl/eval_shards.py",
        "return episode_returns(model, get_suite(*suite_key), plan, greedy, batch_cap)",
        "return episode_returns(model, get_suite(*suite_key), plan, False, batch_cap)",
        EVALUATION_TESTS),
    Bug("evaluate without a pool plays sampled actions whatever `greedy` says",
        "tscl/rl/evaluate.py", "returns = episode_returns(model, suite, plan, greedy, batch_cap)",
        "returns = episode_returns(model, suite, plan, False, batch_cap)", EVALUATION_TESTS),
    Bug("a learning curve (the library call) trains football on MiniGrid's student",
        "tscl/experiments/spec.py", 'declared = job_defaults(suite).get("student", {})',
        'declared = job_defaults(suite).get("students", {})',
        ("tests/test_runner.py", *SUITE_KIND_TESTS)),
    Bug("a shard rebuilds a gymnasium task set without its own task definitions",
        "tscl/envs/suite.py", "_KEYS[id(suite)] = key  # the cache keeps the object",
        "_KEYS[id(suite)] = (*key[:3], ())  # the cache keeps the object", EVALUATION_TESTS),
)  # fmt: skip


def scratch_tree(folder: Path) -> Path:
    """The committed tree (HEAD) under `folder`: `git archive`, so untracked files stay out."""
    archive = subprocess.run(["git", "archive", "HEAD"], cwd=ROOT, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(folder)], input=archive.stdout, check=True)
    return folder


def audit(bug: Bug) -> tuple[bool, str]:
    """(caught, the first failing test's line) for one planted bug."""
    with tempfile.TemporaryDirectory(prefix="tscl-seam-") as name:
        tree = scratch_tree(Path(name))
        path = tree / bug.path
        text = path.read_text()
        if text.count(bug.old) != 1:
            raise SystemExit(f"{bug.path}: the text to change is not there once: {bug.old!r}")
        path.write_text(text.replace(bug.old, bug.new))
        # the scratch tree's tscl first on the path (the checkout's editable install after it)
        run = subprocess.run(
            [sys.executable, "-m", "pytest", "-q", "-x", "-m", "not slow", "-p", "no:cacheprovider",
             *bug.tests],
            cwd=tree, capture_output=True, text=True, env={"PYTHONPATH": str(tree), "PATH": ""},
        )  # fmt: skip
        failed = [line for line in run.stdout.splitlines() if line.startswith("FAILED")]
        return run.returncode != 0, (failed[0] if failed else run.stdout.strip().splitlines()[-1])


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--list", action="store_true", help="list the bugs and stop")
    parser.add_argument("--only", type=int, nargs="*", help="the bugs to plant, by number")
    args = parser.parse_args()
    chosen = [(i, b) for i, b in enumerate(BUGS, start=1) if not args.only or i in args.only]
    if args.list:
        for i, bug in chosen:
            print(f"{i:2d}. {bug.what} ({bug.path})")
        return
    caught = 0
    for i, bug in chosen:
        found, line = audit(bug)
        caught += found
        print(f"{i:2d}. {'caught' if found else 'MISSED'}: {bug.what}\n    {line}", flush=True)
    print(f"caught {caught} of {len(chosen)}")


if __name__ == "__main__":
    main()
