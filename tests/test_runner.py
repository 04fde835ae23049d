"""One job through the fold and the store: records, resume, failure."""

import dataclasses
import io

import numpy as np
import pytest
import torch
from helpers import all_rows, assert_same_state

from tscl.experiments.spec import JobSpec
from tscl.job import loop as curriculum
from tscl.job.migrations import final_models_of_checkpoint, migrate_checkpoint, migrate_final_models
from tscl.job.runner import DONE, DONE_ELSEWHERE, FAILED, run_job
from tscl.job.store import JobStore, connect
from tscl.rl.config import StudentConfig

SMALL = StudentConfig(number_of_actors=2, unroll_length=32, hidden_sizes=(32,))


def small_spec(**changes) -> JobSpec:
    base = JobSpec(
        task="Empty-5x5",
        teacher_steps=3,
        student_steps=64,
        eval_episodes=1,
        final_eval_seeds=1,
        student=SMALL,
        scale="test",
    )
    return dataclasses.replace(base, **changes)


def test_a_job_records_every_step_and_the_final_evaluation(tmp_path):
    spec = small_spec(eval_every=2)
    assert run_job(spec, tmp_path, ("exp",)) == DONE
    db = connect(tmp_path)
    job = db.execute("SELECT status, experiment, steps_done, task, seed, spec FROM jobs").fetchone()
    assert (
        job[:5] == ("done", "exp", 3, "Empty-5x5", 0)
        and JobSpec.from_dict(__import__("json").loads(job[5])) == spec
    )
    assert db.execute(
        "SELECT step, task, total_student_steps FROM steps ORDER BY step"
    ).fetchall() == [
        (0, "Empty-5x5", 64),
        (1, "Empty-5x5", 128),
        (2, "Empty-5x5", 192),
    ]
    # eval_every=2: evaluated after step 1 and after the last step (2), on all 18 tasks
    assert db.execute(
        "SELECT step, count(*) FROM evals GROUP BY step ORDER BY step"
    ).fetchall() == [
        (1, 18),
        (2, 18),
    ]
    assert db.execute("SELECT count(*) FROM train").fetchone() == (3,)
    assert db.execute("SELECT count(*), min(eval_seed) FROM final").fetchone() == (18, 0)
    rewards = db.execute("SELECT step, teacher_reward FROM steps ORDER BY step").fetchall()
    assert rewards[0][1] is None  # not evaluated: no reward
    total = db.execute("SELECT sum(mean_return) FROM evals WHERE step = 2").fetchone()[0]
    assert rewards[2][1] == pytest.approx(total)  # source reward = sum over tasks
    probabilities = db.execute("SELECT action_probabilities FROM steps WHERE step = 0").fetchone()[
        0
    ]
    assert probabilities[0] == 1.0 and sum(probabilities) == 1.0 and len(probabilities) == 18
    # Running it again does nothing, and says another run finished it.
    assert run_job(spec, tmp_path) == DONE_ELSEWHERE
    assert db.execute("SELECT count(*) FROM steps").fetchone() == (3,)


def test_resuming_from_a_checkpoint_repeats_the_uninterrupted_fold_bit_for_bit():
    spec = small_spec(teacher_steps=4)
    straight_state = curriculum.initial_state(spec)
    straight = [r for _, r in curriculum.run(spec, straight_state)]

    state = curriculum.initial_state(spec)
    first = [curriculum.step(state, spec) for _ in range(2)]
    buffer = io.BytesIO()
    torch.save(curriculum.state_dict(state), buffer)
    buffer.seek(0)
    resumed_state = curriculum.load_state(spec, torch.load(buffer, weights_only=False))
    rest = [r for _, r in curriculum.run(spec, resumed_state)]

    for a, b in zip(straight, first + rest, strict=True):
        assert (a.step, a.task, a.total_student_steps, a.evals) == (
            b.step,
            b.task,
            b.total_student_steps,
            b.evals,
        )
        np.testing.assert_equal(dataclasses.astuple(a.train), dataclasses.astuple(b.train))
    for pa, pb in zip(
        straight_state.student.model.parameters(),
        resumed_state.student.model.parameters(),
        strict=True,
    ):
        assert torch.equal(pa, pb)


