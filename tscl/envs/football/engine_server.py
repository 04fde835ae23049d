"""EnvPool's football engine in a process of its own, one process per batch of environments.

EnvPool's football environments keep their memory after `close()` (about 44 MB each, measured
here by creating and closing pools in a loop), so the batches a job creates at every CMDP step
would pile up until the machine runs out of memory. `EngineClient` starts this module as a
child process over a socket pair; the child holds the pools (`EnvPoolEngine`, one pool per
scenario of the batch) and answers calls; closing the client ends the child, and its memory is
returned. The child also ends when the parent dies (its socket reaches end of file).

Frame stacking and the previous action stay in the parent (tscl/envs/football/suite.py): only
single 72x96x4 frames cross the socket.
"""

from __future__ import annotations

import contextlib
import os
import socket
import subprocess
import sys
import traceback
from collections.abc import Sequence
from multiprocessing.connection import Connection
from typing import Any

import numpy as np

from tscl.envs.football.spaces import SMM_SHAPE


class EngineServerError(RuntimeError):
    pass


class EngineProcessError(EngineServerError):
    """The engine's process died (a crash of the engine, not a Python error in it)."""


# How many times a batch's engine is started before its crash is the caller's error. EnvPool
# builds a pool's environments on parallel threads, and each one opens its font through
# SDL_ttf's one FreeType library per process, which is not thread-safe: now and then a start
# dies with "Could not load font ... signal 11" (seen once in CI, 2026-12-17). A start consumes
# nothing but the seeds it is given, so starting again gives the same batch, bit for bit.
START_ATTEMPTS = 3


def server_command(fd: int) -> list[str]:
    """The command line of the engine's process, serving over socket `fd`."""
    return [sys.executable, "-m", "tscl.envs.football.engine_server", str(fd)]


class EngineClient:
    """The parent's end: `call(method, *args)` runs `EnvPoolEngine.method(*args)` in the child."""

    def __init__(self, scenarios: Sequence[str], seeds: Sequence[int], threads: int):
        for attempt in range(1, START_ATTEMPTS + 1):
            self._spawn()
            try:
                self.call("start", list(scenarios), list(seeds), threads)
                return
            except EngineProcessError as error:
                self.close()
                if attempt == START_ATTEMPTS:
                    raise EngineProcessError(
                        f"{error} (the engine failed to start {START_ATTEMPTS} times)"
                    ) from None
                print(
                    f"tscl: the football engine crashed while starting ({error}); "
                    f"starting it again ({attempt + 1} of {START_ATTEMPTS})",
                    file=sys.stderr,
                )

    def _spawn(self) -> None:
        parent, child = socket.socketpair()
        self._process = subprocess.Popen(server_command(child.fileno()), pass_fds=(child.fileno(),))
        child.close()
        self._connection: Connection | None = Connection(parent.detach())

    def call(self, method: str, *args: Any) -> Any:
        if self._connection is None:
            raise EngineServerError("the engine server is closed")
        try:
            self._connection.send((method, args))
            status, value = self._connection.recv()
        except (EOFError, OSError) as error:
            try:  # the socket can close before the process is reaped: give it a moment
                code = self._process.wait(timeout=5)
            except subprocess.TimeoutExpired:
                code = None
            raise EngineProcessError(
                f"the EnvPool engine process ended (exit code {code}): {error}"
            ) from None
        if status == "error":
            raise EngineServerError(f"EnvPool engine failed in {method}:\n{value}")
        return value

    def close(self) -> None:
        if self._connection is None:
            return
        with contextlib.suppress(OSError):
            self._connection.close()
        self._connection = None
        try:
            self._process.wait(timeout=30)
        except subprocess.TimeoutExpired:
            self._process.kill()
            self._process.wait()

    def __del__(self) -> None:
        with contextlib.suppress(Exception):
            self.close()


