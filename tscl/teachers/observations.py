"""Teacher observations (thesis "Teacher Observation"), pure functions of the evaluation history.

Every function takes `chosen` (the task index chosen at each CMDP step so far) and `returns`
(E, N): the per-task mean evaluation returns of the E evaluated steps so far, oldest first, and
returns a float vector. Before any evaluation the history is empty and every observation is
zeros of its size. The PCA observation needs the student's weights: see tscl/teachers/pca.py.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np


def reward_history(chosen: Sequence[int], returns: np.ndarray, num_tasks: int) -> np.ndarray:
    """RH: per task (mean evaluation return, CMDP step at which it was last chosen).

    Steps are counted from 1, so 0 means "never chosen" (the thesis: "If the task m never has
    been sampled t equals to 0"). Layout: [r_1, t_1, r_2, t_2, ...], size 2N.
    """
    last = latest(returns, num_tasks)
    last_chosen = np.zeros(num_tasks)
    for step, task in enumerate(chosen, start=1):
        last_chosen[task] = step
    return np.stack([last, last_chosen], axis=1).reshape(-1)


def previous_task_reward(chosen: Sequence[int], returns: np.ndarray, num_tasks: int) -> np.ndarray:
    """PTR: one-hot of the last chosen task, then its mean evaluation return; size N + 1."""
    observation = np.zeros(num_tasks + 1)
    if chosen:
        observation[chosen[-1]] = 1.0
        observation[-1] = latest(returns, num_tasks)[chosen[-1]]
    return observation


def learning_progress(chosen: Sequence[int], returns: np.ndarray, num_tasks: int) -> np.ndarray:
    """LP (eq:lp): per task r_t - r_{t-1} between the last two evaluations; zeros before two."""
    if len(returns) < 2:
        return np.zeros(num_tasks)
    return returns[-1] - returns[-2]


def absolute_learning_progress(
    chosen: Sequence[int], returns: np.ndarray, num_tasks: int
) -> np.ndarray:
    """ALP: |LP| (after Portelas et al. 2019)."""
    return np.abs(learning_progress(chosen, returns, num_tasks))


def ema(returns: np.ndarray, alpha: float, num_tasks: int) -> np.ndarray:
    """The thesis's EMA per task: ema_1 = x_1, ema_t = alpha x_t + (1 - alpha) ema_{t-1}."""
    if len(returns) == 0:
        return np.zeros(num_tasks)
    value = returns[0].astype(float)
    for row in returns[1:]:
        value = alpha * row + (1 - alpha) * value
    return value


def fast_slow_ema(
    returns: np.ndarray, fast_alpha: float, slow_alpha: float, num_tasks: int
) -> np.ndarray:
    """FS-EMA: ema with the fast (high) alpha minus ema with the slow (low) alpha, per task."""
    return ema(returns, fast_alpha, num_tasks) - ema(returns, slow_alpha, num_tasks)


def latest(returns: np.ndarray, num_tasks: int) -> np.ndarray:
    return returns[-1].astype(float) if len(returns) else np.zeros(num_tasks)


@dataclass(frozen=True)
class ObservationKind:
    """One teacher observation: its label in the thesis's tables, its size and how it is
    computed from the history (None: from the student's weights, the PCA observation)."""

    label: str
    size: Callable[[int, int], int]  # (num_tasks, pca_components) -> length
    # (chosen, returns, num_tasks, {parameter: value} of those it reads) -> the observation
    compute: Callable[[Sequence[int], np.ndarray, int, Mapping[str, float]], np.ndarray] | None
    # features per task when the vector is the tasks' features one task after the other (RH:
    # return, last step chosen); 0 when it is not (PTR, PCA). The per-task network needs one.
    per_task: int = 0
    # the PPO teacher's parameters this observation reads (a job whose observation does not
    # read one gives the same rows whatever its value: the parser refuses such an axis)
    reads: tuple[str, ...] = ()

    @property
    def from_history(self) -> bool:
        return self.compute is not None


# Every observation once, in the thesis's column order (tab:gridworldObservations); the DSL,
# the PPO teacher and the reports' columns read it.
OBSERVATIONS: dict[str, ObservationKind] = {
    "rh": ObservationKind("RH", lambda n, k: 2 * n, lambda c, r, n, p: reward_history(c, r, n), 2),
    "ptr": ObservationKind(
        "PTR", lambda n, k: n + 1, lambda c, r, n, p: previous_task_reward(c, r, n)
    ),
    "lp": ObservationKind("LP", lambda n, k: n, lambda c, r, n, p: learning_progress(c, r, n), 1),
    "alp": ObservationKind(
        "ALP", lambda n, k: n, lambda c, r, n, p: absolute_learning_progress(c, r, n), 1
    ),
    "ema": ObservationKind(
        "EMA", lambda n, k: n, lambda c, r, n, p: ema(r, p["alpha"], n), 1, reads=("alpha",)
    ),
    "fs-ema": ObservationKind(
        "FS-EMA",
        lambda n, k: n,
        lambda c, r, n, p: fast_slow_ema(r, p["fast_alpha"], p["slow_alpha"], n),
        1,
        reads=("fast_alpha", "slow_alpha"),
    ),
    "pca": ObservationKind("PCA", lambda n, k: k, None, reads=("pca_components", "pca_rounds")),
}


# Every parameter some observation reads.
OBSERVATION_PARAMETERS = tuple(
    dict.fromkeys(p for kind in OBSERVATIONS.values() for p in kind.reads)
)


def per_task_network_problem(observation: str) -> str | None:
    """Why the PPO teacher's per-task network cannot read `observation` (None: it can): it
    reads each task's own features, so it needs an observation made of them."""
    kind = OBSERVATIONS.get(observation)
    if kind is not None and kind.per_task:
        return None
    per_task = ", ".join(name for name, o in OBSERVATIONS.items() if o.per_task)
    return (
        f"the per-task network reads each task's own features: it needs one of the "
        f"observations {per_task}, not {observation!r}"
    )


def observation_size(name: str, num_tasks: int, pca_components: int) -> int:
    return OBSERVATIONS[name].size(num_tasks, pca_components)


def observe(
    name: str,
    chosen: Sequence[int],
    returns: np.ndarray,
    num_tasks: int,
    parameters: Mapping[str, float] | None = None,
) -> np.ndarray:
    """The named history observation (everything but "pca"); `parameters`: the teacher's, of
    which it takes those it reads (a KeyError names one it reads and was not given)."""
    kind = OBSERVATIONS.get(name)
    if kind is None or kind.compute is None:
        raise ValueError(f"unknown observation {name!r}")
    given = parameters or {}
    return kind.compute(chosen, returns, num_tasks, {key: given[key] for key in kind.reads})
