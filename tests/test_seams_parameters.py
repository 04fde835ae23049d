"""Every job parameter reaches every consumer that must see it (docs/testing.md, "Seams").

`FIELDS` places each key of a JobSpec (dotted for the student and teacher_ppo tables, and for
each thesis teacher's parameters in teacher_params) with the consumers that must see it. For each key the test changes it, in a context where it matters,
and checks every consumer:

- `id`: the job id changes (the store never mistakes the changed job for the old one);
- `dsl`: an experiment can set the key (tscl.experiments.parser.parameter_names);
- `job`: a micro job's rows (every CMDP step's record and the final evaluation) change;
- `teacher`: the teacher the job builds (tscl.job.loop.initial_state) chooses differently on
  a simulated student (tscl/studies/simulated_student.py), over histories of many evaluated rows;
- `cost`: the cost model's estimate of the job (tscl.planning.cost.job_core_seconds) changes.

A consumer not listed for a key must give the same answer with and without the change: the
table says exactly which consumers read which key. Besides, every changed job is run twice,
once evaluating in this process and once with its evaluations spread over two processes
(tscl/rl/eval_shards.py), and must give the same rows: a key that the job's own process sees
but a shard's does not (the evaluation's episode limit, the network) shows there.

Two consumers need no row of their own: the executors (local processes, Ray) hand the whole
frozen spec to `tscl.job.runner.run_job`, which runs it in-process (tests/test_ray.py compares Ray's
rows with local ones), and the reports find a job by the id experiments.toml gives it (the `id`
consumer) and label columns by `differing_keys` over every dotted key (tests/test_reports.py).

A new JobSpec field fails `test_every_field_is_placed` until it has a row here.
"""

from __future__ import annotations

import dataclasses
import functools
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pytest
import torch

from tscl.envs.suite import TaskDefinition
from tscl.experiments.parser import parameter_names
from tscl.experiments.published_layout import top_level_keys
from tscl.experiments.spec import JobSpec, teacher_tasks
from tscl.job import loop as curriculum
from tscl.planning.cost import job_core_seconds
from tscl.rl import ppo
from tscl.rl.config import StudentConfig, TeacherPPOConfig
from tscl.rl.eval_shards import EvalPool
from tscl.studies.simulated_student import TASKS, SimulatedStudent, simulate

pytestmark = pytest.mark.xdist_group("seams_parameters")  # one evaluation pool for the module

CONSUMERS = ("id", "dsl", "job", "teacher", "cost")

# The micro job every key is changed in: two tasks, 4 CMDP steps of 16 student steps, 3
# evaluation episodes per task. Real MiniGrid; a random student reaches Empty's goal often
# enough that the evaluations (and so the teachers' inputs) are not all zero.
BASE = JobSpec(
    teacher="lp",
    tasks=("Empty-5x5", "Empty-6x6"),
    teacher_steps=4,
    student_steps=16,
    eval_episodes=3,
    final_eval_seeds=1,
    student=StudentConfig(number_of_actors=2, unroll_length=8, hidden_sizes=(8,)),
    teacher_ppo=TeacherPPOConfig(unroll_length=2, hidden_sizes=(8,)),
)
PPO = {"teacher": "ppo"}
# the micro job's two tasks through the gymnasium suite, under the names the simulated student
# knows (minigrid's dict observations: the agent's 7x7 view)
GYM_TASKS = (
    TaskDefinition("Empty-5x5", "MiniGrid-Empty-5x5-v0"),
    TaskDefinition("Empty-6x6", "MiniGrid-Empty-6x6-v0"),
)
GYMNASIUM = {"suite": "gymnasium", "task_definitions": GYM_TASKS}
SEQUENCE = {"sequence": ("Empty-5x5", "Empty-6x6"), "switch_every": 2}
SIMULATED_STEPS = 24  # CMDP steps of a teacher on the simulated student


@dataclass(frozen=True)
class Field:
    """A key's row: the changed value, the context (other keys) in which it matters, and the
    consumers that must see the change. `unchecked`: consumers this test cannot run for the
    key, with the reason (another test covers them)."""

    value: Any
    consumers: frozenset[str]
    context: dict[str, Any] = field(default_factory=dict)
    unchecked: tuple[tuple[str, str], ...] = ()


