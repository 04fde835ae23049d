"""Grid expansion: axes, scalars, exclude/include rules, layering, scale presets, dedupe."""

import pytest

from tscl.experiments.parser import Document, expand, locate
from tscl.experiments.spec import JobSpec
from tscl.foundation.errors import DSLError


def jobs_of(text: str, scale: str | None = None):
    return expand(Document.parse(text), scale)


def axes(jobs, *keys):
    return [tuple(_get(j.spec, k) for k in keys) for j in jobs]


def _get(spec, key):
    node = spec
    for part in key.split("."):
        node = getattr(node, part)
    return node


def test_lists_are_axes_and_the_grid_is_their_product_in_document_order():
    jobs = jobs_of(
        """
        [experiment.a]
        task = ["Empty-5x5", "DoorKey-5x5"]
        seed = [1, 2, 3]
        eval_episodes = 7
        """
    )
    assert axes(jobs, "task", "seed") == [
        ("Empty-5x5", 1), ("Empty-5x5", 2), ("Empty-5x5", 3),
        ("DoorKey-5x5", 1), ("DoorKey-5x5", 2), ("DoorKey-5x5", 3),
    ]  # fmt: skip
    assert {j.spec.eval_episodes for j in jobs} == {7}
    assert all(j.experiments == ("a",) for j in jobs)


def test_sub_table_parameters_can_be_axes_and_list_values_are_wrapped():
    jobs = jobs_of(
        """
        [experiment.a]
        student.learning_rate = [0.001, 0.0003]
        student.hidden_sizes = [[64, 64]]
        [experiment.a.teacher_ppo]
        epochs = 8
        """
    )
    assert axes(jobs, "student.learning_rate") == [(0.001,), (0.0003,)]
    assert {j.spec.student.hidden_sizes for j in jobs} == {(64, 64)}
    assert {j.spec.teacher_ppo.epochs for j in jobs} == {8}


def test_exclude_drops_every_combination_it_matches_partially():
    jobs = jobs_of(
        """
        [experiment.a]
        task = ["Empty-5x5", "DoorKey-5x5"]
        seed = [1, 2]
        exclude = [{task = "DoorKey-5x5", seed = 2}, {seed = 3}]
        """
    )
    assert axes(jobs, "task", "seed") == [("Empty-5x5", 1), ("Empty-5x5", 2), ("DoorKey-5x5", 1)]


def test_include_extends_matching_combinations_or_adds_a_new_one():
    jobs = jobs_of(
        """
        [experiment.a]
        task = ["Empty-5x5", "DoorKey-5x5"]
        seed = [1]
        include = [
          # matches the DoorKey job (task is an axis): adds a learning rate to it only
          {task = "DoorKey-5x5", student = {learning_rate = 0.001}},
          # matches no combination (seed 9 is not on the axis): a new job
          {task = "FourRooms", seed = 9},
          # names no axis: extends every combination
          {eval_episodes = 7},
        ]
        """
    )
    assert axes(jobs, "task", "seed", "student.learning_rate", "eval_episodes") == [
        ("Empty-5x5", 1, 3e-4, 7),
        ("DoorKey-5x5", 1, 0.001, 7),
        ("FourRooms", 9, 3e-4, 7),
    ]


def test_layers_defaults_experiment_then_scale_win_in_that_order():
    text = """
    [defaults]
    eval_episodes = 50
    alpha = 0.9
    [scale.quick]
    teacher_steps = 3
    eval_episodes = 2
    [experiment.a]
    teacher = "ppo"
    alpha = 0.1
    """
    (job,) = jobs_of(text, "quick")
    assert (
        job.spec.teacher_parameter("alpha"),
        job.spec.eval_episodes,
        job.spec.teacher_steps,
    ) == (0.1, 2, 3)
    assert job.spec.scale == "quick"
    (thesis,) = jobs_of(text, "thesis")  # tscl's thesis preset: its budgets win
    assert thesis.spec.scale == "thesis" and thesis.spec.teacher_steps == 1000
    assert thesis.spec.eval_episodes == 100
    # No --scale: no preset, and the job is not labelled the thesis's (its budget may be anything).
    (unscaled,) = jobs_of(text)
    assert unscaled.spec.scale == "none" and unscaled.spec.teacher_steps == 1000
    assert unscaled.job_id != thesis.job_id
    (named,) = jobs_of(text, "none")  # `--scale none` names the same jobs
    assert named.job_id == unscaled.job_id
    with pytest.raises(DSLError, match="'none' is reserved"):
        jobs_of(text + "[scale.none]\n")
    # Built-in defaults are the thesis's tables.
    assert thesis.spec.student == JobSpec().student and thesis.spec.student.learning_rate == 3e-4


