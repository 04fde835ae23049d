"""The three laws of job identity (property tests).

1. Reordering or reformatting the TOML changes no id.
2. Adding a value to an axis leaves every existing id unchanged.
3. Changing anything that changes results (a budget, a hyperparameter, the algorithm version)
   changes every id.
"""

import dataclasses
import json
from pathlib import Path

from hypothesis import given, settings
from hypothesis import strategies as st

from tscl import ALGORITHM_VERSION
from tscl.experiments.parser import Document, expand, load_jobs
from tscl.experiments.spec import JobSpec

TASKS = ["Empty-5x5", "Empty-6x6", "DoorKey-5x5", "FourRooms", "KeyCorridor-S3R1"]

experiments = st.fixed_dictionaries(
    {
        "task": st.lists(st.sampled_from(TASKS), min_size=1, max_size=3, unique=True),
        "seed": st.lists(st.integers(0, 10**6), min_size=1, max_size=3, unique=True),
        "eval_every": st.sampled_from([1, 2, 5]),
        "student": st.fixed_dictionaries(
            {
                "learning_rate": st.lists(
                    st.sampled_from([1e-3, 3e-4, 1e-4]), min_size=1, max_size=2, unique=True
                )
            }
        ),
    },
    optional={
        "eval_episodes": st.integers(1, 100),
        "teacher": st.sampled_from(["none", "uniform"]),
    },
)


def value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(value(x) for x in v) + "]"
    return repr(v)


def to_toml(experiment: dict, order: list[str], style: int) -> str:
    """Serialise one experiment with keys in `order`, in one of three equivalent layouts."""
    lines = ["# generated", "[experiment.x]"]
    sub = experiment["student"]
    for key in order:
        if key == "student":
            if style == 0:
                lines.append(
                    "student = { " + ", ".join(f"{k} = {value(v)}" for k, v in sub.items()) + " }"
                )
            elif style == 1:
                lines += [f"student.{k}    =   {value(v)}   # dotted" for k, v in sub.items()]
        else:
            lines.append(f"{key} = {value(experiment[key])}")
    if style == 2:  # a separate sub-table after the experiment's own keys
        lines += ["", "[experiment.x.student]", *(f"{k} = {value(v)}" for k, v in sub.items())]
    return "\n".join(lines) + "\n"


def ids(text: str) -> list[str]:
    return [job.job_id for job in expand(Document.parse(text), "thesis")]


@settings(max_examples=40, deadline=None)
@given(experiments, st.randoms(use_true_random=False), st.integers(0, 2), st.integers(0, 2))
def test_reordering_and_reformatting_changes_no_id(experiment, rng, style_a, style_b):
    order = list(experiment)
    shuffled = order[:]
    rng.shuffle(shuffled)
    assert sorted(ids(to_toml(experiment, order, style_a))) == sorted(
        ids(to_toml(experiment, shuffled, style_b))
    )


@settings(max_examples=40, deadline=None)
@given(experiments, st.sampled_from(["task", "seed", "student.learning_rate"]), st.data())
def test_adding_a_value_to_an_axis_keeps_every_existing_id(experiment, axis, data):
    before = set(ids(to_toml(experiment, list(experiment), 0)))
    grown = json.loads(json.dumps(experiment))
    if axis == "task":
        grown["task"].append(
            data.draw(
                st.sampled_from([t for t in TASKS if t not in grown["task"]] or ["MultiRoom-N2-S4"])
            )
        )
    elif axis == "seed":
        grown["seed"].append(max(grown["seed"]) + 1)
    else:
        grown["student"]["learning_rate"].append(0.05)
    after = set(ids(to_toml(grown, list(grown), 0)))
    assert before < after


@settings(max_examples=40, deadline=None)
@given(
    experiments,
    st.sampled_from(
        [("teacher_steps", 7), ("student_steps", 999), ("eval_episodes", 123), ("final_eval_seeds", 3),
         ("student.gae_lambda", 0.9), ("student.epochs", 5), ("student.discount", 0.5),
         ("teacher_ppo.clipping_range", 0.3), ("student.network", "cnn")]
    ),
)  # fmt: skip
def test_changing_a_budget_or_hyperparameter_changes_every_id(experiment, change):
    text = to_toml(experiment, list(experiment), 1)
    key, new = change
    before = set(ids(text))
    after = set(ids(text + f"[scale.thesis]\n{key} = {value(new)}\n"))
    assert before.isdisjoint(after) and len(before) == len(after)


