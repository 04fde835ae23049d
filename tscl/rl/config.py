"""PPO hyperparameters as frozen dataclasses.

Field names are the row names of the thesis's hyperparameter tables in snake_case, so that the
`student` and `teacher_ppo` tables of experiments.toml read like tab:studentGWPPO and
tab:teacherPPO. The tables' "Training steps" rows are the job-level budgets `student_steps` and
`teacher_steps` instead (tscl/experiments/spec.py), since a scale preset changes them.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from tscl.foundation.errors import ConfigError, check_range

# The networks a config may name (built by tscl/rl/networks.py; listed here so that checking an
# experiment file does not import torch).
STUDENT_NETWORKS = ("cnn", "gfootball-cnn", "mlp")
# The appendix's grid CNN ("Grid World CNN Architecture"): (channels, kernel, stride) of its
# four unpadded convolutions, the one definition tscl/rl/networks.py builds from and the plan's
# check of an observation's size reads (without importing torch).
GRID_CNN_LAYERS = ((16, 2, 1), (16, 3, 1), (32, 3, 1), (64, 3, 3))


def network_problem(network: str, obs_shape: tuple[int, ...], frame_shape) -> str | None:
    """Why a student `network` cannot read observations of `obs_shape` (None: it can). The MLP
    reads any shape; the grid CNN an (H, W, C) image large enough for its convolutions; the
    football CNN a suite with image frames."""
    if network == "cnn":
        if len(obs_shape) != 3:
            return "the grid CNN reads (height, width, channels) images"
        height, width = obs_shape[:2]
        for _, kernel, stride in GRID_CNN_LAYERS:
            height, width = (height - kernel) // stride + 1, (width - kernel) // stride + 1
            if height < 1 or width < 1:
                return "too small an image for the grid CNN's unpadded convolutions"
    if network == "gfootball-cnn" and frame_shape is None:
        return "the football CNN needs a suite with image frames (football)"
    return None


TEACHER_NETWORKS = ("mlp", "lstm", "per-task")


@dataclass(frozen=True)
class PPOConfig:
    """Defaults: tab:studentGWPPO (the grid-world student)."""

    learning_rate: float = 3e-4
    linear_learning_rate_schedule: bool = False
    discount: float = 0.999
    entropy_loss_coefficient: float = 0.01
    value_loss_coefficient: float = 0.5
    gradient_norm_clip: float = 0.5
    gae_lambda: float = 0.95
    clipping_range: float = 0.2
    normalize_advantage: bool = True
    minibatches: int = 1
    epochs: int = 2
    optimizer: str = "adam"
    unroll_length: int = 256
    number_of_actors: int = 40
    # > 0: a minibatch goes through the network this many samples at a time, its gradients
    # accumulated, so peak memory is bounded by micro_batch instead of the minibatch; the update
    # is the same up to float rounding (not part of the thesis: a memory bound for laptops).
    micro_batch: int = 0

    def __post_init__(self) -> None:
        """The ranges every PPO config keeps, wherever it is built (a ConfigError names the
        field): the parser reports them at the file's line."""
        check_range(self, ("minibatches", "epochs", "unroll_length", "number_of_actors"), 1)
        check_range(self, ("discount", "gae_lambda"), 0, 1)
        check_range(self, ("micro_batch",), 0)
        if self.learning_rate <= 0:
            raise ConfigError(
                "learning_rate", f"expected a positive number, found {self.learning_rate}"
            )
        if self.minibatches > self.batch_size:
            raise ConfigError(
                "minibatches",
                f"{self.minibatches} minibatches exceed the batch of {self.batch_size} samples",
            )
        if self.batch_size % self.minibatches:
            # PPO takes batch // minibatches samples per minibatch: a remainder would mean more
            # (and smaller) minibatch updates than asked for, and samples left out of every epoch
            raise ConfigError(
                "minibatches",
                f"expected a divisor of the batch of {self.batch_size} samples "
                f"(unroll_length x number_of_actors), found {self.minibatches}",
            )

    @property
    def batch_size(self) -> int:
        return self.unroll_length * self.number_of_actors

    @property
    def minibatch_size(self) -> int:
        return self.batch_size // self.minibatches


