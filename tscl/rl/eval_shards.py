"""Sharded evaluation: one job's evaluation episodes spread over several processes.

Every evaluation episode is independent of every other (tscl/rl/evaluate.py), so the episodes
can be dealt out to processes in any way and the returns are the same as in one process, bit
for bit. Episodes are dealt round-robin (episode i to shard i mod k), which gives every shard a
share of each task, so the shards finish at about the same time. This process plays shard 0;
k - 1 worker processes, started once per job and kept for all its CMDP steps, play the others.
Each shard also builds its own levels, so level generation is shared out with the episodes.
"""

from __future__ import annotations

import io
import multiprocessing as mp
import os
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor

import numpy as np
import torch

from tscl.envs.suite import Suite, get_suite
from tscl.lifetime import exit_with_parent
from tscl.rl.evaluate import Episode, episode_returns
from tscl.rl.networks import ActorCritic


def _start_worker(parent_pid: int) -> None:
    exit_with_parent(parent_pid)  # a job killed outright leaves no shard behind
    torch.set_num_threads(1)  # one core per shard, as the job's own process


def _suite_key(suite: Suite) -> tuple:
    """How a worker rebuilds `suite` with get_suite: the key it was built under (a suite made
    directly, as tests do, by its name, backend and episode limit)."""
    return getattr(suite, "registry_key", (suite.name, suite.backend, suite.episode_limit))


def _play_shard(
    model_bytes: bytes,
    suite_key: tuple,
    plan: Sequence[Episode],
    greedy: bool,
    batch_cap: int | None,
) -> np.ndarray:
    model = torch.load(io.BytesIO(model_bytes), weights_only=False)
    return episode_returns(model, get_suite(*suite_key), plan, greedy, batch_cap)


class EvalPool:
    """`processes` cores for a job's evaluations (1: no worker processes at all).

    The workers are spawned (not forked: torch and numba state is not fork-safe), so a script
    that makes a pool needs Python's usual `if __name__ == "__main__":` guard.
    """

    def __init__(self, processes: int = 1):
        if processes < 1:
            raise ValueError("an evaluation needs at least one process")
        self.processes = processes
        self._executor: ProcessPoolExecutor | None = None
        if processes > 1:
            self._executor = ProcessPoolExecutor(
                processes - 1,
                mp_context=mp.get_context("spawn"),
                initializer=_start_worker,
                initargs=(os.getpid(),),
            )

    def episode_returns(
        self,
        model: ActorCritic,
        suite: Suite,
        plan: Sequence[Episode],
        greedy: bool = False,
        batch_cap: int | None = None,
    ) -> np.ndarray:
        """tscl.rl.evaluate.episode_returns, spread over the pool's processes."""
        if self._executor is None or len(plan) < 2:
            return episode_returns(model, suite, plan, greedy, batch_cap)
        buffer = io.BytesIO()
        torch.save(model, buffer)
        shards = [np.arange(j, len(plan), self.processes) for j in range(self.processes)]
        futures = [
            self._executor.submit(
                _play_shard,
                buffer.getvalue(),
                _suite_key(suite),
                [plan[i] for i in shard],
                greedy,
                batch_cap,
            )
            for shard in shards[1:]
            if shard.size
        ]
        returns = np.empty(len(plan), dtype=np.float64)
        returns[shards[0]] = episode_returns(
            model, suite, [plan[i] for i in shards[0]], greedy, batch_cap
        )
        for shard, future in zip((s for s in shards[1:] if s.size), futures, strict=True):
            returns[shard] = future.result()
        return returns

    def close(self) -> None:
        if self._executor is not None:
            self._executor.shutdown(cancel_futures=True)
            self._executor = None

    def __enter__(self) -> EvalPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