def placed(value: Any, *consumers: str, context: dict[str, Any] | None = None,
           unchecked: tuple[tuple[str, str], ...] = ()) -> Field:  # fmt: skip
    return Field(value, frozenset(consumers), context or {}, unchecked)


STUDENT_RUNS = ("id", "dsl", "job")  # a student parameter: what the job trains, nothing else
TEACHER_PARAMETER = ("id", "dsl", "job", "teacher")  # what the teacher does, hence the job
FOOTBALL = (("job", "a football job needs the football extra: tests/test_football_job.py"),
            ("teacher", "as job"))  # fmt: skip
# micro_batch changes an update by float rounding only: an Intel CPU with AVX-512 gave other
# rows, an AMD EPYC with AVX2 the same rows bit for bit (the micro job's batches are 2 and 16
# samples). test_micro_batch_reaches_the_update_of_its_network follows the value instead.
ROUNDING_ONLY = (("job", "float rounding only: test_micro_batch_reaches_the_update_of_its_network"),
                 ("teacher", "as job"))  # fmt: skip
ONE_VALUE = (("job", "one valid value: nothing to change it to"), ("teacher", "as job"),
             ("id", "as job"), ("cost", "as job"))  # fmt: skip

# fmt: off
FIELDS: dict[str, Field] = {
    # the suite and the engine
    "suite": placed("football", "id", "dsl", "cost", context={"tasks": ()}, unchecked=FOOTBALL),
    # minigrid's two backends give the same rows: the id, and every consumer, ignore it
    "backend": placed("minigrid", "dsl"),
    # the tasks of a suite that takes them from the experiment (written as `tasks` tables):
    # another environment behind the same task name is another job, on every evaluation shard
    # (the simulated student knows tasks by name only: the teacher consumer cannot see it)
    "task_definitions": placed((GYM_TASKS[0], TaskDefinition("Empty-6x6", "MiniGrid-Empty-5x5-v0",
                                                             (("size", 8),))),
                               "id", "job", context=GYMNASIUM),
    # a plugin suite's version: a label of the suite's code, which this tscl does not run
    "suite_version": placed("2", "id"),
    # the teacher
    "teacher": placed("window", *TEACHER_PARAMETER),
    "teacher_params": placed((("gamma", 0.9),), *TEACHER_PARAMETER,
                             context={"teacher": "exp3", "teacher_params": (("gamma", 0.1),)}),
    # a plugin class's version: a label of the class's code, which this tscl does not run
    "teacher_version": placed("2", "id"),
    "observation": placed("lp", *TEACHER_PARAMETER, context=PPO),
    "reward": placed("target", *TEACHER_PARAMETER, context={**PPO, "target": "Empty-6x6"}),
    # the transfer method changes what the student keeps between tasks, which no teacher sees
    "transfer": placed("both", *STUDENT_RUNS),
    "task": placed("Empty-6x6", *TEACHER_PARAMETER, context={"teacher": "none"}),
    "target": placed("Empty-5x5", *TEACHER_PARAMETER,
                     context={**PPO, "reward": "target", "target": "Empty-6x6"}),
    "tasks": placed(("Empty-5x5", "Empty-6x6", "Empty-8x8"), *TEACHER_PARAMETER, "cost"),
    # evaluated, not chosen: the job's rows and cost change, the teacher's choices cannot
    "eval_tasks": placed(("Empty-5x5", "Empty-6x6", "DoorKey-5x5"), *STUDENT_RUNS, "cost"),
    # each teacher's own parameters (teacher_params; the thesis teachers' are completed at
    # their defaults, so each is a key of every job of its teacher)
    "teacher_params.alpha": placed(0.9, *TEACHER_PARAMETER, context={**PPO, "observation": "ema"}),
    "teacher_params.fast_alpha": placed(0.9, *TEACHER_PARAMETER,
                                        context={**PPO, "observation": "fs-ema"}),
    "teacher_params.slow_alpha": placed(0.9, *TEACHER_PARAMETER,
                                        context={**PPO, "observation": "fs-ema"}),
    "teacher_params.pca_components": placed(3, *TEACHER_PARAMETER,
                                            context={**PPO, "observation": "pca",
                                                     "teacher_params": {"pca_rounds": 3}}),
    "teacher_params.pca_rounds": placed(4, *TEACHER_PARAMETER,
                                        context={**PPO, "observation": "pca",
                                                 "teacher_params": {"pca_components": 2,
                                                                    "pca_rounds": 3}}),
    "teacher_params.window": placed(2, *TEACHER_PARAMETER, context={"teacher": "window"}),
    "teacher_params.buffer_size": placed(1, *TEACHER_PARAMETER, context={"teacher": "thompson"}),
    "teacher_params.epsilon": placed(0.5, *TEACHER_PARAMETER),
    "teacher_params.sequence": placed(("Empty-6x6", "Empty-5x5"), *TEACHER_PARAMETER,
                                      context={"teacher": "sequence", "teacher_params": SEQUENCE}),
    "teacher_params.switch_rule": placed("threshold", *TEACHER_PARAMETER,
                                         context={"teacher": "sequence",
                                                  "teacher_params": {**SEQUENCE,
                                                                     "switch_threshold": 0.01}}),
    "teacher_params.switch_every": placed(1, *TEACHER_PARAMETER,
                                          context={"teacher": "sequence",
                                                   "teacher_params": SEQUENCE}),
    "teacher_params.switch_threshold": placed(0.9, *TEACHER_PARAMETER,
                                              context={"teacher": "sequence",
                                                       "teacher_params": {
                                                           **SEQUENCE, "switch_rule": "threshold",
                                                           "switch_threshold": 0.01}}),
    "seed": placed(1, *TEACHER_PARAMETER),
    # the budget: what the job runs and costs; the PPO teacher's schedule decays over it
    "teacher_steps": placed(8, *TEACHER_PARAMETER, "cost", context=PPO),
    "student_steps": placed(32, *STUDENT_RUNS, "cost"),
    "eval_episodes": placed(2, *STUDENT_RUNS, "cost"),
    # the teacher sees a NaN row for every step it leaves unevaluated
    "eval_every": placed(2, *TEACHER_PARAMETER, "cost"),
    "final_eval_seeds": placed(2, *STUDENT_RUNS, "cost"),
    "episode_limit": placed(5, *STUDENT_RUNS, "cost"),
    # a label of the planning preset; the id keeps scales apart, nothing runs differently
    "scale": placed("mini", "id"),
    # the code runs the current algorithm whatever a spec says; the id keeps versions apart
    "algorithm_version": placed(2, "id"),
    # the student (tab:studentGWPPO)
    "student.learning_rate": placed(0.01, *STUDENT_RUNS),
    # the student's learning rate is constant (tab:studentGWPPO names no schedule):
    # StudentConfig refuses true (tests/test_config_rules.py), so no spec holds another value
    "student.linear_learning_rate_schedule": placed(None, "dsl", unchecked=ONE_VALUE),
    "student.discount": placed(0.5, *STUDENT_RUNS),
    "student.entropy_loss_coefficient": placed(0.5, *STUDENT_RUNS),
    "student.value_loss_coefficient": placed(1.0, *STUDENT_RUNS),
    "student.gradient_norm_clip": placed(0.01, *STUDENT_RUNS),
    "student.gae_lambda": placed(0.5, *STUDENT_RUNS),
    # a ratio moves past 1 +- 0.01 only under a larger step than the default's
    "student.clipping_range": placed(0.01, *STUDENT_RUNS,
                                     context={"student": dataclasses.replace(BASE.student,
                                                                             learning_rate=0.01)}),
    "student.normalize_advantage": placed(False, *STUDENT_RUNS),
    "student.minibatches": placed(2, *STUDENT_RUNS),
    "student.epochs": placed(3, *STUDENT_RUNS),
    "student.optimizer": placed(None, "dsl", unchecked=ONE_VALUE),
    # a rollout of 2 x 12 rounds 16 steps up to 24: the cost model's rounding sees it
    "student.unroll_length": placed(12, *STUDENT_RUNS, "cost"),
    "student.number_of_actors": placed(3, *STUDENT_RUNS, "cost"),
    # the same gradients summed in pieces: the same update up to float rounding, which one
    # CPU's kernels show and another's not (ROUNDING_ONLY)
    "student.micro_batch": placed(4, *STUDENT_RUNS, unchecked=ROUNDING_ONLY[:1]),
    "student.network": placed("cnn", *STUDENT_RUNS, "cost"),
    "student.hidden_sizes": placed((16,), *STUDENT_RUNS),
    # the PPO teacher (tab:teacherPPO)
    **{
        f"teacher_ppo.{key}": placed(value, *TEACHER_PARAMETER, context=PPO)
        for key, value in (
            ("learning_rate", 0.3), ("linear_learning_rate_schedule", False), ("discount", 0.5),
            ("entropy_loss_coefficient", 0.5), ("value_loss_coefficient", 2.0),
            ("gradient_norm_clip", 0.01), ("gae_lambda", 0.5), ("clipping_range", 0.01),
            ("normalize_advantage", False), ("minibatches", 2), ("epochs", 2),
            ("unroll_length", 3), ("network", "lstm"), ("hidden_sizes", (16,)),
            ("shared_torso", False), ("value_normalization", True),
        )
    },
    "teacher_ppo.optimizer": placed(None, "dsl", unchecked=ONE_VALUE),
    # one actor is the only valid value (TeacherPPOConfig refuses another)
    "teacher_ppo.number_of_actors": placed(None, "dsl", unchecked=ONE_VALUE),
    "teacher_ppo.micro_batch": placed(1, *TEACHER_PARAMETER, context=PPO, unchecked=ROUNDING_ONLY),
}
# fmt: on


