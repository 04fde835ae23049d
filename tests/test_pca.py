"""The PCA observation: the fit (on synthetic points) and the weight dataset (real training)."""

import dataclasses

import numpy as np

from tscl.experiments.spec import JobSpec
from tscl.job import loop as curriculum
from tscl.rl.config import StudentConfig
from tscl.teachers.pca import fit_pca, flat_weights, load_or_fit, weight_dataset


def test_fit_recovers_the_directions_of_largest_variance():
    rng = np.random.default_rng(0)
    # synthetic points: large spread along e0, smaller along e1, almost none elsewhere
    points = rng.normal(size=(200, 5)) * np.array([10.0, 3.0, 0.01, 0.01, 0.01]) + 7.0
    basis = fit_pca(points, 2)
    np.testing.assert_allclose(np.abs(basis.components[0]), [1, 0, 0, 0, 0], atol=0.05)
    np.testing.assert_allclose(np.abs(basis.components[1]), [0, 1, 0, 0, 0], atol=0.05)
    np.testing.assert_allclose(basis.project(basis.mean), [0, 0])
    padded = fit_pca(points[:2], 4)  # fewer snapshots than components
    assert padded.components.shape == (4, 5)


SMALL = StudentConfig(number_of_actors=2, unroll_length=16, hidden_sizes=(8,))
SPEC = JobSpec(teacher="ppo", observation="pca", teacher_params={"pca_components": 4, "pca_rounds": 2}, student=SMALL, teacher_steps=2, student_steps=32, eval_episodes=1, final_eval_seeds=0, scale="test")  # fmt: skip


def test_the_dataset_holds_weights_at_every_task_and_stage_and_is_deterministic(tmp_path):
    data = weight_dataset(SPEC)
    state = curriculum.initial_state(dataclasses.replace(SPEC, teacher="none", teacher_params=()))
    assert data.shape == (2 * 18, flat_weights(state.student.model).size)
    assert len(np.unique(data.round(12), axis=0)) == 36  # every snapshot differs
    np.testing.assert_array_equal(data, weight_dataset(SPEC))
    basis = load_or_fit(SPEC, tmp_path)
    assert (tmp_path / "pca.npz").exists()
    again = load_or_fit(SPEC, tmp_path)  # read back, not refitted
    np.testing.assert_array_equal(basis.components, again.components)
    np.savez(tmp_path / "pca.npz", mean=basis.mean + 1, components=basis.components[::-1])
    planted = load_or_fit(SPEC, tmp_path)  # what the folder holds wins over a refit
    np.testing.assert_array_equal(planted.mean, basis.mean + 1)
    np.testing.assert_array_equal(planted.components, basis.components[::-1])


def test_the_pca_teacher_observes_the_projection_of_the_student(tmp_path):
    state = curriculum.initial_state(SPEC, tmp_path)
    assert (tmp_path / "pca.npz").exists()  # kept in the job's folder, for a resumed job
    record = curriculum.step(state, SPEC)
    assert record.teacher_observation.shape == (4,)
    basis = state.teacher.pca_basis
    np.testing.assert_allclose(
        state.teacher.observation(state.history()), basis.project(flat_weights(state.student.model))
    )


def test_a_resumed_job_reads_the_basis_back_from_its_folder(tmp_path):
    """Fitting the basis trains students on every task (weight_dataset): a job resumed from its
    checkpoint reads the basis its folder holds instead of fitting it again."""
    state = curriculum.initial_state(SPEC, tmp_path)
    basis = state.teacher.pca_basis
    np.savez(tmp_path / "pca.npz", mean=basis.mean + 1, components=basis.components)
    resumed = curriculum.load_state(SPEC, curriculum.state_dict(state), tmp_path)
    np.testing.assert_array_equal(resumed.teacher.pca_basis.mean, basis.mean + 1)
