"""Row-independent policy forward passes for evaluation.

An evaluation episode's trajectory must depend only on the model and the episode's own seeds,
never on which other episodes share its batch, on the batch size or on the number of processes
(tscl/rl/evaluate.py). A float32 matrix product does not give that for free: BLAS picks its
kernels and blocking by the matrix shape, so the same row can round differently in a batch of 8
than in a batch of 9 (measured here with torch 2.13 on x86-64: every 7th batch size differs).
Two mechanisms make each row's logits a function of that row alone:

- Fixed-size chunks: every network layer that runs in float32 is applied to chunks of exactly
  `CHUNK_ROWS` rows (the last chunk padded with zeros), so the kernel and its summation order
  never change, whatever the number of live episodes.
- An exact, incremental first layer for the MLP (`IncrementalMLPPolicy`): the first layer has
  1,875 inputs and dominated evaluation, yet a MiniGrid step changes at most three cells (nine
  inputs). Its weights are rounded once to a fixed-point grid (integers times 2**-shift, held in
  float64) so that every pre-activation is an exact integer sum below 2**53: exact sums do not
  depend on their order, so updating the pre-activation from the changed inputs gives bit for
  bit what a full product gives. The rounding error of the weights is below 2**-33 of the largest
  weight, far below float32's own rounding; tests/test_eval_policy.py bounds the difference of
  the logits from the plain float32 forward pass.

Both are used by every backend of a suite, so the same job gives the same rows on each.
"""

from __future__ import annotations

import math
from typing import Protocol

import numba
import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from tscl.rl.networks import ActorCritic, MLPActorCritic

# Rows per float32 forward chunk. Larger chunks are cheaper per row (0.64 us vs 1.08 us per row
# of a 192x192 layer at 256 vs 64 rows, measured here), but the tail of an evaluation has few
# live episodes and pays for the padding: 64 balances the two for the thesis's protocol.
CHUNK_ROWS = 64
# uint8 observations: an input changes by at most 255
_MAX_INPUT = 255
_FLOAT64_EXACT_BITS = 53


def chunked(function, rows: torch.Tensor, chunk: int = CHUNK_ROWS) -> torch.Tensor:
    """`function` applied to `rows` in chunks of exactly `chunk` rows (zero-padded), so that
    each output row depends only on its input row."""
    count = rows.shape[0]
    padded = math.ceil(count / chunk) * chunk
    if padded != count:
        rows = torch.cat([rows, rows.new_zeros((padded - count, *rows.shape[1:]))])
    outputs = [function(rows[start : start + chunk]) for start in range(0, padded, chunk)]
    return torch.cat(outputs)[:count]


class RowPolicy(Protocol):
    """The logits of a batch of evaluation episodes, each row independent of the others.

    Episodes occupy numbered slots; `start` announces new episodes (their first observations),
    `logits` gives the logits for the current observations of some slots: obs[i] is slot
    slots[i]'s, or with by_slot=True obs[slots[i]] is (obs is then a whole batch's buffer, read in
    place). `changed_cells`, where the environment knows them (MiniGrid's `changed_cells`), name
    the only cells of each row that can differ from that slot's previous observation; without
    them every input is compared.
    """

    def start(self, slots: np.ndarray, obs: np.ndarray) -> None: ...

    def logits(
        self,
        slots: np.ndarray,
        obs: np.ndarray,
        changed_cells: np.ndarray | None = None,
        by_slot: bool = False,
    ) -> np.ndarray: ...


class ChunkedPolicy:
    """Any network: the plain forward pass in fixed-size chunks (no per-slot state)."""

    def __init__(self, model: ActorCritic):
        self.model = model

    def start(self, slots: np.ndarray, obs: np.ndarray) -> None:
        return None

    @torch.no_grad()
    def logits(
        self,
        slots: np.ndarray,
        obs: np.ndarray,
        changed_cells: np.ndarray | None = None,
        by_slot: bool = False,
    ) -> np.ndarray:
        if by_slot:
            obs = obs[slots]
        return chunked(lambda rows: self.model(rows)[0], torch.from_numpy(obs)).numpy()


def fixed_point_shift(weight: torch.Tensor, inputs: int) -> int:
    """The power of two that scales `weight` to integers whose products with uint8 inputs,
    summed over `inputs` terms (plus one step's changes), stay exact in float64."""
    largest = float(weight.abs().max())
    if largest == 0.0:
        return 0
    # |w * 2**shift| <= 2**weight_bits, times 255, times (inputs + changes) must stay < 2**53
    headroom = math.ceil(math.log2(_MAX_INPUT + 1)) + math.ceil(math.log2(2 * inputs + 1))
    weight_bits = _FLOAT64_EXACT_BITS - headroom
    return weight_bits - math.ceil(math.log2(largest))


