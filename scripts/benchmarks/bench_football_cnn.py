"""The football student's CNN on CPU: where one evaluation chunk's time goes, and what keeps
its outputs bit for bit while costing less.

The evaluation runs the network on chunks of exactly 64 rows (tscl/rl/eval_policy.py), one
thread per process. For one such chunk of random Super Mini Map frames this script profiles
the current forward pass by layer kind (torch.profiler), then times variants side by side in
alternating rounds and compares each one's logits and values with the current ones, bit for
bit (a variant that changes a bit would change a job's rows, so it is reported, not adopted):

- before: the forward pass before this benchmark's changes (the SAME pool through an
  explicitly padded copy of each feature map, the frames scaled into a second copy);
- current: the network as tscl runs it (channels first after the frames' permute);
- channels_last: the convolutions' input and weights in channels-last memory format;
- inference_mode: torch.inference_mode instead of no_grad;
- two threads: torch.set_num_threads(2) (an evaluation process has one core);
- compiled: torch.compile of the features (inductor), where the machine can compile.

    .venv/bin/python scripts/benchmarks/bench_football_cnn.py [--rounds 7] [--no-compile]
"""

from __future__ import annotations

import argparse
import contextlib
import math
import time

import torch

from tscl.envs.football.spaces import FRAME_SHAPE, FRAME_SIZE, NUM_ACTIONS, OBS_SIZE
from tscl.foundation.seeding import torch_generator
from tscl.rl.networks import GFootballCNNActorCritic, _same_max_pool

CHUNK = 64


def football_network() -> GFootballCNNActorCritic:
    """The football student's network with fixed weights (the same for every call)."""
    extra = OBS_SIZE - FRAME_SIZE  # the previous action's one-hot
    return GFootballCNNActorCritic(FRAME_SHAPE, extra, NUM_ACTIONS, torch_generator(0, "bench"))


def padded_max_pool(x: torch.Tensor) -> torch.Tensor:
    """SAME max pooling by padding with -inf explicitly (tscl before this benchmark)."""
    pads = []
    for size in (x.shape[3], x.shape[2]):
        total = max((math.ceil(size / 2) - 1) * 2 + 3 - size, 0)
        pads += [total // 2, total - total // 2]
    return torch.nn.functional.max_pool2d(torch.nn.functional.pad(x, pads, value=-math.inf), 3, 2)


def variant_network(
    pool, scale_in_place: bool = True, channels_last: bool = False
) -> GFootballCNNActorCritic:
    """The football network (same weights) with its features computed another way: `pool`
    as the SAME max pool, the frames scaled into a second copy (scale_in_place False, as
    before this benchmark), the convolutions in channels-last memory format."""
    network = football_network()
    if channels_last:
        network = network.to(memory_format=torch.channels_last)

    def features(batch: torch.Tensor) -> torch.Tensor:
        frames = batch[:, : network.frame_size].reshape(-1, *network.frame_shape)
        x = frames.permute(0, 3, 1, 2).float()
        if channels_last:
            x = x.contiguous(memory_format=torch.channels_last)
        x = x.div_(255.0) if scale_in_place else x / 255.0
        for stage in network.stages:
            x = stage["blocks"](pool(stage["conv"](x)))
        x = torch.relu(x).flatten(1)
        extra = batch[:, network.frame_size :].float()
        return torch.relu(network.dense(torch.cat([x, extra], dim=1)))

    network.features = features  # type: ignore[method-assign]
    return network


def timed(function, inputs, threads: int = 1, mode=torch.no_grad) -> float:
    """Seconds of one call after a warm-up call, on `threads` threads under `mode`."""
    torch.set_num_threads(threads)
    with mode():
        function(inputs)
        start = time.perf_counter()
        function(inputs)
        elapsed = time.perf_counter() - start
    torch.set_num_threads(1)
    return elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--no-compile", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    model = football_network()
    generator = torch.Generator().manual_seed(0)
    obs = torch.randint(0, 256, (CHUNK, OBS_SIZE), generator=generator, dtype=torch.uint8)
    with torch.no_grad():
        reference = model(obs)

    from torch.profiler import ProfilerActivity, profile

    with torch.no_grad(), profile(activities=[ProfilerActivity.CPU]) as profiled:
        model(obs)
    print(f"profile of one {CHUNK}-row chunk, one thread (self CPU time by operator):")
    print(profiled.key_averages().table(sort_by="self_cpu_time_total", row_limit=8))

    before = variant_network(padded_max_pool, scale_in_place=False)
    last = variant_network(_same_max_pool, channels_last=True)
    variants = {
        "before": (before, 1, torch.no_grad),
        "current": (model, 1, torch.no_grad),
        "channels_last": (last, 1, torch.no_grad),
        "inference_mode": (model, 1, torch.inference_mode),
        "two threads": (model, 2, torch.no_grad),
    }
    if not args.no_compile:
        try:
            compiled = torch.compile(model)
            with torch.no_grad():
                compiled(obs)
            variants["compiled"] = (compiled, 1, torch.no_grad)
        except Exception as error:  # no compiler on the machine, or an unsupported op
            print(f"compiled: not available here ({type(error).__name__}: {str(error)[:120]})")
    times: dict[str, list[float]] = {name: [] for name in variants}
    for _ in range(args.rounds):  # alternate, so that the machine's noise falls on all alike
        for name, (network, threads, mode) in variants.items():
            times[name].append(timed(network, obs, threads, mode))
    base = min(times["current"])
    print(f"{'variant':16} {'ms per chunk':>13} {'vs current':>11}  identical outputs")
    for name, (network, threads, mode) in variants.items():
        torch.set_num_threads(threads)
        with mode():
            logits, value = network(obs)
        torch.set_num_threads(1)
        same = torch.equal(logits, reference[0]) and torch.equal(value, reference[1])
        best = min(times[name])
        print(f"{name:16} {best * 1e3:>13.1f} {best / base:>11.2f}  {'yes' if same else 'no'}")


if __name__ == "__main__":
    with contextlib.suppress(KeyboardInterrupt):
        main()
