"""The PCA teacher observation (thesis "Teacher Observation", "pca input"): the first n principal
components of the student's weights.

The thesis fits PCA "to a dataset containing student weights at different training stages ...
obtained by saving the weights of the student network for different tasks at different learning
stages". tscl produces that dataset inside the job that needs it, deterministically from the
job's spec, before its first CMDP step: a fresh student (same network and PPO settings as the
job's student, seeded from (seed, "pca-dataset")) trains `pca_rounds` rounds; each round visits
every task of the suite once, in an order drawn per round, for one rollout
(unroll_length x number_of_actors steps), and its flattened weights are saved after each visit:
pca_rounds x num_tasks snapshots at different tasks and stages. PCA is fitted with numpy's SVD
on the centred snapshots. The fitted basis (mean and components) is stored in the job's folder
as `pca.npz` and reused on resume; since it is a pure function of the spec, a missing file is
simply produced again.
"""

from __future__ import annotations

from contextlib import closing
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from tscl.foundation.seeding import int_seeds, numpy_generator, torch_generator
from tscl.rl.student import make_student, train
from tscl.teachers.base import JobParameters


def flat_weights(model: torch.nn.Module) -> np.ndarray:
    return (
        torch.cat([p.detach().reshape(-1) for p in model.parameters()]).numpy().astype(np.float64)
    )


@dataclass(frozen=True)
class PCABasis:
    mean: np.ndarray  # (D,)
    components: np.ndarray  # (n, D), orthonormal rows

    def project(self, weights: np.ndarray) -> np.ndarray:
        return self.components @ (weights - self.mean)


def fit_pca(snapshots: np.ndarray, components: int) -> PCABasis:
    """PCA of (S, D) snapshots: the top `components` right singular vectors of the centred data."""
    mean = snapshots.mean(axis=0)
    _, _, right = np.linalg.svd(snapshots - mean, full_matrices=False)
    basis = right[:components]
    if len(basis) < components:  # fewer snapshots than components: pad with zero directions
        basis = np.vstack([basis, np.zeros((components - len(basis), snapshots.shape[1]))])
    return PCABasis(mean, basis)


def weight_dataset(spec: JobParameters) -> np.ndarray:
    """(pca_rounds * num_tasks, D) student weights at different tasks and training stages."""
    job = spec.resolved()
    suite, tasks = job.suite, job.teacher_tasks  # students trained on the teacher's tasks
    student = make_student(suite, spec.student, torch_generator(spec.seed, "pca-dataset", "init"))
    actors = spec.student.number_of_actors
    rollout = spec.student.unroll_length * actors
    snapshots = []
    for round_index in range(spec.teacher_parameter("pca_rounds")):
        order = numpy_generator(spec.seed, "pca-dataset", "order", round_index).permutation(
            len(tasks)
        )
        for task_index in order.tolist():
            task = tasks[task_index]
            seeds = int_seeds(spec.seed, "pca-dataset", round_index, task_index, count=actors)
            with closing(suite.make_vec([task] * actors, seeds)) as env:
                train(
                    student,
                    env,
                    rollout,
                    torch_generator(spec.seed, "pca-dataset", round_index, task_index),
                )
            snapshots.append(flat_weights(student.model))
    return np.stack(snapshots)


def load_or_fit(spec: JobParameters, folder: Path | None) -> PCABasis:
    path = folder / "pca.npz" if folder is not None else None
    if path is not None and path.exists():
        saved = np.load(path)
        return PCABasis(saved["mean"], saved["components"])
    basis = fit_pca(weight_dataset(spec), spec.teacher_parameter("pca_components"))
    if path is not None:
        import io

        from tscl.foundation.atomic import atomic_write_bytes

        buffer = io.BytesIO()
        np.savez(buffer, mean=basis.mean, components=basis.components)
        atomic_write_bytes(path, buffer.getvalue())
    return basis