def test_identical_jobs_of_two_experiments_are_one_job():
    jobs = jobs_of(
        """
        [experiment.a]
        task = ["Empty-5x5", "DoorKey-5x5"]
        [experiment.b]
        task = ["DoorKey-5x5", "FourRooms"]
        """
    )
    assert axes(jobs, "task") == [("Empty-5x5",), ("DoorKey-5x5",), ("FourRooms",)]
    assert jobs[1].experiments == ("a", "b")


def test_the_repository_experiments_file_expands_at_every_scale():
    from pathlib import Path

    document = Document.load(Path(__file__).parent.parent / "experiments.toml")
    for scale in ("smoke", "mini", "thesis"):
        jobs = expand(document, scale)
        assert jobs and {j.spec.scale for j in jobs} == {scale}
    assert {j.spec.task for j in expand(document, "smoke")} >= {"Empty-5x5", "KeyCorridor-S6R3"}


def test_expansion_is_pure():
    text = '[experiment.a]\ntask = ["Empty-5x5", "DoorKey-5x5"]\nseed = [1, 2]\n'
    assert [j.job_id for j in jobs_of(text)] == [j.job_id for j in jobs_of(text)]


@pytest.mark.parametrize("scale", ["smoke", None])
def test_unknown_scale_is_an_error_listing_the_defined_ones(scale):
    from tscl.foundation.errors import DSLError

    text = "[scale.smoke]\nteacher_steps = 1\n[experiment.a]\nseed = 1\n"
    if scale is None:
        with pytest.raises(
            DSLError,
            match=r"unknown scale 'huge'; tscl's: smoke, mini, thesis; the file's own: smoke",
        ):
            jobs_of(text, "huge")
    else:
        (job,) = jobs_of(text, scale)  # the file's own smoke replaces tscl's, wholly
        assert job.spec.teacher_steps == 1 and job.spec.student_steps == 10000


def test_tscls_presets_apply_to_every_file_and_label_only_what_they_set():
    text = '[experiment.a]\nteacher = "uniform"\nteacher_steps = 20\n'
    (mini,) = jobs_of(text, "mini")  # tscl's mini preset, though the file defines none
    assert (mini.spec.scale, mini.spec.teacher_steps, mini.spec.eval_episodes) == ("mini", 40, 10)
    (thesis,) = jobs_of(text, "thesis")  # the preset wins over the file's 20 steps
    assert (thesis.spec.scale, thesis.spec.teacher_steps) == ("thesis", 1000)
    (unscaled,) = jobs_of(text)
    assert (unscaled.spec.scale, unscaled.spec.teacher_steps) == ("none", 20)


def test_a_football_job_gets_the_football_student_of_tab_fixed_hyperparameters():
    (job,) = jobs_of('[experiment.a]\nsuite = "football"\nteacher = "uniform"\n')
    student = job.spec.student
    assert (student.learning_rate, student.discount, student.entropy_loss_coefficient) == (
        0.0011879, 0.997, 0.00155,
    )  # fmt: skip
    assert (student.gradient_norm_clip, student.value_loss_coefficient) == (0.76, 0.5)
    assert (student.gae_lambda, student.clipping_range, student.normalize_advantage) == (
        0.95, 0.115, True,
    )  # fmt: skip
    assert (student.minibatches, student.epochs) == (4, 2)
    assert (student.unroll_length, student.number_of_actors) == (512, 40)
    assert student.network == "gfootball-cnn"
    assert job.spec.backend == "" and job.spec.target == "11 vs 11 hard"


