"""The football suite's observation and action spaces, shared by the suite and the EnvPool engine
server (tscl/envs/football/engine_server.py), which runs in a process of its own.

One observation is a flat uint8 vector: the 72x96x16 stack of the last 4 Super Mini Map frames
(row-major, channels last) followed by the 19-entry one-hot of the previous action.
"""

from __future__ import annotations

import numpy as np

SMM_SHAPE = (72, 96, 4)
STACK = 4
FRAME_SHAPE = (72, 96, SMM_SHAPE[2] * STACK)
FRAME_SIZE = int(np.prod(FRAME_SHAPE))
NUM_ACTIONS = 19  # gfootball's default action set; the keeper-rush action is not in it
OBS_SIZE = FRAME_SIZE + NUM_ACTIONS


def split_observation(obs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(N, OBS_SIZE) -> frame stack (N, 72, 96, 16) and previous-action one-hot (N, 19)."""
    return obs[:, :FRAME_SIZE].reshape(-1, *FRAME_SHAPE), obs[:, FRAME_SIZE:]