def changed(key: str, row: Field) -> tuple[JobSpec, JobSpec]:
    """(the context, the context with `key` changed)."""
    context = dict(row.context)
    if "teacher" in context:  # another teacher: its own parameters, at their defaults unless set
        context.setdefault("teacher_params", {})
    before = dataclasses.replace(BASE, **context)
    table, _, name = key.rpartition(".")
    if not table:
        return before, dataclasses.replace(before, **{key: row.value})
    if table == "teacher_params":
        params = {**dict(before.teacher_params), name: row.value}
        return before, dataclasses.replace(before, teacher_params=params)
    sub = dataclasses.replace(getattr(before, table), **{name: row.value})
    return before, dataclasses.replace(before, **{table: sub})


@functools.cache
def rows_in_process(spec: JobSpec) -> str:
    """job_rows evaluated in this process, once per spec: most keys' context is BASE itself,
    whose rows every key compares with (the module's micro jobs halve)."""
    return job_rows(spec)


def job_rows(spec: JobSpec, pool: EvalPool | None = None) -> str:
    """Every CMDP step's record and the final evaluation, printed exactly."""
    steps = list(curriculum.run(spec, pool=pool))
    state, records = steps[-1][0], [record for _, record in steps]
    with np.printoptions(precision=17, threshold=1_000_000):
        return repr((records, curriculum.final_evaluation(state, spec, pool)))