def test_a_failing_job_is_recorded_with_its_error_and_keeps_its_rows(tmp_path, monkeypatch):
    spec = small_spec(teacher_steps=3)
    real_step = curriculum.step

    def failing_step(state, spec, eval_tasks=None, pool=None):
        if state.step == 2:
            raise RuntimeError("simulated divergence")
        return real_step(state, spec, eval_tasks, pool)

    monkeypatch.setattr(curriculum, "step", failing_step)
    assert run_job(spec, tmp_path) == FAILED
    row = JobStore(tmp_path, spec.job_id).job_row()
    assert row["status"] == "failed" and row["error"] == "RuntimeError: simulated divergence"
    assert row["steps_done"] == 2
    assert connect(tmp_path).execute("SELECT count(*) FROM steps").fetchone() == (2,)
    assert "simulated divergence" in (tmp_path / "jobs" / spec.job_id / "log.txt").read_text()

    monkeypatch.setattr(curriculum, "step", real_step)  # the bug is fixed: the rerun resumes
    assert run_job(spec, tmp_path) == DONE
    assert connect(tmp_path).execute("SELECT count(*) FROM steps").fetchone() == (3,)
    assert "resuming job" in (tmp_path / "jobs" / spec.job_id / "log.txt").read_text()


def test_a_resumed_jobs_row_keeps_its_first_start_and_sums_its_attempts(tmp_path, monkeypatch):
    """docs/store.md, "jobs": started_at is the first attempt's, wall_s the sum of the attempts'
    times, attempts counts them, and the versions are the latest attempt's."""
    import json
    import time

    from tscl import ALGORITHM_VERSION, __version__

    spec = small_spec(teacher_steps=4)
    real_step = curriculum.step

    def slow_then_failing(state, spec, eval_tasks=None, pool=None):
        if state.step == 2:
            raise RuntimeError("simulated divergence")
        time.sleep(0.3)  # each attempt's time must show in wall_s
        return real_step(state, spec, eval_tasks, pool)

    monkeypatch.setattr(curriculum, "step", slow_then_failing)
    assert run_job(spec, tmp_path) == FAILED
    first = JobStore(tmp_path, spec.job_id).job_row()
    assert (first["attempts"], first["steps_done"], first["status"]) == (1, 2, "failed")
    assert first["wall_s"] >= 0.6 and first["finished_at"] is not None

    monkeypatch.setattr(curriculum, "step", real_step)
    time.sleep(1.1)  # started_at has whole seconds: a second attempt's own start would differ
    began = time.monotonic()
    assert run_job(spec, tmp_path) == DONE
    second_attempt = time.monotonic() - began
    row = JobStore(tmp_path, spec.job_id).job_row()
    assert row["status"] == "done" and row["error"] is None and row["attempts"] == 2
    assert row["started_at"] == first["started_at"] < row["finished_at"]
    assert 0 < row["wall_s"] - first["wall_s"] <= second_attempt
    assert (row["tscl_version"], row["algorithm_version"]) == (__version__, ALGORITHM_VERSION)
    assert set(json.loads(row["versions"])) >= {"python", "torch", "numpy", "minigrid"}

    # a third run of a done job changes nothing
    assert run_job(spec, tmp_path) == DONE_ELSEWHERE
    assert JobStore(tmp_path, spec.job_id).job_row() == row


def test_a_busy_job_is_not_run_twice(tmp_path):
    spec = small_spec()
    with JobStore(tmp_path, spec.job_id).lock() as acquired:
        assert acquired
        # flock is per open file description: a second open in this process conflicts too
        assert run_job(spec, tmp_path) == "busy"
    assert not (tmp_path / "jobs" / spec.job_id / "job.parquet").exists()


