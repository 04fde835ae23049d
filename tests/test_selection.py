"""Which jobs `--only` picks, and what each job asks of its executor (`resources`)."""

import pytest

from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import UsageError
from tscl.planning.selection import select

GRID = """
[experiment.single]
teacher = "none"
task = ["Empty-5x5", "DoorKey-5x5"]
seed = [1, 2]
resources = {cpus = 2, memory_gb = 1.5}

[experiment.curricula]
teacher = ["uniform", "ppo"]
observation = "ema"  # the observation that reads alpha (another would refuse the axis)
alpha = [0.5, 0.25]
seed = [1, 2]

[experiment.again]
teacher = "none"
task = "Empty-5x5"
seed = 1
resources = {cpus = 4, gpus = 0.5}
"""


@pytest.fixture(scope="module")
def jobs():
    return expand(Document.parse(GRID), None)


def alpha(job):
    return dict(job.spec.teacher_params).get("alpha")


def picked(jobs, *only):
    """(teacher, task or alpha, seed) of the selected jobs, in plan order."""
    return [
        (j.spec.teacher, j.spec.task if j.spec.teacher == "none" else alpha(j), j.spec.seed)
        for j in select(jobs, only)
    ]


def test_a_repeated_key_is_any_of_its_values(jobs):
    assert picked(jobs, "task=Empty-5x5", "task=DoorKey-5x5", "teacher=none") == [
        ("none", "Empty-5x5", 1), ("none", "Empty-5x5", 2),
        ("none", "DoorKey-5x5", 1), ("none", "DoorKey-5x5", 2),
    ]  # fmt: skip


def test_different_keys_must_all_match(jobs):
    assert picked(jobs, "teacher=none", "seed=2") == [
        ("none", "Empty-5x5", 2),
        ("none", "DoorKey-5x5", 2),
    ]
    assert picked(jobs, "teacher=ppo", "alpha=0.25", "seed=1") == [("ppo", 0.25, 1)]


def test_numbers_match_by_value(jobs):
    assert picked(jobs, "alpha=0.250", "teacher=ppo", "seed=1.0") == [("ppo", 0.25, 1)]
    assert picked(jobs, "teacher_params.alpha=0.250", "seed=1.0") == [("ppo", 0.25, 1)]


def test_a_parameter_axis_multiplies_only_the_teachers_that_take_it(jobs):
    # `alpha` is the PPO teacher's: one uniform job per seed, two PPO jobs per seed
    assert picked(jobs, "teacher=uniform") == [("uniform", None, 1), ("uniform", None, 2)]
    assert sorted(picked(jobs, "teacher=ppo")) == [
        ("ppo", 0.25, 1),
        ("ppo", 0.25, 2),
        ("ppo", 0.5, 1),
        ("ppo", 0.5, 2),
    ]


def test_experiment_matches_every_experiment_that_declares_the_job(jobs):
    # the Empty-5x5 seed-1 single-task job is declared by both `single` and `again`
    assert picked(jobs, "experiment=again") == [("none", "Empty-5x5", 1)]
    assert len(select(jobs, ["experiment=single"])) == 4
    assert len(select(jobs, ["experiment=single", "experiment=curricula"])) == 10


def test_job_ids_match_by_a_prefix_of_four_characters_or_more(jobs):
    job = jobs[5]
    assert select(jobs, [f"job={job.job_id[:4]}"])[:1] == [job]
    assert job in select(jobs, [f"job={job.job_id[:6]}"])
    assert select(jobs, [f"job={job.job_id}"]) == [job]
    with pytest.raises(UsageError, match="no job matches"):
        select(jobs, [f"job={job.job_id[:3]}"])  # too short to be a prefix


def test_nothing_matching_is_an_error_that_names_the_filters(jobs):
    with pytest.raises(UsageError, match="no job matches --only teacher=lp"):
        select(jobs, ["teacher=lp"])


def test_resources_are_parsed_and_the_first_declaration_of_a_shared_job_wins(jobs):
    single = [j for j in jobs if j.spec.teacher == "none"]
    shared = next(j for j in single if j.spec.task == "Empty-5x5" and j.spec.seed == 1)
    assert shared.experiments == ("single", "again")
    assert (shared.resources.cpus, shared.resources.gpus, shared.resources.memory_gb) == (
        2,
        0,
        1.5,
    )
    curriculum = next(j for j in jobs if j.spec.teacher == "ppo")
    assert (curriculum.resources.cpus, curriculum.resources.gpus) == (1, 0)  # the defaults


def test_ray_is_asked_for_the_jobs_resources(jobs):
    from tscl.executors.ray_executor import MAX_RETRIES, task_options

    shared = next(j for j in jobs if j.experiments == ("single", "again"))
    options = task_options(shared)
    assert options == {
        "num_cpus": 2, "num_gpus": 0, "memory": int(1.5 * 2**30),
        "max_retries": MAX_RETRIES, "retry_exceptions": False, "name": f"tscl-job-{shared.job_id}",
    }  # fmt: skip
    curriculum = next(j for j in jobs if j.spec.teacher == "ppo")
    assert task_options(curriculum)["memory"] is None  # no memory reservation by default


@pytest.mark.parametrize(
    "resources", ["{cpus = 0}", "{gpus = -1}", "{memory_gb = -2}", "{disks = 1}"]
)
def test_bad_resources_are_refused_with_their_location(resources):
    from tscl.foundation.errors import DSLError

    text = f'[experiment.a]\nteacher = "uniform"\nresources = {resources}\n'
    with pytest.raises(DSLError, match=r"experiment\.a\.resources"):
        expand(Document.parse(text, "grid.toml"), None)


def test_a_football_job_evaluates_on_no_more_processes_than_fit_in_its_declared_memory(
    monkeypatch,
):
    """An 8-core, 16 GB laptop: 6.0 GB for the job and 3.4 GB per further evaluation process
    (docs/football.md) leave room for 3 processes, not 8; an explicit count wins; MiniGrid's
    are not limited by memory."""
    from tscl.executors import local

    monkeypatch.setattr(local, "usable_cpus", lambda: 8)
    text = """
    [experiment.kick]
    suite = "football"
    teacher = "uniform"
    resources = {memory_gb = 16}
    [experiment.counted]
    suite = "football"
    teacher = "uniform"
    seed = 2
    resources = {eval_processes = 2}
    [experiment.grid]
    teacher = "uniform"
    resources = {memory_gb = 16}
    """
    jobs = {j.experiment: j for j in expand(Document.parse(text), None)}
    assert local.eval_processes(jobs["kick"], workers=1) == 3  # 6.0 + 2 x 3.4 = 12.8 <= 16
    assert jobs["kick"].evaluation_processes(2) == 2  # never more than offered
    assert local.eval_processes(jobs["counted"], workers=1) == 2
    assert local.eval_processes(jobs["grid"], workers=1) == 8  # every core, as before
    assert local.eval_processes(jobs["grid"], workers=4) == 2
