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

Both are used by every backend of a suite, so the same job gives the same rows on each. On top
of them, each MLP episode remembers the logits of the observations it has already seen
(`MEMO_ENTRIES`): row-independence makes a remembered row exactly what recomputing it gives.
"""

from __future__ import annotations

import math
from typing import Protocol

import numba
import numpy as np
import torch
from torch.nn import functional as F

from tscl.rl.networks import ActorCritic, MLPActorCritic

# Rows per float32 forward chunk. Larger chunks are cheaper per row (0.64 us vs 1.08 us per row
# of a 192x192 layer at 256 vs 64 rows, measured here), but the tail of an evaluation has few
# live episodes and pays for the padding: 64 balances the two for the thesis's protocol.
CHUNK_ROWS = 64
# uint8 observations: an input changes by at most 255
_MAX_INPUT = 255
_FLOAT64_EXACT_BITS = 53


def padded_size(count: int, chunk: int = CHUNK_ROWS) -> int:
    """`count` rounded up to whole chunks."""
    return math.ceil(count / chunk) * chunk


def _in_chunks(function, padded: torch.Tensor, chunk: int = CHUNK_ROWS) -> torch.Tensor:
    """`function` applied to `padded` (whole chunks of rows) one chunk of exactly `chunk` rows
    at a time, so the kernel and its summation order never change."""
    return torch.cat([function(padded[s : s + chunk]) for s in range(0, padded.shape[0], chunk)])


def chunked(function, rows: torch.Tensor, chunk: int = CHUNK_ROWS) -> torch.Tensor:
    """`function` applied to `rows` in chunks of exactly `chunk` rows (zero-padded), so that
    each output row depends only on its input row."""
    count = rows.shape[0]
    padded = padded_size(count, chunk)
    if padded != count:
        rows = torch.cat([rows, rows.new_zeros((padded - count, *rows.shape[1:]))])
    return _in_chunks(function, rows, chunk)[:count]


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


# Each slot remembers the logits of up to MEMO_ENTRIES of its observations (a table indexed by
# fingerprint; a new observation takes over its entry): an untrained student turns and steps back and forth, and in the thesis's
# evaluation of one, 65% of the rows whose input changed had an observation their episode had
# already seen (measured: 391,353 rows with a changed input, 186,831 not in a 32-entry memo,
# 137,085 new to their episode).
MEMO_ENTRIES = 32
_FINGERPRINT_STREAMS = 2  # two 64-bit Zobrist fingerprints: 128 bits per observation


@numba.njit(cache=True, nogil=True, inline="always")
def _zobrist(index, value, stream):
    """splitmix64 of (input index, input value, stream): the Zobrist key of one input value.
    A fixed function, so a fingerprint depends on nothing but the observation."""
    z = np.uint64(index) * np.uint64(256) + np.uint64(value)
    z += np.uint64(0x9E3779B97F4A7C15) * (np.uint64(stream) + np.uint64(1))
    z = (z ^ (z >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    z = (z ^ (z >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return z ^ (z >> np.uint64(31))


@numba.njit(cache=True, nogil=True)
def _fingerprints(flat, slots, fingerprint):
    """The full fingerprint of each observation flat[k] into fingerprint[slots[k]]."""
    for k in range(slots.shape[0]):
        for stream in range(fingerprint.shape[1]):
            value = np.uint64(0)
            for index in range(flat.shape[1]):
                value ^= _zobrist(index, flat[k, index], stream)
            fingerprint[slots[k], stream] = value


@numba.njit(cache=True, nogil=True)
def _apply_changes(
    slots, flat, rows, cells, channels, previous, weight, pre_activation, fingerprint, moved
):
    """For each k: the inputs of observation flat[rows[k]] in cells[k] (all inputs if `cells`
    is empty) that differ from slot slots[k]'s previous values add (new - old) * their weight
    rows to its pre-activation and update its fingerprint, one input at a time (an input named
    twice is then seen unchanged the second time). Writes the slots that changed to `moved`;
    returns how many. Exact: integer-valued float64 sums."""
    count = 0
    every_input = cells.shape[0] == 0
    named = previous.shape[1] if every_input else cells.shape[1] * channels
    for k in range(slots.shape[0]):
        slot, row, changed = slots[k], rows[k], False
        for j in range(named):
            index = j if every_input else cells[k, j // channels] * channels + j % channels
            new, old = flat[row, index], previous[slot, index]
            if new != old:
                delta = np.float64(new) - np.float64(old)
                for h in range(weight.shape[1]):
                    pre_activation[slot, h] += delta * weight[index, h]
                for stream in range(fingerprint.shape[1]):
                    fingerprint[slot, stream] ^= _zobrist(index, old, stream) ^ _zobrist(
                        index, new, stream
                    )
                previous[slot, index] = new
                changed = True
        if changed:
            moved[count] = slot
            count += 1
    return count


@numba.njit(cache=True, nogil=True)
def _recall(moved, fingerprint, memo_keys, memo_filled, memo_logits, cached, missing):
    """Slots in `moved` whose fingerprint is in their memo get the remembered logits in
    `cached`; the others are written to `missing`. Returns how many are missing."""
    count = 0
    entries = memo_keys.shape[1]
    for k in range(moved.shape[0]):
        slot = moved[k]
        entry = fingerprint[slot, 0] & np.uint64(entries - 1)
        hit = memo_filled[slot, entry]
        for stream in range(fingerprint.shape[1]):
            hit = hit and memo_keys[slot, entry, stream] == fingerprint[slot, stream]
        if hit:
            cached[slot] = memo_logits[slot, entry]
        else:
            missing[count] = slot
            count += 1
    return count


@numba.njit(cache=True, nogil=True)
def _remember(slots, fingerprint, memo_keys, memo_filled, memo_logits, cached):
    """Each slot's current logits (`cached`) into its memo, under its current fingerprint."""
    entries = memo_keys.shape[1]
    for k in range(slots.shape[0]):
        slot = slots[k]
        entry = fingerprint[slot, 0] & np.uint64(entries - 1)
        memo_filled[slot, entry] = True
        memo_keys[slot, entry] = fingerprint[slot]
        memo_logits[slot, entry] = cached[slot]


