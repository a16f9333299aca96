"""Let glibc keep a pair's freed image buffers for the next pair, in a process that runs the
pipeline: a batch worker (OnePairPerThread) and the command line.

glibc hands a freed buffer above its mmap threshold back to the system, and trims the heap's
top above its trim threshold; the next pair's buffers are then faulted in again page by page.
Dask's nanny starts workers with MALLOC_TRIM_THRESHOLD_=65536, which also pins the mmap
threshold at 128 KiB: a pair cost 25 % more CPU on a worker than in a plain loop. A plain
process at full resolution on one core still faulted 16 000-21 000 pages per pair, and took
13-15 % more CPU than with the thresholds set (at the session's image reduced 2 x 2, none).
"""

from __future__ import annotations

import ctypes

# glibc's mallopt parameters (malloc.h) and the ceiling of its own dynamic mmap threshold on a
# 64-bit machine, with the trim threshold it pairs with it (twice that).
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
_MMAP_THRESHOLD_BYTES = 32 << 20


def keep_image_buffers() -> bool:
    """glibc's dynamic mmap and trim thresholds at their ceiling (a process keeps at most about
    64 MiB more than it did); False where libc is not glibc."""
    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    mallopt.argtypes, mallopt.restype = [ctypes.c_int, ctypes.c_int], ctypes.c_int
    return bool(
        mallopt(_M_MMAP_THRESHOLD, _MMAP_THRESHOLD_BYTES)
        and mallopt(_M_TRIM_THRESHOLD, 2 * _MMAP_THRESHOLD_BYTES)
    )
