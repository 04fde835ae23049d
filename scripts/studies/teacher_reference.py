"""The PPO teacher beside a reference PPO: tscl's teacher (tab:teacherPPO) and
Stable-Baselines3's PPO with the same settings, observation (PTR) and seeds, on the two
synthetic CMDPs of tscl/studies/simulated_student.py (docs/teachers.md has its last table).

    pip install -e ".[reference]"
    .venv/bin/python scripts/studies/teacher_reference.py --jobs 2               # both CMDPs, 10 seeds

For each implementation, network (one torso shared by policy and value, the thesis's; or one
each) and seed it prints the first CMDP step whose task distribution put more than 95% on one
task, and, on the simulated student, the total after 1,000 steps (noise-free: ceiling x the
summed skills; uniform sampling ends at about 3.3). On the noise CMDP (returns uniform in
[0, 0.3], no signal) a run stops at its first collapse.

The SB3 teacher: `PPO("MlpPolicy")` with n_steps 4 (one actor), batch 4, 4 epochs, learning
rate 0.03 decaying linearly to 0 over the run, discount 1, GAE 0.95, clip 0.2, entropy 0.01,
value 0.5, gradient clip 0.5, advantages normalised, the 64-128-64 ReLU torso (shared through
one features extractor, or one extractor per head), SB3's orthogonal initialisation. Its
probabilities are read from its policy on the observation each action was drawn for.
The differences that remain are listed at the end of the output and in docs/teachers.md.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor
from multiprocessing import get_context

import numpy as np

from tscl.experiments.spec import JobSpec
from tscl.foundation.lifetime import exit_with_parent
from tscl.planning.collapse import median_step
from tscl.rl.config import TeacherPPOConfig
from tscl.studies.simulated_student import NoiseStudent, SimulatedStudent, simulate_spec

STUDENTS = {"noise": NoiseStudent(), "simulated": SimulatedStudent()}
DIFFERENCES = [
    "value loss: c1 x mse in both (tscl since ALGORITHM_VERSION 3)",
    "learning-rate schedule: tscl's k-th update uses 0.03 (1 - k/250); SB3's uses 0.03 x the "
    "progress left after the rollout, 0.03 (1 - 4(k+1)/1000): one update later",
    "initialisation: both orthogonal with gains sqrt(2), 0.01 (policy), 1 (value); other "
    "random streams",
    "value bootstrapping: tscl bootstraps every rollout from the next observation's value; SB3 "
    "the same (the CMDP never terminates); SB3 also bootstraps its final truncation",
    "observation: the same PTR vector (tscl.teachers.observations), float32",
]


def run_tscl(student: str, seed: int, shared: bool, steps: int, stop_at_collapse: bool) -> dict:
    import torch

    torch.set_num_threads(1)
    spec = JobSpec(teacher="ppo", observation="ptr", seed=seed, teacher_steps=steps,
                   teacher_ppo=TeacherPPOConfig(shared_torso=shared))  # fmt: skip
    stop = (lambda sim: sim.first_collapse() is not None) if stop_at_collapse else None
    sim = simulate_spec(spec, STUDENTS[student], stop)
    return {"collapse": sim.first_collapse(), "total": sim.final_total, "steps": len(sim.chosen)}


def run_sb3(student: str, seed: int, shared: bool, steps: int, stop_at_collapse: bool) -> dict:
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback
    from torch import nn

    from tscl.foundation.seeding import numpy_generator
    from tscl.teachers.observations import observe

    torch.set_num_threads(1)
    model_student = STUDENTS[student]
    names = model_student.names
    n = len(names)

    class CMDP(gym.Env):
        """The simulated student as SB3 sees it: action = task, observation = PTR, reward =
        the summed evaluation returns; the evaluation noise from the stream tscl uses."""

        observation_space = gym.spaces.Box(-np.inf, np.inf, (n + 1,), np.float32)
        action_space = gym.spaces.Discrete(n)

        def reset(self, seed=None, options=None):
            self.skills, self.chosen, self.rows, self.t = model_student.initial(), [], [], 0
            return np.zeros(n + 1, np.float32), {}

        def step(self, action):
            self.skills = model_student.train(self.skills, int(action))
            returns, _ = model_student.evaluate(
                self.skills, numpy_generator(seed, "sim-eval", self.t)
            )
            self.chosen.append(int(action))
            self.rows.append(returns)
            self.t += 1
            self.total = model_student.expected_total(self.skills)  # kept past the auto-reset
            obs = observe("ptr", self.chosen, np.array(self.rows), n)
            return obs.astype(np.float32), float(returns.sum()), False, self.t >= steps, {}

    from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

    class Torso(BaseFeaturesExtractor):
        """tab:teacherPPO's 64-128-64 ReLU MLP; one for both heads, or one per head."""

        def __init__(self, observation_space):
            super().__init__(observation_space, 64)
            self.net = nn.Sequential(nn.Linear(n + 1, 64), nn.ReLU(), nn.Linear(64, 128), nn.ReLU(),
                                     nn.Linear(128, 64), nn.ReLU())  # fmt: skip

        def forward(self, obs):
            return self.net(obs)

    probabilities: list[np.ndarray] = []

    class Watch(BaseCallback):
        def _on_step(self) -> bool:
            with torch.no_grad():
                dist = self.model.policy.get_distribution(self.locals["obs_tensor"])
            p = dist.distribution.probs[0].numpy()
            probabilities.append(p)
            return not (stop_at_collapse and p.max() > 0.95)

    env = CMDP()
    model = PPO(
        "MlpPolicy", env, learning_rate=lambda progress: 0.03 * progress, n_steps=4, batch_size=4,
        n_epochs=4, gamma=1.0, gae_lambda=0.95, clip_range=0.2, ent_coef=0.01, vf_coef=0.5,
        max_grad_norm=0.5, normalize_advantage=True, seed=seed, device="cpu", verbose=0,
        policy_kwargs={"features_extractor_class": Torso, "net_arch": {"pi": [], "vf": []},
                       "share_features_extractor": shared},
    )  # fmt: skip
    model.learn(total_timesteps=steps, callback=Watch())
    collapse = next((t for t, p in enumerate(probabilities) if p.max() > 0.95), None)
    return {"collapse": collapse, "total": env.total,
            "steps": len(probabilities)}  # fmt: skip


