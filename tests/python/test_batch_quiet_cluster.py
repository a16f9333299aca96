"""The batch's LocalCluster runs Dask's periodic chores rarely (QUIET_CLUSTER) in every process
of it (the scheduler and the nannies in the client's, each worker in its own) and after a
worker's restart: at Dask's defaults they took ~6 % of two cores from the pairs
(bench/batch_scaling.py). Real LocalClusters; each server's periodic callbacks are read where
they run, and the profiler's samples are the observable event."""

from __future__ import annotations

import time

from distributed import Client, LocalCluster

from omnipolar.app.batch import local_cluster

BUSY_S = 1.0  # a task's Python work: ~100 samples at Dask's default 10 ms profiler interval
# Each server's chores and their periods (ms) under QUIET_CLUSTER; a worker has no profiler.
SCHEDULER = {"tick": 1000, "monitor": 5000}
NANNY = WORKER = {**SCHEDULER, "memory_monitor": 1000}


def chores(server) -> dict[str, float]:
    names = ("tick", "monitor", "memory_monitor", "profile")
    return {
        name: callback.callback_time
        for name, callback in server.periodic_callbacks.items()
        if name in names
    }


def busy_python() -> int:
    end, spins = time.perf_counter() + BUSY_S, 0
    while time.perf_counter() < end:
        spins += 1
    return spins


def profile_samples(client: Client) -> int:
    client.submit(busy_python, pure=False).result(timeout=120)
    return client.profile()["count"]


def check_quiet(cluster, client: Client) -> None:
    assert client.run_on_scheduler(lambda dask_scheduler: chores(dask_scheduler)) == SCHEDULER
    assert [chores(nanny) for nanny in cluster.workers.values()] == [NANNY] * 2
    assert list(client.run(lambda dask_worker: chores(dask_worker)).values()) == [WORKER] * 2
    assert profile_samples(client) == 0


def test_a_plain_local_cluster_profiles_its_tasks_and_ticks_often():
    """What the check below tells apart: Dask's default cluster."""
    with (
        LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster,
        Client(cluster) as client,
    ):
        (worker,) = client.run(lambda dask_worker: chores(dask_worker)).values()
        assert worker["tick"] < WORKER["tick"] and "profile" in worker
        assert profile_samples(client) > 0


def test_the_batch_cluster_is_quiet_in_every_process_and_after_a_restart():
    with local_cluster(2) as cluster, Client(cluster) as client:
        check_quiet(cluster, client)
        client.restart(timeout=300)  # as a nanny restarts a worker that died mid-batch
        check_quiet(cluster, client)
