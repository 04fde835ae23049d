"""The PPO teacher (thesis "Teacher Curriculum Markov Decision Process", "Network Architecture",
tab:teacherPPO): a PPO agent whose action is the next task, whose observation is one of the
history observations (or PCA of the student's weights) and whose reward is the CMDP reward.

It reuses the student's rollout math and update: `gae` and `ppo_update` from tscl/rl. The CMDP
is one environment (one actor) that never ends; every `unroll_length` CMDP steps (thesis: 4)
the teacher bootstraps from the value of the next observation and runs `epochs` PPO epochs.
The learning rate decays linearly to 0 over the job's teacher_steps / unroll_length updates
(tab:teacherPPO "Linear learning rate schedule").
"""

from __future__ import annotations

import math

import numpy as np
import torch

from tscl.foundation.seeding import torch_generator
from tscl.rl.config import TeacherPPOConfig
from tscl.rl.gae import gae
from tscl.rl.networks import (
    LSTMActorCritic,
    PerTaskActorCritic,
    SeparateMLPActorCritic,
    make_network,
)
from tscl.rl.ppo import Batch, make_optimizer, ppo_update
from tscl.teachers.base import Choice, History, checked_count, checked_fraction
from tscl.teachers.observations import (
    OBSERVATIONS,
    observation_size,
    observe,
    per_task_network_problem,
)
from tscl.teachers.pca import PCABasis

LSTM_SIZE = 128  # the thesis's LSTM hidden state


