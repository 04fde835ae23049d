"""Actor-critic networks: a shared torso with a policy head (logits) and a value head.

Every network maps a uint8 observation batch (N, *obs_shape) to (logits (N, A), value (N,)).
Weights are initialised from an explicit torch.Generator (orthogonal, CleanRL's `layer_init`
convention: gain sqrt(2) in the torso, 0.01 on the policy head, 1 on the value head), so
construction touches no global random state.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import torch
from torch import nn

from tscl.rl.config import GRID_CNN_LAYERS, STUDENT_NETWORKS


def _init_linear_and_conv(module: nn.Module, gain: float, generator: torch.Generator) -> None:
    for layer in module.modules():
        if isinstance(layer, nn.Linear | nn.Conv2d):
            nn.init.orthogonal_(layer.weight, gain=gain, generator=generator)
            nn.init.zeros_(layer.bias)


class ActorCritic(nn.Module):
    """Torso -> (policy head, value head). Subclasses build `torso` and set `feature_size`."""

    torso: nn.Module
    feature_size: int

    def _build_heads(self, num_actions: int, generator: torch.Generator) -> None:
        self.policy_head = nn.Linear(self.feature_size, num_actions)
        self.value_head = nn.Linear(self.feature_size, 1)
        _init_linear_and_conv(self.torso, math.sqrt(2), generator)
        _init_linear_and_conv(self.policy_head, 0.01, generator)
        _init_linear_and_conv(self.value_head, 1.0, generator)

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        return self.torso(obs.float())

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        hidden = self.features(obs)
        return self.policy_head(hidden), self.value_head(hidden).squeeze(-1)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.value_head(self.features(obs)).squeeze(-1)


def _mlp_torso(obs_shape: Sequence[int], hidden_sizes: Sequence[int]) -> tuple[nn.Sequential, int]:
    """Flatten -> Linear+ReLU per hidden size, uninitialised; and its output width."""
    layers: list[nn.Module] = [nn.Flatten()]
    width = math.prod(obs_shape)
    for size in hidden_sizes:
        layers += [nn.Linear(width, size), nn.ReLU()]
        width = size
    return nn.Sequential(*layers), width


class MLPActorCritic(ActorCritic):
    """Flatten -> Linear+ReLU per hidden size -> heads (thesis fig:studentNetwork)."""

    def __init__(
        self,
        obs_shape: Sequence[int],
        num_actions: int,
        hidden_sizes: Sequence[int],
        generator: torch.Generator,
    ):
        super().__init__()
        self.torso, self.feature_size = _mlp_torso(obs_shape, hidden_sizes)
        self._build_heads(num_actions, generator)

    # the torso's nonlinearity after every linear layer, as _mlp_torso builds it
    activation = staticmethod(torch.relu)

    def torso_layers(self) -> list[nn.Linear]:
        """The torso's linear layers in order, each followed by `activation`: what a faster
        evaluation path (tscl/rl/eval_policy.py) computes by itself."""
        return [m for m in self.torso if isinstance(m, nn.Linear)]


class SeparateMLPActorCritic(ActorCritic):
    """Two MLP torsos of `hidden_sizes`, one under each head: the policy reads `torso`, the
    value `value_torso`, so the value loss never moves the policy's features (the PPO
    teacher's `teacher_ppo.shared_torso = false`; Stable-Baselines3's MlpPolicy default).
    Initialised as MLPActorCritic, then the value torso (gain sqrt(2))."""

    def __init__(
        self,
        obs_shape: Sequence[int],
        num_actions: int,
        hidden_sizes: Sequence[int],
        generator: torch.Generator,
    ):
        super().__init__()
        self.torso, self.feature_size = _mlp_torso(obs_shape, hidden_sizes)
        self.value_torso, _ = _mlp_torso(obs_shape, hidden_sizes)
        self._build_heads(num_actions, generator)
        _init_linear_and_conv(self.value_torso, math.sqrt(2), generator)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        return self.policy_head(self.features(obs)), self.value(obs)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.value_head(self.value_torso(obs.float())).squeeze(-1)


class GridCNNActorCritic(ActorCritic):
    """Appendix "Grid World CNN Architecture": 4 conv blocks (16, 16, 32, 64 channels; kernels
    2, 3, 3, 3; strides 1, 1, 1, 3; ReLU after each), a 128-unit dense layer, then the heads.
    Input (N, H, W, C) channels-last, as the suites produce it; no padding in the convolutions.
    """

    DENSE = 128

    def __init__(self, obs_shape: Sequence[int], num_actions: int, generator: torch.Generator):
        super().__init__()
        height, width, in_channels = obs_shape
        layers: list[nn.Module] = []
        for channels, kernel, stride in GRID_CNN_LAYERS:
            layers += [nn.Conv2d(in_channels, channels, kernel, stride), nn.ReLU()]
            in_channels = channels
            height, width = (height - kernel) // stride + 1, (width - kernel) // stride + 1
        layers += [nn.Flatten(), nn.Linear(in_channels * height * width, self.DENSE), nn.ReLU()]
        self.convolutions = nn.Sequential(*layers)
        self.torso = self.convolutions
        self.feature_size = self.DENSE
        self._build_heads(num_actions, generator)

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        return self.torso(obs.float().permute(0, 3, 1, 2))


def _same_max_pool(x: torch.Tensor) -> torch.Tensor:
    """TensorFlow's max_pool(3x3, stride 2, padding="SAME"): output ceil(n / 2), the padding
    split with the extra cell at the end (bottom/right), padded cells never the maximum.

    SAME pads an even side by one cell at the end and an odd side by one at each end: that is
    PyTorch's implicit padding (ignored cells) of n % 2 on both ends plus ceil_mode's last
    window. The same maxima and the same gradients as padding with -inf explicitly
    (tests/test_football_suite.py), without writing a padded copy of every feature map (a
    quarter of the football CNN's evaluation time; scripts/benchmarks/bench_football_cnn.py)."""
    padding = (x.shape[2] % 2, x.shape[3] % 2)
    return nn.functional.max_pool2d(x, 3, 2, padding=padding, ceil_mode=True)


class _ResidualBlock(nn.Module):
    def __init__(self, channels: int):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, channels, 3, padding=1)
        self.conv2 = nn.Conv2d(channels, channels, 3, padding=1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return x + self.conv2(torch.relu(self.conv1(torch.relu(x))))


class GFootballCNNActorCritic(ActorCritic):
    """The football student (thesis fig:GfootballStudentArchitecture): Kurach et al.'s
    `gfootball_impala_cnn`, the network of their PPO baselines, which the thesis says its
    previous work follows. Four stages of (conv 3x3 SAME, max-pool 3x3 stride 2 SAME, two
    residual blocks of ReLU-conv-ReLU-conv) with 16, 32, 32, 32 channels, ReLU, flatten, a
    256-unit dense layer with ReLU; frames scaled by 1/255 as theirs.

    The previous action's one-hot (the observation's last `extra_inputs` entries) joins the
    flattened convolution output before the dense layer: the thesis says only that it is "an
    additional input"; entering before the dense layer lets the torso mix it with the image.
    """

    STAGES = ((16, 2), (32, 2), (32, 2), (32, 2))
    DENSE = 256

    def __init__(
        self,
        frame_shape: Sequence[int],
        extra_inputs: int,
        num_actions: int,
        generator: torch.Generator,
    ):
        super().__init__()
        self.frame_shape = tuple(frame_shape)
        self.frame_size = math.prod(frame_shape)
        height, width, in_channels = frame_shape
        stages: list[nn.Module] = []
        for channels, blocks in self.STAGES:
            stages.append(
                nn.ModuleDict(
                    {
                        "conv": nn.Conv2d(in_channels, channels, 3, padding=1),
                        "blocks": nn.Sequential(*(_ResidualBlock(channels) for _ in range(blocks))),
                    }
                )
            )
            in_channels = channels
            height, width = math.ceil(height / 2), math.ceil(width / 2)
        self.stages = nn.ModuleList(stages)
        self.dense = nn.Linear(in_channels * height * width + extra_inputs, self.DENSE)
        self.torso = nn.ModuleList([self.stages, self.dense])
        self.feature_size = self.DENSE
        self._build_heads(num_actions, generator)

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        frames = obs[:, : self.frame_size].reshape(-1, *self.frame_shape)
        x = frames.permute(0, 3, 1, 2).float().div_(255.0)  # in place: one copy, the same bits
        for stage in self.stages:
            x = stage["blocks"](_same_max_pool(stage["conv"](x)))
        x = torch.relu(x).flatten(1)
        extra = obs[:, self.frame_size :].float()
        return torch.relu(self.dense(torch.cat([x, extra], dim=1)))


class PerTaskActorCritic(ActorCritic):
    """A teacher network that scores every task with the same weights: the observation is
    read as (tasks, features per task), one MLP torso of `hidden_sizes` maps each task's
    features to a hidden vector, the policy head turns each into that task's logit, and the
    value head reads their mean over the tasks (`teacher_ppo.network = "per-task"`; not in the
    thesis). What the teacher learns from one task's progress then holds for every task, and
    the tasks' order means nothing. `shared`: false gives the value its own per-task torso."""

    def __init__(
        self,
        num_tasks: int,
        features_per_task: int,
        hidden_sizes: Sequence[int],
        generator: torch.Generator,
        shared: bool = True,
    ):
        super().__init__()
        self.num_tasks, self.features_per_task = num_tasks, features_per_task
        self.torso, self.feature_size = _mlp_torso((features_per_task,), hidden_sizes)
        self.value_torso = (
            self.torso if shared else _mlp_torso((features_per_task,), hidden_sizes)[0]
        )
        self.policy_head = nn.Linear(self.feature_size, 1)
        self.value_head = nn.Linear(self.feature_size, 1)
        _init_linear_and_conv(self.torso, math.sqrt(2), generator)
        _init_linear_and_conv(self.policy_head, 0.01, generator)
        _init_linear_and_conv(self.value_head, 1.0, generator)
        if not shared:
            _init_linear_and_conv(self.value_torso, math.sqrt(2), generator)

    def _per_task(self, torso: nn.Module, obs: torch.Tensor) -> torch.Tensor:
        """(B, tasks x features) -> (B, tasks, hidden)."""
        rows = obs.float().reshape(-1, self.num_tasks, self.features_per_task)
        hidden = torso(rows.reshape(-1, self.features_per_task))
        return hidden.reshape(rows.shape[0], self.num_tasks, self.feature_size)

    def forward(self, obs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        hidden = self._per_task(self.torso, obs)
        logits = self.policy_head(hidden).squeeze(-1)
        if self.value_torso is self.torso:
            return logits, self.value_head(hidden.mean(1)).squeeze(-1)
        return logits, self.value(obs)

    def value(self, obs: torch.Tensor) -> torch.Tensor:
        return self.value_head(self._per_task(self.value_torso, obs).mean(1)).squeeze(-1)


def make_network(
    kind: str,
    obs_shape: Sequence[int],
    num_actions: int,
    hidden_sizes: Sequence[int],
    generator: torch.Generator,
    frame_shape: Sequence[int] | None = None,
) -> ActorCritic:
    """`frame_shape`: for "gfootball-cnn", the image part of a flat (image, extra) observation."""
    if kind == "mlp":
        return MLPActorCritic(obs_shape, num_actions, hidden_sizes, generator)
    if kind == "cnn":
        return GridCNNActorCritic(obs_shape, num_actions, generator)
    if kind == "gfootball-cnn":
        if frame_shape is None:
            raise ValueError("network 'gfootball-cnn' needs a suite with image frames (football)")
        extra = math.prod(obs_shape) - math.prod(frame_shape)
        return GFootballCNNActorCritic(frame_shape, extra, num_actions, generator)
    raise ValueError(f"unknown network {kind!r}; valid networks: {', '.join(STUDENT_NETWORKS)}")


def count_parameters(model: nn.Module) -> int:
    return sum(p.numel() for p in model.parameters())


class LSTMActorCritic(ActorCritic):
    """The thesis's LSTM teacher ("Network Architecture"): the MLP feature embedding, then an
    LSTM with a hidden state of `lstm_size`, then the policy and value heads.

    The recurrent state travels with the observation: the input is [obs, h, c] and the forward
    pass returns the heads computed from the new h. PPO therefore treats each stored (obs, h, c)
    as one input and back-propagates through a single LSTM step (the stored state is a constant),
    which keeps the shared `ppo_update` (shuffled minibatches) valid for recurrent teachers.
    """

    def __init__(
        self,
        obs_size: int,
        num_actions: int,
        hidden_sizes: Sequence[int],
        lstm_size: int,
        generator: torch.Generator,
    ):
        super().__init__()
        self.obs_size, self.lstm_size = obs_size, lstm_size
        self.embedding = MLPActorCritic((obs_size,), num_actions, hidden_sizes, generator).torso
        self.lstm = nn.LSTMCell(self.embedding[-2].out_features, lstm_size)
        for name, weight in self.lstm.named_parameters():
            if "weight" in name:
                nn.init.orthogonal_(weight, generator=generator)
            else:
                nn.init.zeros_(weight)
        self.torso = self.embedding
        self.feature_size = lstm_size
        self.policy_head = nn.Linear(lstm_size, num_actions)
        self.value_head = nn.Linear(lstm_size, 1)
        _init_linear_and_conv(self.policy_head, 0.01, generator)
        _init_linear_and_conv(self.value_head, 1.0, generator)

    @property
    def input_size(self) -> int:
        return self.obs_size + 2 * self.lstm_size

    def recurrent_step(self, inputs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """[obs, h, c] (N, input_size) -> (features h' (N, lstm_size), new state [h', c'])."""
        obs = inputs[:, : self.obs_size].float()
        h = inputs[:, self.obs_size : self.obs_size + self.lstm_size]
        c = inputs[:, self.obs_size + self.lstm_size :]
        h, c = self.lstm(self.embedding(obs), (h, c))
        return h, torch.cat([h, c], dim=1)

    def features(self, obs: torch.Tensor) -> torch.Tensor:
        return self.recurrent_step(obs)[0]
