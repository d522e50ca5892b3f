"""How fast a learner could train on this machine: the matrix-product roofline.

A learner whose time goes to matrix products (the nav LSTM, the driving MLPs) cannot
train faster than the machine multiplies matrices. `flops_of` counts the products' FLOPs
of a piece of work (forward and backward, torch's `FlopCounterMode`), `matmul_rate`
measures this machine's best fp32 product rate, and their quotient bounds the rate a
benchmark can reach: a goal above the bound needs a smaller model or a faster machine,
not a faster trainer. Elementwise work, the env and Python are not counted, so the bound
is optimistic. The rate is that of the products' dtype: a run under bfloat16 autocast is
held to bfloat16's rate (on CPUs with bfloat16 units several times fp32's) for all its
products, including those it runs in float32 (output layers, rollouts in the learner
process, NePO's MINE, CoPO's LCF), which makes that bound more optimistic still.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable

import torch
from torch.utils.flop_counter import FlopCounterMode


def flops_of(work: Callable[[], object]) -> tuple[float, object]:
    """(FLOPs of the matrix products `work()` runs, its result)."""
    with FlopCounterMode(display=False) as counter:
        out = work()
    return float(counter.get_total_flops()), out


def matmul_rate(threads: int = 1, seconds: float = 1.0, size: int = 1024,
                dtype: torch.dtype = torch.float32) -> float:
    """FLOP/s of a (size x size) @ (size x size) product of `dtype` on `threads` torch
    threads, the best of repeated timings over about `seconds` (a shared machine's slow
    moments are not the machine's rate)."""
    if threads < 1 or seconds <= 0 or size < 1:
        raise ValueError("threads, seconds and size must be positive")
    before = torch.get_num_threads()
    torch.set_num_threads(threads)
    try:
        a, b = torch.randn(size, size, dtype=dtype), torch.randn(size, size, dtype=dtype)
        a @ b  # warm-up: thread pool and caches
        best, t_end = float("inf"), time.perf_counter() + seconds
        while time.perf_counter() < t_end:
            t0 = time.perf_counter()
            a @ b
            best = min(best, time.perf_counter() - t0)
    finally:
        torch.set_num_threads(before)
    return 2.0 * size**3 / best


def bound(flops_per_item: float, rate: float, cores: int = 1) -> float:
    """Items (frames, agent-steps) per second at `rate` FLOP/s on each of `cores` cores."""
    if flops_per_item <= 0:
        raise ValueError("flops_per_item must be positive")
    return cores * rate / flops_per_item


def usable_cores() -> int:
    """Cores this process may run on (its affinity mask, not the machine's count)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1
