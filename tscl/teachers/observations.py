"""Teacher observations (thesis "Teacher Observation"), pure functions of the evaluation history.

Every function takes `chosen` (the task index chosen at each CMDP step so far) and `returns`
(E, N): the per-task mean evaluation returns of the E evaluated steps so far, oldest first, and
returns a float vector. Before any evaluation the history is empty and every observation is
zeros of its size. The PCA observation needs the student's weights: see tscl/teachers/pca.py.
"""

from __future__ import annotations

from collections.abc import Sequence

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


def observation_size(name: str, num_tasks: int, pca_components: int) -> int:
    sizes = {"rh": 2 * num_tasks, "ptr": num_tasks + 1, "lp": num_tasks, "alp": num_tasks,
             "ema": num_tasks, "fs-ema": num_tasks, "pca": pca_components}  # fmt: skip
    return sizes[name]


def observe(
    name: str,
    chosen: Sequence[int],
    returns: np.ndarray,
    num_tasks: int,
    alpha: float,
    fast_alpha: float,
    slow_alpha: float,
) -> np.ndarray:
    """The named history observation (everything but "pca")."""
    if name == "rh":
        return reward_history(chosen, returns, num_tasks)
    if name == "ptr":
        return previous_task_reward(chosen, returns, num_tasks)
    if name == "lp":
        return learning_progress(chosen, returns, num_tasks)
    if name == "alp":
        return absolute_learning_progress(chosen, returns, num_tasks)
    if name == "ema":
        return ema(returns, alpha, num_tasks)
    if name == "fs-ema":
        return fast_slow_ema(returns, fast_alpha, slow_alpha, num_tasks)
    raise ValueError(f"unknown observation {name!r}")