def simulated_student(spec: JobSpec) -> SimulatedStudent:
    """The documented simulated student on the job's teacher tasks, learning ten times as fast
    so that 24 steps move its skills."""
    by_name = {name: (family, name, 10 * rate) for family, name, rate in TASKS}
    return SimulatedStudent(tasks=tuple(by_name[name] for name in teacher_tasks(spec)))


def teacher_behaviour(spec: JobSpec) -> str:
    teacher = curriculum.initial_state(spec).teacher
    if spec.teacher == "ppo" and spec.observation == "pca":
        # the simulated student has no weights to project: the fitted basis is what it reads
        return repr((teacher.pca_basis.mean.tolist(), teacher.pca_basis.components.tolist()))
    run = simulate(teacher, simulated_student(spec), SIMULATED_STEPS, spec.seed, spec=spec)
    return repr((run.chosen, [p.tolist() for p in run.probabilities]))


def answer(consumer: str, spec: JobSpec, key: str) -> Any:
    if consumer == "id":
        return spec.job_id
    if consumer == "cost":
        return job_core_seconds(spec)
    if consumer == "job":
        return rows_in_process(spec)
    if consumer == "teacher":
        return teacher_behaviour(spec)
    raise AssertionError(consumer)


def test_every_field_is_placed():
    """The table lists exactly the spec's keys: a new field fails here until it is placed."""
    keys = [k for k in JobSpec().flat() if not k.startswith("teacher_params.")]
    thesis_teachers = [f"teacher_params.{k}" for k in top_level_keys()]
    assert sorted(FIELDS) == sorted([*keys, "teacher_params", *thesis_teachers])
    for key, row in FIELDS.items():
        assert row.consumers <= set(CONSUMERS), key