@pytest.mark.parametrize(
    "changes",
    [
        {"teacher": "ppo", "observation": "rh", "transfer": "both"},
        {
            "teacher": "ppo",
            "observation": "ptr",
            "teacher_ppo": dataclasses.replace(
                JobSpec().teacher_ppo, network="lstm", unroll_length=2
            ),
        },
        {
            "teacher": "ppo",
            "observation": "lp",
            "teacher_ppo": dataclasses.replace(
                JobSpec().teacher_ppo,
                shared_torso=False,
                value_normalization=True,
                unroll_length=2,
            ),
        },
        {
            "teacher": "ppo",
            "observation": "ema",
            "teacher_ppo": dataclasses.replace(
                JobSpec().teacher_ppo,
                network="per-task",
                discount=0.0,
                unroll_length=2,
                value_normalization=True,
            ),
        },
        {"teacher": "thompson", "transfer": "reward"},
        {
            "teacher": "sequence",
            "teacher_params": {
                "sequence": ("Empty-5x5", "DoorKey-5x5"),
                "switch_rule": "threshold",
                "switch_threshold": 0.0,
            },
        },
    ],
    ids=[
        "ppo-rh-both",
        "ppo-lstm",
        "ppo-separate-normalised",
        "ppo-per-task",
        "thompson-reward",
        "sequence-threshold",
    ],
)
def test_every_teacher_and_transfer_resumes_bit_for_bit(changes):
    spec = small_spec(teacher_steps=5, **changes)
    straight = [r for _, r in curriculum.run(spec)]
    state = curriculum.initial_state(spec)
    first = [curriculum.step(state, spec) for _ in range(3)]
    buffer = io.BytesIO()
    torch.save(curriculum.state_dict(state), buffer)
    buffer.seek(0)
    rest = [
        r
        for _, r in curriculum.run(
            spec, curriculum.load_state(spec, torch.load(buffer, weights_only=False))
        )
    ]
    for a, b in zip(straight, first + rest, strict=True):
        assert (a.task, a.evals) == (b.task, b.evals)
        np.testing.assert_array_equal(a.action_probabilities, b.action_probabilities)
        np.testing.assert_array_equal(a.teacher_observation, b.teacher_observation)
        np.testing.assert_array_equal(  # NaN where no update: equal as arrays
            list(a.teacher_diagnostics.values()), list(b.teacher_diagnostics.values())
        )
        assert a.teacher_diagnostics.keys() == b.teacher_diagnostics.keys()


# 3.7 s alone, 4-5.4 s in the quick part on an AMD EPYC vCPU: in the slow part
@pytest.mark.slow
def test_the_steps_table_shows_the_teachers_distribution_and_the_ppo_teachers_updates(tmp_path):
    """Every job stores its teacher's entropy and largest probability per step (uniform: the
    most spread, log 18; none: one task); the PPO teacher also its value estimate every step
    and its update's KL and clip fraction on the steps that complete one (unroll 2: odd)."""
    import math

    ppo = small_spec(teacher="ppo", teacher_steps=4, teacher_ppo=dataclasses.replace(
        JobSpec().teacher_ppo, unroll_length=2))  # fmt: skip
    for spec in (ppo, small_spec(teacher="uniform"), small_spec()):
        assert run_job(spec, tmp_path) == DONE
    db = connect(tmp_path)
    rows = db.execute(
        "SELECT j.teacher, s.step, s.teacher_entropy, s.teacher_max_probability, "
        "s.teacher_value, s.teacher_approx_kl, s.teacher_clip_fraction "
        "FROM steps s JOIN jobs j USING (job_id) ORDER BY j.teacher, s.step"
    ).fetchall()
    by_teacher: dict = {}
    for teacher, *values in rows:
        by_teacher.setdefault(teacher, []).append(values)
    for _, entropy, largest, *diagnostics in by_teacher["uniform"]:
        assert entropy == pytest.approx(math.log(18)) and largest == pytest.approx(1 / 18)
        assert diagnostics == [None, None, None]
    assert all(row[1:] == [0.0, 1.0, None, None, None] for row in by_teacher["none"])
    for step, entropy, largest, value, kl, clip in by_teacher["ppo"]:
        probabilities = db.execute(
            "SELECT action_probabilities FROM steps s JOIN jobs j USING (job_id) "
            "WHERE j.teacher = 'ppo' AND s.step = ?", [step]).fetchone()[0]  # fmt: skip
        assert largest == max(probabilities) and 0 < entropy <= math.log(18) + 1e-12
        assert value is not None
        assert (kl is not None and clip is not None) == (step % 2 == 1)


@pytest.mark.slow
def test_a_job_evaluated_on_two_processes_writes_the_same_rows(tmp_path):
    """Sharded evaluation (tscl/rl/eval_shards.py) is a way of computing: same rows."""
    spec = small_spec(teacher="uniform", eval_episodes=3)
    assert run_job(spec, tmp_path / "one") == DONE
    assert run_job(spec, tmp_path / "two", eval_processes=2) == DONE
    assert all_rows(tmp_path / "one") == all_rows(tmp_path / "two")
    log = (JobStore(tmp_path / "two", spec.job_id).dir / "log.txt").read_text()
    assert "evaluating on 2 process(es)" in log


