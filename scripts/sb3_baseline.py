"""Stable-Baselines3 PPO on the thesis's student setup, for scripts/bench.py (benchmark only:
`pip install -e '.[bench]'`).

Same environments (minigrid's FullyObsWrapper encoding padded to 25x25x3 with (1, 0, 0), the 6
actions), same hyperparameters (tab:studentGWPPO: 40 environments x 256 steps, one minibatch of
10,240, 2 epochs, lr 3e-4, gamma 0.999, GAE 0.95, clip 0.2, entropy 0.01, value 0.5, grad clip
0.5), same network (a shared 1875-192-192 ReLU torso with linear policy and value heads, raw
uint8 values as floats: 398,599 weights).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from minigrid.wrappers import FullyObsWrapper, ImgObsWrapper
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from tscl.envs.minigrid_suite import GRID_SIZE, MINIGRID_TASKS, THESIS_PAD_VALUE


class PadTo25(gym.ObservationWrapper):
    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.observation_space = gym.spaces.Box(0, 255, (GRID_SIZE, GRID_SIZE, 3), np.uint8)
        self.action_space = gym.spaces.Discrete(6)  # the thesis's 6 actions, no "done"

    def observation(self, image: np.ndarray) -> np.ndarray:
        out = np.empty((GRID_SIZE, GRID_SIZE, 3), dtype=np.uint8)
        out[:] = THESIS_PAD_VALUE
        out[: image.shape[0], : image.shape[1]] = image
        return out


class SharedTorso(BaseFeaturesExtractor):
    def __init__(self, observation_space: gym.spaces.Box, hidden: int = 192):
        super().__init__(observation_space, features_dim=hidden)
        size = int(np.prod(observation_space.shape))
        self.net = nn.Sequential(
            nn.Flatten(), nn.Linear(size, hidden), nn.ReLU(), nn.Linear(hidden, hidden), nn.ReLU()
        )

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.net(observations.float())


def make_sb3_ppo(task: str, seed: int = 0) -> PPO:
    def make(i: int):
        def thunk() -> gym.Env:
            env = PadTo25(ImgObsWrapper(FullyObsWrapper(gym.make(MINIGRID_TASKS[task]))))
            env.reset(seed=seed + i)
            return env

        return thunk

    env = DummyVecEnv([make(i) for i in range(40)])
    return PPO(
        "MlpPolicy", env, learning_rate=3e-4, n_steps=256, batch_size=10240, n_epochs=2,
        gamma=0.999, gae_lambda=0.95, clip_range=0.2, ent_coef=0.01, vf_coef=0.5,
        max_grad_norm=0.5, normalize_advantage=True, seed=seed, device="cpu", verbose=0,
        policy_kwargs={
            "features_extractor_class": SharedTorso, "net_arch": {"pi": [], "vf": []},
            "normalize_images": False, "share_features_extractor": True,
        },
    )  # fmt: skip


def parameter_count(model: PPO) -> int:
    return sum(p.numel() for p in model.policy.parameters())
