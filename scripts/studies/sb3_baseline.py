"""Stable-Baselines3 PPO on the thesis's student setup: the reference learner of
scripts/studies/learning_parity.py, scripts/studies/sb3_curve.py and scripts/benchmarks/bench.py (never a test dependency:
`pip install -e '.[reference]'`).

Same environments (minigrid's FullyObsWrapper encoding padded to 25x25x3 with (1, 0, 0), the 6
actions), same hyperparameters (a tscl StudentConfig, by default tab:studentGWPPO: 40
environments x 256 steps, one minibatch of 10,240, 2 epochs, lr 3e-4, gamma 0.999, GAE 0.95,
clip 0.2, entropy 0.01, value 0.5, grad clip 0.5), same network (a shared 1875-192-192 ReLU
torso with linear policy and value heads, raw uint8 values as floats: 398,599 weights; SB3's
orthogonal initialisation has tscl's gains, sqrt(2), 0.01 and 1).

SB3's value loss is vf_coef x mean squared error, tscl's since ALGORITHM_VERSION 3. The one
difference left on purpose: SB3 bootstraps a truncated episode (reward + gamma V(last
observation)), tscl treats truncation as the episode's end. `bootstrap_truncation=False` turns
SB3's off (truncations reach it as terminations) to measure what it is worth (docs/ppo.md).
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import torch
from minigrid.core.constants import OBJECT_TO_IDX
from minigrid.wrappers import FullyObsWrapper, ImgObsWrapper
from stable_baselines3 import PPO
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor
from stable_baselines3.common.vec_env import DummyVecEnv
from torch import nn

from tscl.envs.minigrid.encoding import GRID_SIZE, MINIGRID_TASKS, THESIS_PAD_VALUE
from tscl.envs.suite import get_suite
from tscl.foundation.seeding import torch_generator
from tscl.rl.config import StudentConfig
from tscl.rl.networks import ActorCritic
from tscl.rl.student import make_student


class PadTo25(gym.ObservationWrapper):
    def __init__(self, env: gym.Env):
        super().__init__(env)
        # High = the encoding's largest value, not 255: SB3 takes a (H, W, C) uint8 box of 0-255
        # for an image and transposes it to (C, H, W) (VecTransposeImage), which would flatten
        # the observation in another order than tscl's student does.
        high = max(OBJECT_TO_IDX.values())
        self.observation_space = gym.spaces.Box(0, high, (GRID_SIZE, GRID_SIZE, 3), np.uint8)
        self.action_space = gym.spaces.Discrete(6)  # the thesis's 6 actions, no "done"

    def observation(self, image: np.ndarray) -> np.ndarray:
        out = np.empty((GRID_SIZE, GRID_SIZE, 3), dtype=np.uint8)
        out[:] = THESIS_PAD_VALUE
        out[: image.shape[0], : image.shape[1]] = image
        return out


class TruncationAsTermination(gym.Wrapper):
    """An episode cut by its step limit reaches SB3 as terminated, so SB3 does not bootstrap it
    (tscl's treatment of truncation)."""

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return obs, reward, terminated or truncated, False, info


class SharedTorso(BaseFeaturesExtractor):
    def __init__(
        self, observation_space: gym.spaces.Box, hidden_sizes: tuple[int, ...] = (192, 192)
    ):
        super().__init__(observation_space, features_dim=hidden_sizes[-1])
        layers: list[nn.Module] = [nn.Flatten()]
        width = int(np.prod(observation_space.shape))
        for size in hidden_sizes:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        self.net = nn.Sequential(*layers)

    def forward(self, observations: torch.Tensor) -> torch.Tensor:
        return self.net(observations.float())


def make_sb3_ppo(
    task: str,
    seed: int = 0,
    config: StudentConfig | None = None,
    bootstrap_truncation: bool = True,
) -> PPO:
    """SB3 PPO with tscl's student `config` (default tab:studentGWPPO) on `task`."""
    config = config or StudentConfig()
    if config.network != "mlp" or config.linear_learning_rate_schedule:
        raise ValueError("the reference covers the MLP student with a constant learning rate")

    def make(i: int):
        def thunk() -> gym.Env:
            env: gym.Env = PadTo25(ImgObsWrapper(FullyObsWrapper(gym.make(MINIGRID_TASKS[task]))))
            if not bootstrap_truncation:
                env = TruncationAsTermination(env)
            env.reset(seed=seed + i)
            return env

        return thunk

    env = DummyVecEnv([make(i) for i in range(config.number_of_actors)])
    model = PPO(
        "MlpPolicy", env, learning_rate=config.learning_rate, n_steps=config.unroll_length,
        batch_size=config.minibatch_size, n_epochs=config.epochs, gamma=config.discount,
        gae_lambda=config.gae_lambda, clip_range=config.clipping_range,
        ent_coef=config.entropy_loss_coefficient, vf_coef=config.value_loss_coefficient,
        max_grad_norm=config.gradient_norm_clip, normalize_advantage=config.normalize_advantage,
        seed=seed, device="cpu", verbose=0,
        policy_kwargs={
            "features_extractor_class": SharedTorso,
            "features_extractor_kwargs": {"hidden_sizes": tuple(config.hidden_sizes)},
            "net_arch": {"pi": [], "vf": []}, "normalize_images": False,
            "share_features_extractor": True,
        },
    )  # fmt: skip
    if model.observation_space.shape != (GRID_SIZE, GRID_SIZE, 3):
        raise RuntimeError(f"SB3 changed the observation to {model.observation_space.shape}")
    return model


def to_tscl(sb3_policy, config: StudentConfig | None = None) -> ActorCritic:
    """tscl's MLP student with the SB3 policy's weights (torso, policy head, value head), so
    that SB3's policy is evaluated by tscl's own evaluation."""
    model = make_student(
        get_suite("minigrid"), config or StudentConfig(), torch_generator(0, "init")
    ).model
    ours = [m for m in model.torso if isinstance(m, nn.Linear)]
    theirs = [m for m in sb3_policy.features_extractor.net if isinstance(m, nn.Linear)]
    pairs = [*zip(ours, theirs, strict=True), (model.policy_head, sb3_policy.action_net),
             (model.value_head, sb3_policy.value_net)]  # fmt: skip
    with torch.no_grad():
        for mine, reference in pairs:
            mine.weight.copy_(reference.weight)
            mine.bias.copy_(reference.bias)
        # the copy is only right if both read the observation alike: check on a real one
        obs = torch.from_numpy(get_suite("minigrid").make_vec(["DoorKey-5x5"], [0]).reset())
        logits, value = model(obs)
        distribution = sb3_policy.get_distribution(obs)
        torch.testing.assert_close(logits.log_softmax(-1), distribution.distribution.logits)
        torch.testing.assert_close(value, sb3_policy.predict_values(obs)[:, 0])
    return model


def parameter_count(model: PPO) -> int:
    return sum(p.numel() for p in model.policy.parameters())
