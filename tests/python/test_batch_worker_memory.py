"""A batch worker takes a pair's large buffers from its heap, not from fresh mappings.

Dask's nanny starts each worker with MALLOC_TRIM_THRESHOLD_=65536, which also pins glibc's mmap
threshold at 128 KiB: every large buffer is then a new mapping, faulted in page by page, and a
pair cost 25 % more CPU on a worker than in a plain loop (bench/batch_scaling.py). The check asks
glibc (mallinfo2) how many bytes are mapped while a buffer is held, in a real LocalCluster
worker process with and without the batch's worker plugin. Page faults would show the same but
depend on whether the kernel grants huge pages at that moment.
"""

from __future__ import annotations

import ctypes

from distributed import Client

from omnipolar.app.batch import local_cluster
from omnipolar.app.batch_tasks import OnePairPerThread

BUFFER_BYTES = 8 << 20  # a 1024 x 1024 float64 image: far above the pinned 128 KiB


class _MallInfo2(ctypes.Structure):
    _fields_ = [
        (name, ctypes.c_size_t)
        for name in (
            "arena", "ordblks", "smblks", "hblks", "hblkhd",
            "usmblks", "fsmblks", "uordblks", "fordblks", "keepcost",
        )
    ]  # fmt: skip


def mapped_bytes_of_a_buffer() -> int:
    """The bytes glibc maps anew for a buffer of BUFFER_BYTES, held while it is asked."""
    libc = ctypes.CDLL("libc.so.6")
    libc.malloc.restype, libc.malloc.argtypes = ctypes.c_void_p, [ctypes.c_size_t]
    libc.free.argtypes = [ctypes.c_void_p]
    libc.mallinfo2.restype = _MallInfo2
    libc.free(libc.malloc(BUFFER_BYTES))  # one buffer before, as the previous pair's
    before = libc.mallinfo2().hblkhd
    buffer = libc.malloc(BUFFER_BYTES)
    mapped = libc.mallinfo2().hblkhd - before
    libc.free(buffer)
    return mapped


def mapped_on_a_worker(with_plugin: bool) -> int:
    with local_cluster(1) as cluster, Client(cluster) as client:
        if with_plugin:
            client.register_plugin(OnePairPerThread())
        return client.submit(mapped_bytes_of_a_buffer, pure=False).result(timeout=120)


def test_a_batch_worker_takes_a_buffer_from_its_heap_not_a_new_mapping():
    plain = mapped_on_a_worker(with_plugin=False)
    kept = mapped_on_a_worker(with_plugin=True)
    assert plain >= BUFFER_BYTES, f"a plain Dask worker mapped {plain} bytes: the test sees nothing"
    assert kept == 0, f"a batch worker mapped {kept} bytes anew for a buffer like the one it freed"
