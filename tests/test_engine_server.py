"""The football engine's process: a crash while it starts is retried, and the retry is the same batch."""

from __future__ import annotations

import signal
import sys

import numpy as np
import pytest

from tscl.envs.football import engine_server
from tscl.envs.football.engine_server import START_ATTEMPTS, EngineClient, EngineProcessError

CRASH = [sys.executable, "-c", f"import os; os.kill(os.getpid(), {int(signal.SIGSEGV)})"]


def test_an_engine_that_always_crashes_while_starting_fails_after_its_attempts(monkeypatch, capfd):
    started = []

    def crashing(fd: int) -> list[str]:
        started.append(fd)
        return CRASH

    monkeypatch.setattr(engine_server, "server_command", crashing)
    with pytest.raises(EngineProcessError, match=f"failed to start {START_ATTEMPTS} times"):
        EngineClient(["academy_empty_goal_close"], [1], 1)
    assert len(started) == START_ATTEMPTS
    err = capfd.readouterr().err
    assert f"starting it again (2 of {START_ATTEMPTS})" in err
    assert f"exit code {-int(signal.SIGSEGV)}" in err


@pytest.mark.slow
def test_an_engine_that_crashed_once_while_starting_gives_the_same_frames(tmp_path, monkeypatch):
    pytest.importorskip("envpool", reason="the envpool backend needs: pip install 'tscl[football]'")
    scenarios, seeds = ["academy_empty_goal_close", "academy_run_to_score"], [3, 4]
    reference = EngineClient(scenarios, seeds, 1)
    expected = reference.call("first_frames")
    reference.close()

    real, crashed = engine_server.server_command, tmp_path / "crashed"

    def crashing_once(fd: int) -> list[str]:
        if crashed.exists():
            return real(fd)
        crashed.touch()
        return CRASH

    monkeypatch.setattr(engine_server, "server_command", crashing_once)
    client = EngineClient(scenarios, seeds, 1)
    try:
        np.testing.assert_array_equal(client.call("first_frames"), expected)
    finally:
        client.close()
    assert crashed.exists()
