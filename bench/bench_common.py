"""Timing helpers shared by the benchmarks: interleaved repeats, best-of, one core."""

from __future__ import annotations

import math
import os
import time
from typing import Callable

import numpy as np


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


def bench_motion() -> tuple[np.ndarray, np.ndarray]:
    """The benchmarks' two-view motion, X2 = R (X1 - t): 20 deg about z, a 300 mm baseline."""
    angle = math.radians(20.0)
    R = np.array(
        [[math.cos(angle), math.sin(angle), 0], [-math.sin(angle), math.cos(angle), 0], [0, 0, 1.0]]
    )
    return R, np.array([300.0, 50.0, 20.0])