def test_the_algorithm_version_is_part_of_the_id():
    spec = JobSpec()
    bumped = dataclasses.replace(spec, algorithm_version=spec.algorithm_version + 1)
    assert spec.job_id != bumped.job_id
    assert (
        JobSpec.from_dict(spec.to_dict()) == spec
        and JobSpec.from_dict(spec.to_dict()).job_id == spec.job_id
    )


def test_minigrid_backends_share_ids_and_football_backends_do_not():
    """minigrid's arrays and minigrid backends compute the same rows (tests/test_minigrid_arrays.py),
    so they are one job; football's engines are different experiments."""
    grid = JobSpec(suite="minigrid", teacher="uniform")
    assert {
        grid.job_id,
        dataclasses.replace(grid, backend="arrays").job_id,
        dataclasses.replace(grid, backend="minigrid").job_id,
    } == {grid.job_id}
    football = JobSpec(suite="football", task="Empty Goal Close")
    assert football.job_id != dataclasses.replace(football, backend="gfootball").job_id
    # the transported spec keeps the chosen backend
    chosen = dataclasses.replace(grid, backend="minigrid")
    assert JobSpec.from_dict(chosen.to_dict()).backend == "minigrid"


def test_keys_added_after_version_2_leave_ids_unchanged_at_their_default():
    """student.micro_batch arrived after the version-2 ids were published: at its default (0)
    it is not in the id, so existing jobs keep theirs; any other value is a different job."""
    spec = JobSpec()
    assert "micro_batch" not in json.loads(spec.identity_json())["student"]
    micro = dataclasses.replace(spec, student=dataclasses.replace(spec.student, micro_batch=64))
    assert micro.job_id != spec.job_id
    assert json.loads(micro.identity_json())["student"]["micro_batch"] == 64
    # the id of the thesis-scale Empty-5x5 single-task job, seed 1, as published with version 2
    # (results/published/previous), and its id under this version
    root = Path(__file__).parent.parent
    for version, job_id in ((2, "404e5d1e031f2b76"), (ALGORITHM_VERSION, "21495ea4deb8b037")):
        jobs = load_jobs(root / "experiments.toml", "thesis", version)
        thesis = [j for j in jobs if j.spec.task == "Empty-5x5" and j.spec.seed == 1]
        assert job_id in {j.job_id for j in thesis}, version


def test_the_teachers_network_options_are_in_the_id_only_when_set():
    """teacher_ppo.shared_torso and value_normalization arrived after the version-3 ids were
    published: at their defaults (tab:teacherPPO) they are not in the id; set, they are."""
    spec = JobSpec(teacher="ppo")
    identity = json.loads(spec.identity_json())["teacher_ppo"]
    assert "shared_torso" not in identity and "value_normalization" not in identity
    for change in ({"shared_torso": False}, {"value_normalization": True}):
        other = dataclasses.replace(
            spec, teacher_ppo=dataclasses.replace(spec.teacher_ppo, **change)
        )
        assert other.job_id != spec.job_id
        assert json.loads(other.identity_json())["teacher_ppo"].items() >= change.items()


def test_a_built_in_teachers_new_version_changes_its_jobs_ids_only():
    """The window teacher's version 2 (exact slopes, docs/teachers.md) gives window jobs new
    ids; every other teacher's jobs keep theirs (the published uniform job's, pinned)."""
    document = Document.parse(
        '[experiment.a]\nteacher = ["window", "uniform", "lp"]\nseed = 1\n', Path("a.toml")
    )
    specs = {job.spec.teacher: job.spec for job in expand(document)}
    assert specs["window"].teacher_version == "2"
    assert specs["uniform"].teacher_version == specs["lp"].teacher_version == ""
    unversioned = dataclasses.replace(specs["window"], teacher_version="")
    assert unversioned.job_id != specs["window"].job_id
    thesis = {j.job_id for j in load_jobs("experiments.toml", "thesis") if j.spec.seed == 1
              and j.spec.teacher == "uniform" and j.spec.observation == "ptr"}  # fmt: skip
    assert "0d69a17bd7dc0bfa" in thesis
    # an older algorithm version's window jobs ran version 1: they keep the ids they had
    older = [j.spec for j in load_jobs("experiments.toml", "thesis", algorithm_version=2)
             if j.spec.teacher == "window"]  # fmt: skip
    assert older and {spec.teacher_version for spec in older} == {""}