@pytest.mark.parametrize("transfer", ["policy", "both"])
def test_the_final_models_round_trip_from_a_state_and_from_a_full_checkpoint(transfer):
    """What a finished job keeps (`final_models`), what `tscl prune` derives from an older
    store's checkpoint, and that checkpoint itself load back as the same student and v_prev
    (None without shaping)."""
    spec = small_spec(teacher_steps=2, transfer=transfer, final_eval_seeds=0)
    state = curriculum.initial_state(spec)
    for _ in curriculum.run(spec, state):
        pass
    saved = curriculum.final_models(state)
    checkpoint = curriculum.state_dict(state)  # the student's entry holds its optimizer too
    from_checkpoint = final_models_of_checkpoint(checkpoint)
    for models in (saved, from_checkpoint, migrate_final_models(checkpoint)):
        student, previous = curriculum.load_final_models(spec, models)
        assert_same_state(student.state_dict(), state.student.model.state_dict())
        if transfer == "policy":
            assert previous is None and models["previous_value"] is None
        else:
            assert_same_state(previous.state_dict(), state.previous_value.state_dict())
            assert not any(p.requires_grad for p in previous.parameters())  # frozen


def test_learning_curve_evaluates_every_interval_on_the_asked_tasks():
    progress = []
    curve = list(
        curriculum.learning_curve(
            "Empty-5x5", 64, 32, eval_episodes=2, seed=3, student=small_spec(), tasks=["Empty-6x6"],
            progress=lambda done, total: progress.append((done, total)),
        )
    )  # fmt: skip
    assert [p.total_student_steps for p in curve] == [
        64,
        128,
    ]  # 2 points of one 64-step rollout each
    assert all([e.task for e in p.evals] == ["Empty-6x6"] for p in curve)
    assert all(e.episodes == 2 for p in curve for e in p.evals)
    assert progress == [(0, 2), (1, 2), (2, 2)]


def test_the_final_evaluation_uses_each_evaluation_seeds_documented_seed():
    """Evaluation seed k of the final evaluation evaluates with
    int_seeds(spec.seed, "final-eval", k)[0] (docs/evaluation.md): recomputed here with
    `evaluate` directly, and the two seeds' episodes differ."""
    from tscl.experiments.spec import evaluation_tasks, resolve
    from tscl.foundation.seeding import int_seeds
    from tscl.rl.evaluate import evaluate

    spec = small_spec(teacher_steps=1, final_eval_seeds=2, eval_episodes=4, seed=5)
    state = curriculum.initial_state(spec)
    for _ in curriculum.run(spec, state):
        pass
    final = curriculum.final_evaluation(state, spec)
    expected = [
        (k, result)
        for k in range(2)
        for result in evaluate(
            state.student.model, resolve(spec).suite, evaluation_tasks(spec), 4,
            int_seeds(5, "final-eval", k, count=1)[0],
        )
    ]  # fmt: skip
    assert [(k, r.task, (r.mean_return, r.std_return)) for k, r in final] == [
        (k, r.task, (r.mean_return, r.std_return)) for k, r in expected
    ]
    by_seed = [[(r.mean_return, r.std_return) for k, r in final if k == seed] for seed in (0, 1)]
    assert by_seed[0] != by_seed[1]


def test_a_learning_curve_is_the_single_task_job_of_its_arguments():
    """learning_curve(task, steps, interval, seed=...) evaluates what the `none` job with
    those settings would: the same returns at the same step counts. A learning rate of 0.05
    makes one update change the policy, so the task trained on shows in the returns (training
    on Empty-5x5 instead evaluates differently); without arguments, 100 episodes and seed 0."""
    base = small_spec()
    student = dataclasses.replace(
        base, student=dataclasses.replace(base.student, learning_rate=0.05)
    )

    def curve(task, **arguments):
        return list(
            curriculum.learning_curve(
                task, 64, 64, student=student, tasks=["Empty-5x5"], **arguments
            )
        )

    (point,) = curve("DoorKey-5x5", eval_episodes=2, seed=8)
    spec = JobSpec(
        teacher="none", task="DoorKey-5x5", seed=8, eval_episodes=2, teacher_steps=1,
        student_steps=64, student=student.student, final_eval_seeds=0,
    )  # fmt: skip
    (record,) = [record for _, record in curriculum.run(spec, eval_tasks=["Empty-5x5"])]
    assert point.total_student_steps == record.total_student_steps == 64
    returns = [(e.mean_return, e.std_return) for e in point.evals]
    assert returns == [(e.mean_return, e.std_return) for e in record.evals]
    (other,) = curve("Empty-5x5", eval_episodes=2, seed=8)
    assert [(e.mean_return, e.std_return) for e in other.evals] != returns
    (default,) = curve("DoorKey-5x5")
    assert default.evals[0].episodes == 100
    assert default.evals == curve("DoorKey-5x5", eval_episodes=100, seed=0)[0].evals


