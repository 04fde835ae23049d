"""All randomness of a job derives from its one seed through named paths.

`seed_sequence(seed, "train", step)` gives an independent, reproducible stream for each purpose
and CMDP step (numpy's SeedSequence spawn keys), so nothing depends on global random state or on
how many numbers an earlier phase drew, and a job resumed at a CMDP-step boundary re-creates
exactly the generators an uninterrupted run would have used.
"""

from __future__ import annotations

import hashlib

import numpy as np
import torch


def _key(part: int | str) -> int:
    if isinstance(part, int):
        return part
    return int.from_bytes(hashlib.blake2b(part.encode(), digest_size=4).digest(), "little")


def seed_sequence(seed: int, *path: int | str) -> np.random.SeedSequence:
    return np.random.SeedSequence(entropy=seed, spawn_key=tuple(_key(p) for p in path))


def int_seeds(seed: int, *path: int | str, count: int) -> list[int]:
    """`count` independent 32-bit seeds (e.g. one per environment)."""
    return [int(s) for s in seed_sequence(seed, *path).generate_state(count, dtype=np.uint32)]


def numpy_generator(seed: int, *path: int | str) -> np.random.Generator:
    return np.random.default_rng(seed_sequence(seed, *path))


def torch_generator(seed: int, *path: int | str) -> torch.Generator:
    generator = torch.Generator()
    generator.manual_seed(int(seed_sequence(seed, *path).generate_state(1, dtype=np.uint64)[0]))
    return generator