@pytest.mark.parametrize("key", [k for k in FIELDS if k != "teacher_params"] + ["teacher_params"])
def test_the_experiment_can_set_it(key):
    # a thesis teacher's parameter has its alias (`alpha`) besides teacher_params.alpha
    settable = key.removeprefix("teacher_params.") in parameter_names() or key == "teacher_params"
    assert settable == ("dsl" in FIELDS[key].consumers), key


@pytest.fixture(scope="module")
def pool():
    with EvalPool(2) as shared:
        yield shared


# the CNN student's micro jobs take 18 s of the module's 45, the reference backend's 3-6 s (a
# fresh clone's first MiniGrid levels), and the gymnasium suite's (minigrid's Python objects,
# partial views) 4-8 s: in the slow part
SLOW_KEYS = ("student.network", "backend", "task_definitions")


@pytest.mark.parametrize(
    "key", [pytest.param(k, marks=pytest.mark.slow) if k in SLOW_KEYS else k for k in FIELDS]
)
def test_the_consumers_that_must_see_it_do(key, pool):
    """Listed consumers give another answer once `key` changes; the others the same one."""
    torch.set_num_threads(1)
    row = FIELDS[key]
    skipped = dict(row.unchecked)
    before, after = (None, None) if row.value is None else changed(key, row)
    for consumer in CONSUMERS:
        if consumer == "dsl" or consumer in skipped:
            continue
        first, second = answer(consumer, before, key), answer(consumer, after, key)
        if consumer in row.consumers:
            assert first != second, f"{key}: {consumer} does not see the change"
        else:
            assert first == second, (
                f"{key}: {consumer} changes, but the table says it reads nothing of it"
            )
    if "job" not in skipped:  # a shard sees what the job's own process sees
        assert job_rows(after, pool) == rows_in_process(after), f"{key}: a shard does not see it"


@pytest.mark.parametrize("key", ["student.micro_batch", "teacher_ppo.micro_batch"])
def test_micro_batch_reaches_the_update_of_its_network(key, monkeypatch):
    """What the rows cannot show on every CPU (ROUNDING_ONLY): each PPO update of the job, and
    of the teacher on the simulated student, gets the network's own micro_batch: the student's
    minibatches (16 samples) the student's, the teacher's (2) the teacher's, the other 0."""
    seen: list[tuple[int, int]] = []
    real = ppo._minibatch_losses

    def spy(model, batch, idx, advantages, config):
        seen.append((idx.shape[0], config.micro_batch))
        return real(model, batch, idx, advantages, config)

    monkeypatch.setattr(ppo, "_minibatch_losses", spy)
    _, after = changed(key, dataclasses.replace(FIELDS[key], context=PPO))  # both networks
    job_rows(after)
    if key.startswith("teacher_ppo."):
        teacher_behaviour(after)
    student, teacher = BASE.student.minibatch_size, after.teacher_ppo.minibatch_size
    assert student != teacher  # the sizes tell the two networks' updates apart
    by_size = {size: {m for s, m in seen if s == size} for size in (student, teacher)}
    value = FIELDS[key].value
    assert by_size == {student: {value if key.startswith("student.") else 0},
                       teacher: {value if key.startswith("teacher_ppo.") else 0}}  # fmt: skip
    assert {s for s, _ in seen} == {student, teacher}  # no other update ran