def test_experiment_values_override_the_suite_defaults_and_backend_changes_the_id():
    text = '[experiment.a]\nsuite = "football"\nbackend = ["envpool", "gfootball"]\n'
    text += "student.learning_rate = 0.01\n"
    jobs = jobs_of(text)
    assert {j.spec.student.learning_rate for j in jobs} == {0.01}
    assert axes(jobs, "backend") == [("envpool",), ("gfootball",)]
    assert len({j.job_id for j in jobs}) == 2
    # a grid-world job keeps the grid-world student
    (grid,) = jobs_of('[experiment.a]\ntask = "Empty-5x5"\n')
    assert grid.spec.student.learning_rate == 3e-4 and grid.spec.student.network == "mlp"


def test_the_football_grid_of_tab_gfootball_results():
    from pathlib import Path

    document = Document.load(Path(__file__).parent.parent / "experiments.toml")
    jobs = [j for j in expand(document, "thesis") if j.spec.suite == "football"]
    columns = sorted((j.spec.teacher, j.spec.observation) for j in jobs if j.spec.teacher == "ppo")
    assert columns == sorted(("ppo", o) for o in ("rh", "ptr", "lp", "alp", "ema", "fs-ema"))
    assert sorted(j.spec.teacher for j in jobs if j.spec.teacher != "ppo") == [
        "lp", "thompson", "uniform", "window",
    ]  # fmt: skip
    assert {(j.spec.transfer, j.spec.reward, j.spec.seed) for j in jobs} == {
        ("policy", "source", 1)
    }
    assert {(j.spec.teacher_steps, j.spec.eval_episodes, j.spec.episode_limit) for j in jobs} == {
        (1000, 100, 0)
    }


def test_the_ends_of_every_checked_range_are_accepted():
    """[0, 1] includes both ends, non-negative includes 0: the checks refuse only outside."""
    (job,) = jobs_of(
        """
        [experiment.a]
        teacher = "ppo"
        alpha = 0.0
        fast_alpha = 1.0
        final_eval_seeds = 0
        episode_limit = 0
        student.micro_batch = 0
        student.discount = 1.0
        student.learning_rate = 1e-9
        student.normalize_advantage = false
        teacher_ppo.linear_learning_rate_schedule = true
        """
    )
    spec = job.spec
    assert (spec.teacher_parameter("alpha"), spec.teacher_parameter("fast_alpha")) == (0, 1)
    assert spec.final_eval_seeds == 0
    assert (spec.episode_limit, spec.student.micro_batch, spec.student.discount) == (0, 0, 1.0)
    assert spec.student.learning_rate == 1e-9
    assert spec.student.normalize_advantage is False
    assert spec.teacher_ppo.linear_learning_rate_schedule is True
    for epsilon in (0, 1):
        (lp,) = jobs_of(f'[experiment.a]\nteacher = "lp"\nepsilon = {epsilon}\n')
        assert lp.spec.teacher_parameter("epsilon") == epsilon


def test_task_lists_of_the_suite_are_kept_in_order():
    (job,) = jobs_of(
        """
        [experiment.a]
        teacher = "sequence"
        tasks = ["DoorKey-5x5", "Empty-5x5", "FourRooms"]
        eval_tasks = ["FourRooms", "Empty-5x5", "DoorKey-5x5", "Empty-6x6"]
        sequence = ["Empty-5x5", "DoorKey-5x5", "Empty-5x5"]
        """
    )
    assert job.spec.tasks == ("DoorKey-5x5", "Empty-5x5", "FourRooms")
    assert job.spec.eval_tasks == ("FourRooms", "Empty-5x5", "DoorKey-5x5", "Empty-6x6")
    # repeats allowed
    assert job.spec.teacher_parameter("sequence") == ("Empty-5x5", "DoorKey-5x5", "Empty-5x5")


def test_one_sample_per_minibatch_is_the_largest_number_of_minibatches_accepted():
    """A batch of 2 actors x 4 steps = 8 samples splits into at most 8 minibatches of one."""
    student = "student = {number_of_actors = 2, unroll_length = 4, minibatches = %d}"
    (job,) = jobs_of(f'[experiment.a]\nteacher = "uniform"\n{student % 8}\n')
    assert job.spec.student.minibatches == job.spec.student.batch_size == 8
    with pytest.raises(DSLError, match="9 minibatches exceed the batch of 8 samples"):
        jobs_of(f'[experiment.a]\nteacher = "uniform"\n{student % 9}\n')


