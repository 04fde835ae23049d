"""A curriculum over a subset of the tasks (`tasks = [...]`, `eval_tasks = [...]`): every teacher
and observation sizes itself to the subset, rows hold only its tasks, and the thesis's jobs (no
`tasks`) keep their ids."""

from __future__ import annotations

import pytest

from tscl.experiments.parser import Document, expand
from tscl.foundation.errors import DSLError
from tscl.job.runner import DONE, run_job
from tscl.job.store import connect

SUBSET = ["Empty-5x5", "DoorKey-5x5", "FourRooms"]
GRID = f"""
[scale.tiny]
teacher_steps = 3
student_steps = 64
eval_episodes = 1
final_eval_seeds = 1
[scale.tiny.student]
number_of_actors = 2
unroll_length = 32
hidden_sizes = [16]
[scale.tiny.teacher_ppo]
unroll_length = 2
hidden_sizes = [8]

[experiment.mine]
tasks = {SUBSET!r}
eval_tasks = {[*SUBSET, "Empty-8x8"]!r}
teacher = ["uniform", "lp", "thompson", "window"]

[experiment.mine-ppo]
tasks = {SUBSET!r}
eval_tasks = {[*SUBSET, "Empty-8x8"]!r}
teacher = "ppo"
observation = ["ptr", "rh", "fs-ema", "pca"]
pca_components = 2
pca_rounds = 1

[experiment.sequence]
tasks = {SUBSET!r}
teacher = "sequence"
sequence = ["FourRooms", "Empty-5x5"]
switch_every = 1
""".replace("'", '"')


def test_every_teacher_and_observation_runs_on_a_subset_and_records_only_its_tasks(tmp_path):
    jobs = expand(Document.parse(GRID), "tiny")
    assert len(jobs) == 9
    for job in jobs:
        assert run_job(job.spec, tmp_path, job.experiments) == DONE, job.spec
    db = connect(tmp_path)
    sizes = dict(db.execute(
        "SELECT j.teacher || '/' || j.observation, max(len(s.action_probabilities)) "
        "FROM steps s JOIN jobs j USING (job_id) GROUP BY ALL").fetchall())  # fmt: skip
    assert set(sizes.values()) == {3}, sizes  # one probability per task of the subset
    observed = dict(db.execute(
        "SELECT j.observation, max(len(s.teacher_observation)) FROM steps s JOIN jobs j "
        "USING (job_id) WHERE j.teacher = 'ppo' GROUP BY ALL").fetchall())  # fmt: skip
    # ptr: the chosen task one-hot and its return (3 + 1); rh: returns and last task (2 x 3);
    # fs-ema: one per task (docs/teachers.md)
    assert observed["ptr"] == 4 and observed["rh"] == 6 and observed["fs-ema"] == 3
    chosen = {t for (t,) in db.execute("SELECT DISTINCT task FROM steps").fetchall()}
    assert chosen <= set(SUBSET)
    for table in ("evals", "final"):
        evaluated = dict(db.execute(
            f"SELECT j.experiment, list(DISTINCT e.task ORDER BY e.task) FROM {table} e "
            "JOIN jobs j USING (job_id) GROUP BY ALL").fetchall())  # fmt: skip
        # eval_tasks where given, the teacher's tasks otherwise
        assert evaluated["mine"] == evaluated["mine-ppo"] == sorted([*SUBSET, "Empty-8x8"])
        assert evaluated["sequence"] == sorted(SUBSET), table
    sequence = db.execute(
        "SELECT s.task FROM steps s JOIN jobs j USING (job_id) WHERE j.teacher = 'sequence' "
        "ORDER BY s.step").fetchall()  # fmt: skip
    assert [t for (t,) in sequence] == ["FourRooms", "Empty-5x5", "Empty-5x5"]


def test_a_subset_changes_the_id_and_the_default_keeps_it():
    (thesis,) = [j for j in expand(Document.parse('[experiment.a]\nteacher = "lp"'), "thesis")]
    (same,) = expand(Document.parse('[experiment.a]\nteacher = "lp"\ntasks = []'), "thesis")
    (subset,) = expand(
        Document.parse('[experiment.a]\nteacher = "lp"\ntasks = ["FourRooms"]'), "thesis"
    )
    assert thesis.job_id == same.job_id != subset.job_id
    assert "tasks" not in thesis.spec.identity_json()


@pytest.mark.parametrize(
    "lines, key, message",
    [
        ('tasks = ["Empty-5x5", "Nowhere"]', "tasks", "unknown task 'Nowhere'"),
        ('tasks = ["Empty-5x5", "FourRooms"]\neval_tasks = ["Empty-5x5"]', "eval_tasks",
         "not in eval_tasks: FourRooms"),
        ('tasks = ["Empty-5x5"]\nteacher = "none"\ntask = "FourRooms"', "task",
         "not one of the teacher's tasks"),
        ('tasks = ["Empty-5x5", "Empty-5x5"]', "tasks", "listed twice"),
    ],
)  # fmt: skip
def test_a_wrong_subset_is_a_located_error(lines, key, message):
    with pytest.raises(DSLError) as error:
        expand(Document.parse(f"[experiment.a]\n{lines}\n"), "thesis")
    assert message in str(error.value) and key in str(error.value)