def _work(item):
    implementation, student, seed, shared, steps, stop = item
    run = run_tscl if implementation == "tscl" else run_sb3
    return item, run(student, seed, shared, steps, stop)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--seeds", type=int, default=10)
    parser.add_argument("--steps", type=int, default=1000, help="CMDP steps (the thesis: 1,000)")
    parser.add_argument("--students", nargs="+", default=list(STUDENTS), choices=list(STUDENTS))
    parser.add_argument("--jobs", type=int, default=1)
    args = parser.parse_args()
    sys.path.insert(0, str(__import__("pathlib").Path(__file__).resolve().parent))
    items = [
        (implementation, student, seed, shared, args.steps, student == "noise")
        for student in args.students for shared in (True, False)
        for implementation in ("tscl", "sb3") for seed in range(args.seeds)
    ]  # fmt: skip
    start = time.perf_counter()
    with ProcessPoolExecutor(
        args.jobs, get_context("spawn"), exit_with_parent, (os.getpid(),)
    ) as pool:
        found = dict(pool.map(_work, items))
    print(f"{len(items)} runs in {time.perf_counter() - start:.0f} s\n")
    for student in args.students:
        print(f"## {student} CMDP ({args.seeds} seeds)\n")
        print(
            "| implementation | network | first step > 95% on one task, per seed | median |"
            + (" total after 1,000 steps, per seed | mean |" if student == "simulated" else "")
        )
        print("| --- | --- | --- | --- |" + (" --- | --- |" if student == "simulated" else ""))
        for shared in (True, False):
            for implementation in ("tscl", "sb3"):
                runs = [found[(implementation, student, s, shared, args.steps, student == "noise")]
                        for s in range(args.seeds)]  # fmt: skip
                steps = [r["collapse"] for r in runs]
                shown = ", ".join("-" if c is None else str(c) for c in steps)
                middle = median_step(steps)
                line = (f"| {implementation} | {'shared' if shared else 'separate'} | {shown} | "
                        f"{'-' if middle is None else f'{middle:g}'} |")  # fmt: skip
                if student == "simulated":
                    totals = [r["total"] for r in runs]
                    line += f" {', '.join(f'{t:.2f}' for t in totals)} | {np.mean(totals):.2f} |"
                print(line)
        print(f"\n(-: not within {args.steps} steps)\n")
    print("Differences between the two implementations:")
    for difference in DIFFERENCES:
        print(f"- {difference}")


if __name__ == "__main__":
    main()
