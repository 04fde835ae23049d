"""Sharded evaluation: one job's evaluation episodes spread over several processes.

Every evaluation episode is independent of every other (tscl/rl/evaluate.py), so the episodes
can be dealt out to processes in any way and the returns are the same as in one process, bit
for bit. Episodes are dealt round-robin (episode i to shard i mod k), which gives every shard a
share of each task, so the shards finish at about the same time. This process plays shard 0;
k - 1 worker processes, started once per job and kept for all its CMDP steps, play the others.
Each shard also builds its own levels, so level generation is shared out with the episodes.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing as mp
import os
import traceback
from collections.abc import Sequence
from multiprocessing.connection import Connection

import numpy as np
import torch

from tscl.envs.suite import Suite, get_suite, registry_key
from tscl.foundation.lifetime import exit_with_parent
from tscl.rl.evaluate import Episode, episode_returns
from tscl.rl.networks import ActorCritic


def _serve(requests: Connection, parent_pid: int) -> None:
    """A shard process: play the shards it is sent until told to stop (None) or its job's
    end of the pipe closes. A failure is sent back as its traceback, for the job's error."""
    exit_with_parent(parent_pid)  # a job killed outright leaves no shard behind
    torch.set_num_threads(1)  # one core per shard, as the job's own process
    while True:
        try:
            request = requests.recv()
        except EOFError:
            return
        if request is None:
            return
        try:
            reply = ("returns", _play_shard(*request))
        except Exception:  # the job fails with the shard's traceback (tscl/job/runner.py)
            reply = ("error", traceback.format_exc())
        try:
            requests.send(reply)
        except OSError:  # the job closed the pool meanwhile (it is stopping)
            return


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
    that makes a pool needs Python's usual `if __name__ == "__main__":` guard. Each worker has
    a pipe of its own, written synchronously; no `multiprocessing` queue (whose named
    semaphores a job's worker, ended on a Ctrl-C before it released them, left to the
    resource tracker's "leaked semaphore" warning) and no thread.
    """

    # How the workers start. Only tests/crash_sweep.py changes it: it kills a job at each of
    # a hundred points, forked from one warm process, where spawning (a new interpreter
    # importing torch, seconds) would dominate; the workers write nothing to the store, so how
    # they start does not change what a kill leaves there.
    start_method = "spawn"

    def __init__(self, processes: int = 1):
        if processes < 1:
            raise ValueError("an evaluation needs at least one process")
        self.processes = processes
        self._workers: list[tuple[mp.Process, Connection]] = []
        context = mp.get_context(self.start_method)
        for _ in range(processes - 1):
            ours, theirs = context.Pipe()
            # a daemon: ended with the job's process however that one exits
            worker = context.Process(target=_serve, args=(theirs, os.getpid()), daemon=True)
            worker.start()
            theirs.close()
            self._workers.append((worker, ours))

    def episode_returns(
        self,
        model: ActorCritic,
        suite: Suite,
        plan: Sequence[Episode],
        greedy: bool = False,
        batch_cap: int | None = None,
    ) -> np.ndarray:
        """tscl.rl.evaluate.episode_returns, spread over the pool's processes."""
        if not self._workers or len(plan) < 2:
            return episode_returns(model, suite, plan, greedy, batch_cap)
        buffer = io.BytesIO()
        torch.save(model, buffer)
        shards = [np.arange(j, len(plan), self.processes) for j in range(self.processes)]
        sent = []
        for shard, (worker, connection) in zip(shards[1:], self._workers, strict=True):
            if shard.size:
                episodes = [plan[i] for i in shard]
                request = (buffer.getvalue(), registry_key(suite), episodes, greedy, batch_cap)
                self._send(worker, connection, request)
                sent.append((shard, worker, connection))
        returns = np.empty(len(plan), dtype=np.float64)
        returns[shards[0]] = episode_returns(
            model, suite, [plan[i] for i in shards[0]], greedy, batch_cap
        )
        for shard, worker, connection in sent:
            returns[shard] = self._receive(worker, connection)
        return returns

    @staticmethod
    def _send(worker: mp.Process, connection: Connection, request: tuple) -> None:
        try:
            connection.send(request)
        except OSError:
            raise RuntimeError(
                f"an evaluation shard process died (exit code {worker.exitcode})"
            ) from None

    @staticmethod
    def _receive(worker: mp.Process, connection: Connection) -> np.ndarray:
        try:
            kind, value = connection.recv()
        except (EOFError, OSError):
            worker.join(timeout=1)
            raise RuntimeError(
                f"an evaluation shard process died (exit code {worker.exitcode})"
            ) from None
        if kind == "error":
            raise RuntimeError(f"an evaluation shard failed:\n{value}")
        return value

    def close(self) -> None:
        """Stop the workers: an idle one reads its stop signal and exits at once; one still
        playing a shard (the job is stopping, its returns would be thrown away) is ended after
        a moment. Nothing of theirs needs cleaning up: they hold no named semaphore."""
        for _, connection in self._workers:
            with contextlib.suppress(OSError):  # already gone
                connection.send(None)
            connection.close()
        for worker, _ in self._workers:
            worker.join(timeout=2)
            if worker.is_alive():
                worker.terminate()
                worker.join()
        self._workers = []

    def __enter__(self) -> EvalPool:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