def test_a_learning_curve_runs_the_none_job_of_its_suite(monkeypatch):
    """The job a curve runs, whatever the suite: `none` on the task, teacher_steps whole
    intervals, no final evaluation; progress counts whole points."""
    ran = []

    def run(spec, eval_tasks=None):
        ran.append((spec, eval_tasks))
        return iter(())

    monkeypatch.setattr(curriculum, "run", run)
    student = small_spec()
    calls = []
    points = curriculum.learning_curve(
        "academy_empty_goal", 256, 64, suite="football", eval_episodes=3, seed=4,
        student=student, tasks=["academy_empty_goal"], progress=lambda *call: calls.append(call),
    )  # fmt: skip
    assert list(points) == []
    assert ran == [(
        JobSpec(suite="football", teacher="none", task="academy_empty_goal", seed=4,
                eval_episodes=3, teacher_steps=4, student_steps=64, student=student.student,
                final_eval_seeds=0),
        ["academy_empty_goal"],
    )]  # fmt: skip
    assert calls == [(0, 4)] and type(calls[0][1]) is int


@pytest.mark.parametrize(
    ("teacher", "params"),
    [("lp", ()), ("plr", ()), ("plr", (("score", "value_l1"),)), ("learnability", ())],
)
def test_a_cmdp_step_is_its_documented_parts_with_their_documented_seeds(teacher, params):
    """One CMDP step rebuilt here from docs/architecture.md's recipe: the student starts from
    make_student(suite, spec.student, torch_generator(seed, "student-init")); the teacher chooses with
    numpy_generator(seed, "teacher", t); the student trains on that task's environments
    seeded int_seeds(seed, "train-env", t) with torch_generator(seed, "train", t); it is
    evaluated with int_seeds(seed, "eval", t)[0]; the teacher is updated with the history
    (returns and success rates per task) and this step's Training. LP reads the returns, PLR
    the Training's advantages (positive or absolute), learnability the success rates."""
    from contextlib import closing

    from tscl.experiments.spec import evaluation_tasks, resolve, teacher_tasks
    from tscl.foundation.seeding import int_seeds, numpy_generator, torch_generator
    from tscl.rl.evaluate import evaluate
    from tscl.rl.student import make_student, train
    from tscl.teachers.base import Training

    spec = small_spec(teacher=teacher, teacher_params=params, tasks=("Empty-5x5", "DoorKey-5x5"),
                      eval_episodes=3, seed=11, teacher_steps=2)  # fmt: skip
    state, by_hand = curriculum.initial_state(spec), curriculum.initial_state(spec)
    suite, tasks = resolve(spec).suite, teacher_tasks(spec)
    by_hand.student = make_student(suite, spec.student, torch_generator(11, "student-init"))
    for t in range(2):
        record = curriculum.step(state, spec)
        choice = by_hand.teacher.choose(by_hand.history(), numpy_generator(11, "teacher", t))
        seeds = int_seeds(11, "train-env", t, count=spec.student.number_of_actors)
        with closing(suite.make_vec([tasks[choice.task_index]] * len(seeds), seeds)) as env:
            stats = train(by_hand.student, env, 64, torch_generator(11, "train", t))
        evals = evaluate(by_hand.student.model, suite, evaluation_tasks(spec), 3,
                         int_seeds(11, "eval", t, count=1)[0])  # fmt: skip
        by_task = {e.task: e for e in evals}
        by_hand.chosen.append(choice.task_index)
        by_hand.returns.append(np.array([by_task[task].mean_return for task in tasks]))
        by_hand.success_rates.append(np.array([by_task[task].success_rate for task in tasks]))
        training = Training(choice.task_index, stats.env_steps, stats.mean_positive_advantage,
                            stats.mean_absolute_advantage)  # fmt: skip
        by_hand.teacher.update(by_hand.history(training), sum(e.mean_return for e in evals))

        assert (record.step, record.task_index, record.task) == (
            t, choice.task_index, tasks[choice.task_index]
        )  # fmt: skip
        assert record.teacher_reward == sum(e.mean_return for e in evals)
        assert [(e.task, e.mean_return, e.success_rate) for e in record.evals] == [
            (e.task, e.mean_return, e.success_rate) for e in evals
        ]
        np.testing.assert_array_equal(state.returns[-1], by_hand.returns[-1])
        np.testing.assert_array_equal(state.success_rates[-1], by_hand.success_rates[-1])
        assert_same_state(state.student.state_dict(), by_hand.student.state_dict())
        assert_same_state(state.teacher.state_dict(), by_hand.teacher.state_dict())