@numba.njit(cache=True, nogil=True)
def _hidden_rows(slots, pre_activation, scale, bias, out, padded):
    """The first layer's float32 output for `slots` into out[:len(slots)], zeros up to
    `padded`: a power-of-two scale is exact, then float32 rounding and the float32 bias, as the
    elementwise float32 ops of any library round them."""
    for k in range(slots.shape[0]):
        for h in range(out.shape[1]):
            out[k, h] = np.float32(pre_activation[slots[k], h] * scale) + bias[h]
    out[slots.shape[0] : padded] = 0


@numba.njit(cache=True, nogil=True)
def _rows_to_run(
    slots, flat, rows, cells, channels, previous, weight, pre_activation, fingerprint, moved,
    memo, memo_keys, memo_filled, memo_logits, cached, missing, scale, bias, out,
):  # fmt: skip
    """One batch step's work before the float32 layers, in one call: apply the changed inputs
    (`_apply_changes`), take remembered logits where the memo has them (`_recall`), and write
    the first layer's rows of the slots still to run into `out` (`_hidden_rows`, zero-padded
    to whole chunks). Those slots are missing[:count]; returns count."""
    count = _apply_changes(
        slots, flat, rows, cells, channels, previous, weight, pre_activation, fingerprint, moved
    )
    if memo:
        count = _recall(
            moved[:count], fingerprint, memo_keys, memo_filled, memo_logits, cached, missing
        )
    else:
        missing[:count] = moved[:count]
    padded = -(-count // CHUNK_ROWS) * CHUNK_ROWS
    _hidden_rows(missing[:count], pre_activation, scale, bias, out, padded)
    return count


@numba.njit(cache=True, nogil=True)
def _store_logits(slots, logits, cached, memo, fingerprint, memo_keys, memo_filled, memo_logits):
    """logits[k] becomes slot slots[k]'s current logits (and enters its memo)."""
    for k in range(slots.shape[0]):
        cached[slots[k]] = logits[k]
    if memo:
        _remember(slots, fingerprint, memo_keys, memo_filled, memo_logits, cached)


class IncrementalMLPPolicy:
    """The MLP with an exact fixed-point first layer updated from the changed inputs only, and
    a per-slot memo of the logits of observations the slot has already seen.

    The memo is keyed by a 128-bit Zobrist fingerprint of the whole observation, updated from
    the changed inputs like the pre-activation. A remembered row is exactly what recomputing it
    gives (row-independence), unless two different observations of one episode share all 128
    bits (probability 2**-128 per lookup for the fixed hash); `memo_entries = 0` turns it off.
    """

    def __init__(self, model: MLPActorCritic, slots: int, memo_entries: int = MEMO_ENTRIES):
        layers = model.torso_layers()
        self.activation = model.activation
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
        actions = self.head[0].shape[0]
        self.previous = np.zeros((slots, self.inputs), dtype=np.uint8)
        self.pre_activation = np.zeros((slots, weight.shape[0]), dtype=np.float64)
        self._moved = np.zeros(slots, dtype=np.int64)
        self._missing = np.zeros(slots, dtype=np.int64)
        # Each slot's last logits: a step that changes no input (a turn-less no-op: pickup with
        # nothing in front, forward into a wall) leaves them as they were, so only the slots
        # whose input changed run the network again. Row-independence makes the cached row
        # exactly what recomputing it would give.
        self.cached = np.zeros((slots, actions), dtype=np.float32)
        if memo_entries & (memo_entries - 1):
            raise ValueError(f"memo_entries must be 0 or a power of two, not {memo_entries}")
        self.memo = memo_entries > 0
        entries = max(memo_entries, 1)
        self.fingerprint = np.zeros((slots, _FINGERPRINT_STREAMS if self.memo else 0), np.uint64)
        self.memo_keys = np.zeros((slots, entries, _FINGERPRINT_STREAMS), dtype=np.uint64)
        self.memo_filled = np.zeros((slots, entries), dtype=bool)
        self.memo_logits = np.zeros((slots, entries, actions), dtype=np.float32)
        # the padded float32 input of the layers after the first, reused by every step (a
        # tensor view of the same memory, so no step creates one)
        self._rows = np.zeros((padded_size(slots), weight.shape[0]), dtype=np.float32)
        self._rows_tensor = torch.from_numpy(self._rows)
        self._no_cells = np.zeros((0, 0), dtype=np.int64)

    def start(self, slots: np.ndarray, obs: np.ndarray) -> None:
        flat = obs.reshape(len(slots), -1)
        self.previous[slots] = flat
        # integer-valued float64 products and sums: exact, whatever BLAS does
        self.pre_activation[slots] = flat.astype(np.float64) @ self.weight
        self.memo_filled[slots] = False
        if self.memo:
            _fingerprints(flat, np.asarray(slots, dtype=np.int64), self.fingerprint)
        self._recompute(np.asarray(slots, dtype=np.int64))

    def _recompute(self, slots: np.ndarray) -> None:
        if not slots.size:
            return
        padded = padded_size(slots.size)
        _hidden_rows(slots, self.pre_activation, self.scale, self.bias, self._rows, padded)
        self._run_rows(slots)

    def _run_rows(self, slots: np.ndarray) -> None:
        """The layers after the first on self._rows[:len(slots)] (whole chunks), as the new
        logits of `slots`."""
        padded = padded_size(slots.size)
        with torch.no_grad():
            if padded == CHUNK_ROWS:  # most steps: one chunk, nothing to concatenate
                logits = self._tail(self._rows_tensor[:CHUNK_ROWS])
            else:
                logits = _in_chunks(self._tail, self._rows_tensor[:padded])
        _store_logits(
            slots, logits.numpy(), self.cached, self.memo, self.fingerprint, self.memo_keys,
            self.memo_filled, self.memo_logits,
        )  # fmt: skip

    def logits(
        self,
        slots: np.ndarray,
        obs: np.ndarray,
        changed_cells: np.ndarray | None = None,
        by_slot: bool = False,
    ) -> np.ndarray:
        flat = obs.reshape(len(obs), -1)
        slots = np.asarray(slots, dtype=np.int64)
        rows = slots if by_slot else np.arange(len(slots))
        cells = self._no_cells if changed_cells is None else changed_cells
        count = _rows_to_run(
            slots, flat, rows, np.ascontiguousarray(cells, dtype=np.int64), obs.shape[-1],
            self.previous, self.weight, self.pre_activation, self.fingerprint, self._moved,
            self.memo, self.memo_keys, self.memo_filled, self.memo_logits, self.cached,
            self._missing, self.scale, self.bias, self._rows,
        )  # fmt: skip
        if count:
            self._run_rows(self._missing[:count])
        return self.cached[slots]

    def _tail(self, h: torch.Tensor) -> torch.Tensor:
        h = self.activation(h)
        for weight, bias in self.hidden:
            h = self.activation(F.linear(h, weight, bias))
        return F.linear(h, *self.head)


def row_policy(model: ActorCritic, slots: int, obs_dtype: type = np.uint8) -> RowPolicy:
    """The evaluation forward pass for `model` with room for `slots` concurrent episodes. The
    exact incremental first layer needs integer inputs of at most 255 (uint8 observations);
    float observations (a Gymnasium vector) go through the chunked forward pass."""
    if isinstance(model, MLPActorCritic) and model.torso_layers() and obs_dtype == np.uint8:
        return IncrementalMLPPolicy(model, slots)
    return ChunkedPolicy(model)
