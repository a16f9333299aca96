"""A batch worker reuses a pair's freed image buffers instead of faulting fresh pages in.

Dask's nanny starts each worker with MALLOC_TRIM_THRESHOLD_=65536, which also pins glibc's mmap
threshold: every large buffer is then a new mapping, and a pair cost 25 % more CPU on a worker
than in a plain loop (bench/batch_scaling.py). The check counts page faults, an event, in a
real LocalCluster worker process with and without the batch's worker plugin.
"""

from __future__ import annotations

import resource

import numpy as np
from distributed import Client, LocalCluster

from omnipolar.app.batch import WORKER_ENV
from omnipolar.app.batch_tasks import OnePairPerThread

BUFFER_BYTES = 8 << 20  # a 1024 x 1024 float64 image: far above the pinned 128 KiB


def page_faults_of_a_second_buffer() -> int:
    """Minor page faults of this thread while it fills a buffer of the size it just freed."""
    np.ones(BUFFER_BYTES, np.uint8)
    before = resource.getrusage(resource.RUSAGE_THREAD).ru_minflt
    np.ones(BUFFER_BYTES, np.uint8)
    return resource.getrusage(resource.RUSAGE_THREAD).ru_minflt - before


def faults_on_a_worker(with_plugin: bool) -> int:
    with (
        LocalCluster(
            n_workers=1,
            threads_per_worker=1,
            processes=True,
            dashboard_address=None,
            env=WORKER_ENV,
        ) as cluster,
        Client(cluster) as client,
    ):
        if with_plugin:
            client.register_plugin(OnePairPerThread())
        return client.submit(page_faults_of_a_second_buffer, pure=False).result(timeout=120)


def test_a_batch_worker_refills_a_freed_buffer_without_new_pages():
    plain = faults_on_a_worker(with_plugin=False)
    kept = faults_on_a_worker(with_plugin=True)
    # Without the plugin the second buffer is a fresh mapping (~500 faults here, in huge pages
    # where the kernel grants them); with it the freed memory comes back.
    assert plain > 100, f"a plain Dask worker refaulted only {plain} pages: the test sees nothing"
    assert kept < 20, f"a batch worker refaulted {kept} pages for a buffer it had just freed"