@numba.njit(cache=True, nogil=True)
def _apply_changes(slots, flat, rows, inputs, previous, weight, pre_activation, moved):
    """For each k: the inputs inputs[k] of observation flat[rows[k]] that differ from slot
    slots[k]'s previous values add (new - old) * their weight rows to its pre-activation, one
    input at a time (an input named twice is then seen unchanged the second time). Writes the
    slots that changed to `moved`; returns how many. Exact: integer-valued float64 sums."""
    count = 0
    for k in range(slots.shape[0]):
        slot, row, changed = slots[k], rows[k], False
        for j in range(inputs.shape[1]):
            index = inputs[k, j]
            new, old = flat[row, index], previous[slot, index]
            if new != old:
                delta = np.float64(new) - np.float64(old)
                for h in range(weight.shape[1]):
                    pre_activation[slot, h] += delta * weight[index, h]
                previous[slot, index] = new
                changed = True
        if changed:
            moved[count] = slot
            count += 1
    return count


class IncrementalMLPPolicy:
    """The MLP with an exact fixed-point first layer updated from the changed inputs only."""

    def __init__(self, model: MLPActorCritic, slots: int):
        layers = [m for m in model.torso if isinstance(m, nn.Linear)]
        first = layers[0]
        weight = first.weight.detach()
        self.inputs = weight.shape[1]
        self.shift = fixed_point_shift(weight, self.inputs)
        # (inputs, hidden): one row per input, so the changed inputs gather whole rows
        fixed = torch.round(torch.ldexp(weight.double(), torch.tensor(self.shift)))
        self.weight = np.ascontiguousarray(fixed.T.numpy())
        self.scale = 2.0**-self.shift
        self.bias = first.bias.detach().numpy()
        # The rest of the network as plain (weight, bias) pairs: the same kernels as the
        # modules (nn.Linear is F.linear), without the module call overhead per chunk.
        self.hidden = [(m.weight.detach(), m.bias.detach()) for m in layers[1:]]
        self.head = (model.policy_head.weight.detach(), model.policy_head.bias.detach())
        self.previous = np.zeros((slots, self.inputs), dtype=np.uint8)
        self.pre_activation = np.zeros((slots, weight.shape[0]), dtype=np.float64)
        self._moved = np.zeros(slots, dtype=np.int64)
        # Each slot's last logits: a step that changes no input (a turn-less no-op: pickup with
        # nothing in front, forward into a wall) leaves them as they were, so only the slots
        # whose input changed run the network again. Row-independence makes the cached row
        # exactly what recomputing it would give.
        self.cached = np.zeros((slots, self.head[0].shape[0]), dtype=np.float32)

    def start(self, slots: np.ndarray, obs: np.ndarray) -> None:
        flat = obs.reshape(len(slots), -1)
        self.previous[slots] = flat
        # integer-valued float64 products and sums: exact, whatever BLAS does
        self.pre_activation[slots] = flat.astype(np.float64) @ self.weight
        self._recompute(slots)

    def _recompute(self, slots: np.ndarray) -> None:
        if slots.size:
            # a power-of-two scale is exact; then float32 rounding and the float32 bias, as the
            # elementwise float32 ops of any library round them
            hidden = (self.pre_activation[slots] * self.scale).astype(np.float32) + self.bias
            with torch.no_grad():
                self.cached[slots] = chunked(self._tail, torch.from_numpy(hidden)).numpy()

    def logits(
        self,
        slots: np.ndarray,
        obs: np.ndarray,
        changed_cells: np.ndarray | None = None,
        by_slot: bool = False,
    ) -> np.ndarray:
        flat = obs.reshape(len(obs), -1)
        rows = slots if by_slot else np.arange(len(slots))
        if changed_cells is None:
            inputs = np.broadcast_to(np.arange(self.inputs), (len(slots), self.inputs))
        else:
            channels = obs.shape[-1]
            inputs = (changed_cells[:, :, None] * channels + np.arange(channels)).reshape(
                len(slots), -1
            )
        count = _apply_changes(
            slots, flat, rows, np.ascontiguousarray(inputs), self.previous, self.weight,
            self.pre_activation, self._moved,
        )  # fmt: skip
        self._recompute(self._moved[:count].copy())
        return self.cached[slots]

    def _tail(self, h: torch.Tensor) -> torch.Tensor:
        h = torch.relu(h)
        for weight, bias in self.hidden:
            h = torch.relu(F.linear(h, weight, bias))
        return F.linear(h, *self.head)


def row_policy(model: ActorCritic, slots: int) -> RowPolicy:
    """The evaluation forward pass for `model` with room for `slots` concurrent episodes."""
    if isinstance(model, MLPActorCritic) and len(model.torso) > 1:
        return IncrementalMLPPolicy(model, slots)
    return ChunkedPolicy(model)