def test_the_history_before_any_step_is_empty_and_reads_the_students_weights():
    from tscl.teachers.pca import flat_weights

    state = curriculum.initial_state(small_spec())
    history = state.history()
    assert history.chosen == () and history.training is None
    assert history.returns.shape == history.success_rates.shape == (0, 0)
    np.testing.assert_array_equal(history.student_weights(), flat_weights(state.student.model))


def test_a_checkpoint_keeps_the_success_rates_and_an_older_one_reads_as_nan():
    """A checkpoint round-trips the success rates the learnability teacher reads; one written
    before they were kept (no "success_rates" entry) loads them as NaN, like unevaluated steps."""
    spec = small_spec(teacher_steps=2)
    state = curriculum.initial_state(spec)
    for _ in curriculum.run(spec, state):
        pass
    saved = curriculum.state_dict(state)
    loaded = curriculum.load_state(spec, saved)
    np.testing.assert_array_equal(np.array(loaded.success_rates), np.array(state.success_rates))
    assert not np.isnan(np.array(state.success_rates)).all()
    older = {k: v for k, v in saved.items() if k != "success_rates"}
    old = curriculum.load_state(spec, migrate_checkpoint(older))
    assert np.isnan(np.array(old.success_rates)).all()
    assert np.array(old.success_rates).shape == np.array(state.success_rates).shape
    # before the rename (tscl.job.migrations.RENAMED_COLUMNS) the step count was "student_steps"
    renamed = {("student_steps" if k == "total_student_steps" else k): v for k, v in saved.items()}
    resumed = curriculum.load_state(spec, migrate_checkpoint(renamed))
    assert resumed.total_student_steps == state.total_student_steps
    assert migrate_checkpoint(saved) == saved  # today's checkpoint is left as it is
    assert state.total_student_steps == 2 * 64  # two steps of 64 student steps


@pytest.mark.parametrize("suite", ["minigrid", "football"])
def test_a_learning_curve_without_a_student_trains_the_student_a_file_would(suite, monkeypatch):
    """Without `student`, a curve trains the suite's own student: the one the parser gives a
    `teacher = "none"` job of that suite (football's tab:FixedHyperparameters from
    the football suite's defaults, not MiniGrid's tab:studentGWPPO), compared field by field."""
    from tscl.experiments.parser import Document, expand

    ran = []
    monkeypatch.setattr(
        curriculum, "run", lambda spec, eval_tasks=None: ran.append(spec) or iter(())
    )
    (planned,) = expand(Document.parse(f'[experiment.x]\nsuite = "{suite}"\nteacher = "none"\n'))
    list(curriculum.learning_curve(planned.spec.task, 64, 64, suite=suite))
    assert ran[0].student == planned.spec.student
    if suite == "football":
        assert ran[0].student.network == "gfootball-cnn" and ran[0].student.unroll_length == 512


def test_a_learning_curve_without_a_student_uses_the_suites_own():
    """MiniGrid's student (tab:studentGWPPO): 40 actors x 256 steps = 10,240 samples per
    rollout, so a curve of one 10,240-step interval is one point after one rollout."""
    from tscl.experiments.spec import suite_student

    config = suite_student("minigrid")
    batch = config.number_of_actors * config.unroll_length
    assert batch == 10240
    (point,) = curriculum.learning_curve(
        "Empty-5x5", batch, batch, eval_episodes=1, tasks=["Empty-5x5"]
    )
    assert point.total_student_steps == batch
