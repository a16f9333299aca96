"""Timing helpers shared by the benchmarks: interleaved repeats, best-of, one core."""

from __future__ import annotations

import os
import time
from typing import Callable


def pin_to_one_core() -> None:
    """Benchmarks report single-core figures; pin so the scheduler cannot spread the work."""
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})


def time_per_call_s(fn: Callable[[], object], min_time_s: float = 0.2, repeats: int = 5) -> float:
    """Best over `repeats` of the mean time per call, each repeat running >= min_time_s."""
    fn()  # warm up
    calls = 1
    while True:
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        elapsed = time.perf_counter() - start
        if elapsed >= min_time_s / 10:
            break
        calls *= 2
    calls = max(1, int(calls * (min_time_s / 10) / elapsed * 10))
    best = float("inf")
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(calls):
            fn()
        best = min(best, (time.perf_counter() - start) / calls)
    return best
