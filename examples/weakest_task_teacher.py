"""A teacher of your own for tscl: train on the task with the lowest latest return, exploring a
random task with probability `explore`. Run it with examples/weakest_task.toml:

    PYTHONPATH=examples tscl run examples/weakest_task.toml --scale smoke
"""

import numpy as np

from tscl.teachers import Choice, History


class WeakestTask:
    version = "1"  # change it when the choices change: it is part of the job id

    def __init__(self, tasks: tuple[str, ...], explore: float = 0.1):
        self.num_tasks, self.explore = len(tasks), explore

    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        returns = history.evaluated()  # (evaluated steps, tasks), oldest first
        latest = returns[-1] if len(returns) else np.zeros(self.num_tasks)
        probabilities = np.full(self.num_tasks, self.explore / self.num_tasks)
        probabilities[int(np.argmin(latest))] += 1 - self.explore
        task = int(rng.choice(self.num_tasks, p=probabilities))
        return Choice(task, probabilities, latest.astype(float))

    def update(self, history: History, reward: float) -> None:
        pass  # nothing to learn; a learning teacher updates its state here

    def state_dict(self) -> dict:
        return {}  # everything a resumed job needs to choose as an uninterrupted one would

    def load_state_dict(self, state: dict) -> None:
        pass