class PPOTeacher:
    """`ppo`. Its own parameters (teacher_params): `alpha` for the EMA observation, `fast_alpha`
    and `slow_alpha` for FS-EMA, `pca_components` and `pca_rounds` for PCA (the basis's size,
    and the rounds of the weight dataset it is fitted on, tscl/teachers/pca.py). The job's:
    `observation`, `teacher_ppo` (tab:teacherPPO), `seed` (its generators' root),
    `teacher_steps` (the learning-rate schedule's length) and, for the PCA observation, the
    fitted `pca_basis` (the registry fits it)."""

    def __init__(
        self,
        tasks: tuple[str, ...],
        *,
        observation: str,
        teacher_ppo: TeacherPPOConfig,
        seed: int,
        teacher_steps: int,
        alpha: float = 0.5,
        fast_alpha: float = 0.5,
        slow_alpha: float = 0.1,
        pca_components: int = 16,
        pca_rounds: int = 8,
        pca_basis: PCABasis | None = None,
    ):
        self.check_parameters(alpha, fast_alpha, slow_alpha, pca_components, pca_rounds)
        if observation == "pca" and pca_basis is None:
            raise ValueError("the PCA observation needs its fitted basis (`pca_basis`)")
        self.observation_name = observation
        # what the history observations read (OBSERVATIONS[...].reads)
        self.observation_parameters = {
            "alpha": alpha,
            "fast_alpha": fast_alpha,
            "slow_alpha": slow_alpha,
        }
        self.pca_basis = pca_basis
        self.config = teacher_ppo
        self.seed = seed
        self.teacher_steps = teacher_steps
        self.num_tasks = len(tasks)
        self.obs_size = observation_size(observation, self.num_tasks, pca_components)
        generator = torch_generator(seed, "teacher-init")
        if self.config.network == "lstm":
            self.model = LSTMActorCritic(
                self.obs_size, self.num_tasks, self.config.hidden_sizes, LSTM_SIZE, generator
            )
            self.recurrent_state = torch.zeros(2 * LSTM_SIZE)
        elif self.config.network == "per-task":
            if problem := per_task_network_problem(observation):
                raise ValueError(problem)
            per_task = OBSERVATIONS[observation].per_task
            self.model = PerTaskActorCritic(
                self.num_tasks, per_task, self.config.hidden_sizes, generator,
                self.config.shared_torso,
            )  # fmt: skip
            self.recurrent_state = torch.zeros(0)
        elif self.config.shared_torso:
            self.model = make_network(
                "mlp", (self.obs_size,), self.num_tasks, self.config.hidden_sizes, generator
            )
            self.recurrent_state = torch.zeros(0)
        else:
            self.model = SeparateMLPActorCritic(
                (self.obs_size,), self.num_tasks, self.config.hidden_sizes, generator
            )
            self.recurrent_state = torch.zeros(0)
        self.optimizer = make_optimizer(self.model, self.config)
        self.transitions: list[tuple[torch.Tensor, int, float, float, float]] = []
        self.pending: tuple[torch.Tensor, int, float, float, torch.Tensor] | None = None
        self.updates = 0
        # value_normalization: the running count, mean and sum of squared deviations (Welford)
        # of every value target so far; the value head predicts (return - mean) / std
        self.return_moments = np.zeros(3)
        # what the latest step showed (`diagnostics`): its value estimate, and the PPO update
        # it completed (NaN on the steps that complete none)
        self.last_value = float("nan")
        self.last_update: dict[str, float] = {}

    @staticmethod
    def check_parameters(
        alpha: float, fast_alpha: float, slow_alpha: float, pca_components: int, pca_rounds: int
    ) -> None:
        """The ranges of the teacher's own parameters (without building its networks, so that
        a file is checked at plan time in milliseconds); their defaults are the constructor's."""
        for key, value in (
            ("alpha", alpha),
            ("fast_alpha", fast_alpha),
            ("slow_alpha", slow_alpha),
        ):
            checked_fraction(key, value)
        checked_count("pca_components", pca_components)
        checked_count("pca_rounds", pca_rounds)

    # -- observation
    def observation(self, history: History) -> np.ndarray:
        if self.pca_basis is not None:
            if history.student_weights is None:
                raise RuntimeError("the PCA observation needs the student's weights")
            return self.pca_basis.project(history.student_weights())
        return observe(
            self.observation_name,
            history.chosen,
            history.evaluated(),
            self.num_tasks,
            self.observation_parameters,
        )

    def _input(self, observation: np.ndarray) -> torch.Tensor:
        return torch.cat([torch.as_tensor(observation, dtype=torch.float32), self.recurrent_state])

    # -- the teacher protocol
    @torch.no_grad()
    def choose(self, history: History, rng: np.random.Generator) -> Choice:
        observation = self.observation(history)
        inputs = self._input(observation)
        if isinstance(self.model, LSTMActorCritic):
            features, new_state = self.model.recurrent_step(inputs[None])
            logits, value = (
                self.model.policy_head(features),
                self.model.value_head(features).squeeze(-1),
            )
            new_state = new_state[0]
        else:
            logits, value = self.model(inputs[None])
            new_state = self.recurrent_state
        log_probs = torch.log_softmax(logits[0], -1)
        probabilities = log_probs.double().exp().numpy()
        probabilities /= probabilities.sum()
        action = int(rng.choice(self.num_tasks, p=probabilities))
        estimate = self._denormalised(float(value[0]))
        self.pending = (inputs, action, float(log_probs[action]), estimate, new_state)
        self.last_value = estimate
        return Choice(action, probabilities, np.asarray(observation, dtype=float))

    # -- value normalisation
    def _scale(self) -> tuple[float, float]:
        """(mean, std) of the value targets so far (std 1 until there are two)."""
        count, mean, squares = self.return_moments
        if count < 2:
            return float(mean), 1.0
        return float(mean), max(float(np.sqrt(squares / count)), 1e-4)

    def _denormalised(self, value: float) -> float:
        if not self.config.value_normalization:
            return value
        mean, std = self._scale()
        return value * std + mean

    def _observe_returns(self, returns: np.ndarray) -> None:
        """Welford's update of the running moments with a batch of value targets."""
        for target in np.asarray(returns, dtype=float):
            count, mean, squares = self.return_moments
            count += 1
            delta = target - mean
            mean += delta / count
            squares += delta * (target - mean)
            self.return_moments = np.array([count, mean, squares])

    def diagnostics(self) -> dict[str, float]:
        """The latest step's value estimate (in return units) and, on a step that completed a
        PPO update, that update's mean approximate KL and clip fraction (NaN otherwise)."""
        return {
            "value": self.last_value,
            "approx_kl": self.last_update.get("approx_kl", float("nan")),
            "clip_fraction": self.last_update.get("clip_fraction", float("nan")),
        }

    def update(self, history: History, reward: float) -> None:
        if self.pending is None:
            raise RuntimeError("update() without a preceding choose()")
        inputs, action, log_prob, value, new_state = self.pending
        self.pending = None
        # A step that was not evaluated (eval_every > 1) has no reward; it counts as 0.
        self.transitions.append(
            (inputs, action, log_prob, value, 0.0 if math.isnan(reward) else reward)
        )
        self.recurrent_state = new_state
        self.last_update = {}
        if len(self.transitions) == self.config.unroll_length:
            self._learn(self._input(self.observation(history)))

    def _learn(self, next_inputs: torch.Tensor) -> None:
        inputs, actions, log_probs, values, rewards = zip(*self.transitions, strict=True)
        with torch.no_grad():
            last_value = self.model.value(next_inputs[None]).numpy()
        if self.config.value_normalization:  # GAE in return units
            last_value = np.array([self._denormalised(float(last_value[0]))], dtype=np.float32)
        values_array = np.array(values, dtype=np.float32)[:, None]
        advantages, returns = gae(
            np.array(rewards, dtype=np.float32)[:, None], values_array,
            np.zeros_like(values_array, dtype=bool), last_value,
            self.config.discount, self.config.gae_lambda,
        )  # fmt: skip
        targets = returns[:, 0]
        if self.config.value_normalization:  # the value head learns the scaled targets
            self._observe_returns(targets)
            mean, std = self._scale()
            targets = ((targets - mean) / std).astype(np.float32)
        batch = Batch(
            obs=torch.stack(inputs),
            actions=torch.tensor(actions, dtype=torch.int64),
            log_probs=torch.tensor(log_probs, dtype=torch.float32),
            values=torch.from_numpy(values_array[:, 0]),
            advantages=torch.from_numpy(advantages[:, 0]),
            returns=torch.from_numpy(targets),
        )
        total_updates = max(1, self.teacher_steps // self.config.unroll_length)
        learning_rate = self.config.learning_rate
        if self.config.linear_learning_rate_schedule:
            learning_rate *= max(0.0, 1.0 - self.updates / total_updates)
        self.last_update = ppo_update(
            self.model, self.optimizer, batch, self.config,
            torch_generator(self.seed, "teacher-update", self.updates), learning_rate,
        )  # fmt: skip
        self.updates += 1
        self.transitions.clear()

    # -- checkpoint
    def state_dict(self) -> dict:
        return {
            "model": self.model.state_dict(),
            "optimizer": self.optimizer.state_dict(),
            "transitions": list(self.transitions),
            "updates": self.updates,
            "recurrent_state": self.recurrent_state,
            "return_moments": self.return_moments.tolist(),
            "last_value": self.last_value,
        }

    def load_state_dict(self, state: dict) -> None:
        self.model.load_state_dict(state["model"])
        self.optimizer.load_state_dict(state["optimizer"])
        self.transitions = list(state["transitions"])
        self.updates = state["updates"]
        self.recurrent_state = state["recurrent_state"]
        # checkpoints written before value normalisation and diagnostics have neither
        self.return_moments = np.array(state.get("return_moments", [0.0, 0.0, 0.0]))
        self.last_value = state.get("last_value", float("nan"))
        self.last_update = {}