@dataclass(frozen=True)
class StudentConfig(PPOConfig):
    """The student: PPO plus its network. Defaults are the grid-world student's
    (tab:studentGWPPO); the football suite's defaults (its class's `defaults`, `tscl.experiments.spec.suite_student`)
    set tab:FixedHyperparameters and its network for football jobs.

    network: "mlp" (thesis "Experimental Setup", fig:studentNetwork), "cnn" (appendix
    "Grid World CNN Architecture") or "gfootball-cnn" (the football student,
    fig:GfootballStudentArchitecture). hidden_sizes: the MLP torso; the thesis gives only the
    total ("roughly 400'000 weights"), (192, 192) gives 398,599 on the 25x25x3 input.
    """

    network: str = "mlp"
    hidden_sizes: tuple[int, ...] = (192, 192)

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.linear_learning_rate_schedule:
            # tscl/rl/student.py trains at a constant rate (tab:studentGWPPO names no schedule):
            # accepting true would change the job id and nothing else
            raise ConfigError(
                "linear_learning_rate_schedule",
                "the student trains at a constant learning rate (tab:studentGWPPO); the linear "
                "schedule is the PPO teacher's (teacher_ppo.linear_learning_rate_schedule)",
            )


@dataclass(frozen=True)
class TeacherPPOConfig(PPOConfig):
    """Defaults: tab:teacherPPO. One actor: the CMDP is a single environment."""

    learning_rate: float = 0.03
    linear_learning_rate_schedule: bool = True
    discount: float = 1.0
    epochs: int = 4
    unroll_length: int = 4
    number_of_actors: int = 1
    network: str = "mlp"
    hidden_sizes: tuple[int, ...] = (64, 128, 64)
    # Not in tab:teacherPPO, which the defaults keep (docs/teachers.md, "Why the PPO teacher
    # collapses"). shared_torso: one MLP torso under the policy and value heads, the thesis's
    # "shared parameters for policy and value" ("Proximal Policy Optimization"); false gives
    # each head its own torso of `hidden_sizes` (Stable-Baselines3's default). Only the mlp
    # network can be split. value_normalization: the value head learns the returns scaled by
    # their running mean and standard deviation, so that the undiscounted (discount 1) CMDP
    # return, which grows with the steps, does not grow the value loss and the shared features.
    shared_torso: bool = True
    value_normalization: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.number_of_actors != 1:
            # the CMDP is one environment (tscl/teachers/ppo_teacher.py): no second actor to
            # read it, so the key would change the job id and nothing else
            raise ConfigError(
                "number_of_actors",
                f"the teacher's CMDP has one actor (one student); expected 1, found "
                f"{self.number_of_actors}",
            )
        if self.network == "lstm" and not self.shared_torso:
            raise ConfigError(
                "shared_torso",
                "only the mlp teacher network can be split into two torsos; the lstm teacher "
                "shares its embedding and LSTM between policy and value (leave shared_torso "
                "true)",
            )


# A budget rounded up to whole rollouts by more than this fraction is worth a warning at plan
# time (the thesis's 10,000 steps run as 10,240: 2.4%, said nowhere; 4,096 as 10,240: said).
ROUNDING_WARNING = 0.05


def whole_rollouts(steps: int, unroll_length: int, actors: int) -> int:
    """The PPO updates that train at least `steps` environment steps in whole rollouts of
    `unroll_length` x `actors` steps (at least one)."""
    return max(1, math.ceil(steps / (unroll_length * actors)))


def trained_steps(steps: int, config: StudentConfig) -> int:
    """The environment steps a budget of `steps` per CMDP step trains: whole rollouts of
    unroll_length x number_of_actors (10,240 for the thesis's 10,000)."""
    rollouts = whole_rollouts(steps, config.unroll_length, config.number_of_actors)
    return rollouts * config.unroll_length * config.number_of_actors


def rounding_note(steps: int, config: StudentConfig) -> str:
    """'10,240 student steps per CMDP step run where 4,096 are written (whole rollouts of 40
    actors x 256 steps)' where rounding changes the budget by more than ROUNDING_WARNING; ''."""
    trained = trained_steps(steps, config)
    if trained - steps <= ROUNDING_WARNING * steps:
        return ""
    return (
        f"{trained:,} student steps per CMDP step run where {steps:,} are written (whole "
        f"rollouts of {config.number_of_actors} actors x {config.unroll_length} steps: "
        f"student.number_of_actors x student.unroll_length)"
    )