class EnvPoolEngine:
    """The pools of one batch: one EnvPool pool per distinct scenario, stepped synchronously.

    Each environment is seeded once, at creation (`env_seed`); EnvPool draws every later
    episode's engine seed from that environment's own generator.
    """

    def __init__(self, scenarios: Sequence[str], seeds: Sequence[int], threads: int):
        import envpool

        self.num_envs = len(scenarios)
        self._pools: dict[str, Any] = {}
        self._members: dict[str, np.ndarray] = {}  # scenario -> batch indices, pool order
        self._local = np.zeros(self.num_envs, dtype=np.int32)  # batch index -> pool env id
        self._scenario_of = np.array(scenarios)
        for name in dict.fromkeys(scenarios):
            members = np.flatnonzero(self._scenario_of == name)
            self._members[name] = members
            self._local[members] = np.arange(len(members))
            self._pools[name] = envpool.make_gymnasium(
                f"gfootball/{name}-v1",
                num_envs=len(members),
                num_threads=min(threads, len(members)),
                env_seed=[int(seeds[i]) for i in members],
            )

    def first_frames(self) -> np.ndarray:
        frames = np.empty((self.num_envs, *SMM_SHAPE), dtype=np.uint8)
        for name, pool in self._pools.items():
            obs, info = pool.reset()
            frames[self._members[name][info["env_id"]]] = obs
        return frames

    def step(self, ids: np.ndarray, actions: np.ndarray):
        """(smm, rewards, terminated, truncated) of envs `ids` in their order, and the first
        frames of the next episodes of those that ended (in order of `ids[ended]`)."""
        n = len(ids)
        smm = np.empty((n, *SMM_SHAPE), dtype=np.uint8)
        rewards = np.zeros(n, dtype=np.float32)
        terminated, truncated = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
        first = np.empty((n, *SMM_SHAPE), dtype=np.uint8)
        for name, slots, local in self._by_pool(ids):
            pool = self._pools[name]
            obs, reward, term, trunc, info = pool.step(actions[slots], local)
            order = _positions(info["env_id"], local)
            smm[slots], rewards[slots] = obs[order], reward[order]
            terminated[slots], truncated[slots] = term[order], trunc[order]
            ended = (term | trunc)[order]
            if ended.any():
                # EnvPool resets an ended environment on its next step (the action is ignored,
                # the reward is 0): take that step now, so the batch's next observation is the
                # first one of the next episode, as the VecEnv protocol promises.
                obs, _, _, _, info = pool.step(
                    np.zeros(int(ended.sum()), dtype=np.int64), local[ended]
                )
                first[slots[ended]] = obs[_positions(info["env_id"], local[ended])]
        done = terminated | truncated
        return smm, rewards, terminated, truncated, first[done]

    def restart(self, ids: np.ndarray) -> np.ndarray:
        """End the running episodes of envs `ids` early; the first frames of their next ones."""
        first = np.empty((len(ids), *SMM_SHAPE), dtype=np.uint8)
        for name, slots, local in self._by_pool(ids):
            obs, info = self._pools[name].reset(local)
            first[slots] = obs[_positions(info["env_id"], local)]
        return first

    def _by_pool(self, ids: np.ndarray):
        """(scenario, positions in `ids`, pool env ids) for each pool that `ids` touches."""
        scenario_of = self._scenario_of[ids]
        for name in dict.fromkeys(scenario_of.tolist()):
            slots = np.flatnonzero(scenario_of == name)
            yield name, slots, self._local[ids[slots]]


def _positions(returned: np.ndarray, requested: np.ndarray) -> np.ndarray:
    """Indices into `returned` that put its rows in the order of `requested`."""
    where = {int(e): k for k, e in enumerate(returned)}
    return np.array([where[int(e)] for e in requested], dtype=np.int64)


def serve(fd: int) -> None:
    connection = Connection(fd)
    engine: EnvPoolEngine | None = None
    while True:
        try:
            method, args = connection.recv()
        except (EOFError, OSError):
            return  # the parent closed the batch, or died
        try:
            if method == "start":
                engine = EnvPoolEngine(*args)
                value = None
            else:
                value = getattr(engine, method)(*args)
            connection.send(("ok", value))
        except Exception:
            connection.send(("error", traceback.format_exc()))


if __name__ == "__main__":
    os.environ.setdefault("PYTHONWARNINGS", "ignore")
    serve(int(sys.argv[1]))