def test_an_integer_where_a_number_is_expected_is_the_same_job_as_its_float():
    """`alpha = 1` and `alpha = 1.0` mean the same: the value is stored as a float, so the
    job id (a hash of the spec's JSON, where 1 and 1.0 differ) is the same."""
    (written_int,) = jobs_of('[experiment.a]\nteacher = "ppo"\nalpha = 1\n')
    (written_float,) = jobs_of('[experiment.a]\nteacher = "ppo"\nalpha = 1.0\n')
    assert type(written_int.spec.teacher_parameter("alpha")) is float
    assert written_int.job_id == written_float.job_id


def test_a_curriculum_over_a_subset_need_not_contain_the_single_task_default():
    """`task` only matters to `none` jobs: a curriculum over tasks that leave out the default
    task (JobSpec.task) is valid."""
    assert JobSpec.task not in ("DoorKey-5x5", "FourRooms")
    (job,) = jobs_of('[experiment.a]\nteacher = "uniform"\ntasks = ["DoorKey-5x5", "FourRooms"]\n')
    assert job.spec.tasks == ("DoorKey-5x5", "FourRooms")


def test_every_scale_is_checked_even_when_another_one_runs():
    """A typo in [scale.thesis] is reported while running at no scale or another scale,
    before anyone starts the thesis-scale run it would break."""
    text = '[scale.quick]\nseed = 1\n[scale.thesis]\nstep = 3\n[experiment.a]\nteacher = "none"\n'
    for scale in (None, "quick"):
        with pytest.raises(DSLError) as caught:
            jobs_of(text, scale)
        assert (caught.value.line, caught.value.key) == (4, "scale.thesis.step")


def test_a_text_without_a_path_is_reported_as_experiments_toml():
    with pytest.raises(DSLError) as caught:
        expand(Document.parse("[experiment.a]\nseed = true\n"))
    assert str(caught.value).startswith("experiments.toml:2: experiment.a.seed:")


def test_unknown_keys_list_what_is_allowed_where_they_are():
    """An experiment also takes description, exclude and include; [defaults] and
    [scale.NAME] do not."""
    with pytest.raises(DSLError) as in_experiment:
        jobs_of("[experiment.a]\nsed = 1\n")
    with pytest.raises(DSLError) as in_defaults:
        jobs_of("[defaults]\nsed = 1\n[experiment.a]\nseed = 1\n")
    with pytest.raises(DSLError) as in_a_scale:
        jobs_of("[scale.quick]\nsed = 1\n[experiment.a]\nseed = 1\n")
    assert in_a_scale.value.message == in_defaults.value.message
    allowed = in_experiment.value.message.split("; allowed: ")[1].split(", ")
    assert allowed[:2] == ["suite", "backend"]
    assert {"description", "exclude", "include", "resources", "student"} <= set(allowed)
    in_defaults_allowed = in_defaults.value.message.split("; allowed: ")[1]
    assert in_defaults_allowed.split(", ") == [
        key for key in allowed if key not in ("description", "exclude", "include")
    ]


LOCATED = """\
[experiment.a]
seed = [1, 2]
student = {minibatches = 3}

[experiment.b.student]
learning_rate = 0.1
[[experiment.a.include]]
seed = 3
[[experiment.a.include]]
seed = 4
"""


@pytest.mark.parametrize(
    ("path", "line"),
    [
        (("experiment", "a", "seed"), 2),  # a key: its assignment
        (("experiment", "a", "student", "minibatches"), 3),  # inside an inline table
        (("experiment", "b", "student", "learning_rate"), 6),
        (("experiment", "a", "teacher"), 1),  # not written: its table's header, not a later one
        (("experiment", "a", "include"), 7),  # the first of the entries
        (("defaults", "seed"), None),  # nothing encloses it: no line
    ],
)
def test_an_error_is_located_on_the_line_that_defines_its_key(path, line):
    """Lines counted by hand in LOCATED."""
    assert locate(LOCATED, path) == line
