"""How `omnipolar batch` scales, in one run, on the same sweep's pairs (pairs/s):

    a plain serial Python loop (pair_task on each pair, in this process: OpenCV's pool on every
      core), and the same loop on one core (OpenCV's pool sized to 1, as every worker runs);
    two of those one-core loops at once, in two processes: what this machine gives two busy
      processes without Dask, the ceiling of the workers' scaling;
    batch on a LocalCluster of 1 and of 2 worker processes;
    batch on a `dask scheduler` with 2 separately started `dask worker` processes.

The one-core loops and the LocalClusters run in --rounds rounds, back to back in each, and the
scaling is each round's ratio: the host's speed drifts between minutes. Then where the time
goes: per pair, on the workers (reading the frames, features, robust E, refinement), the CPU of
every process (the pairs', the rest of each worker's, the nannies', the scheduler's, the
client's), the client's SQLite writes, the scheduler's overhead per task measured with empty
tasks of a result's size, and what a 100-node cluster would need (I/O and result bytes per pair).

    .venv/bin/python bench/batch_scaling.py [--rail 0:200:50 --turntable 0:60:15 --size 1024]
"""

from __future__ import annotations

import argparse
import json
import os
import pickle
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from omnipolar.app.batch import (
    DEFAULT_OPTIONS,
    TABLE,
    WORKER_ENV,
    batch_tasks,
    local_cluster,
    run_batch,
)
from omnipolar.app.batch_pairs import select_pairs
from omnipolar.app.batch_tasks import pair_task
from omnipolar.app.sweep import run_sweep
from omnipolar.app.sweep_files import read_sweep
from omnipolar.app.sweep_plan import grid_plan, parse_range

DASK = Path(sys.executable).with_name("dask")
OVERHEAD_TASKS = 400


def sweep_tasks(folder: Path) -> list[dict]:
    sweep = read_sweep(folder)
    pairs = select_pairs(sweep.frames(), "neighbours", None, sweep.rig_model)
    return batch_tasks(sweep, pairs, DEFAULT_OPTIONS)  # the options run_batch uses


def serial(folder: Path) -> dict:
    """The plain loop: every pair in this process, one after the other."""
    tasks = sweep_tasks(folder)
    start = time.perf_counter()
    results = [pair_task(task) for task in tasks]
    wall = time.perf_counter() - start
    return {"pairs": len(tasks), "wall_s": wall, "results": results}


def serial_in_children(folder: Path, env: dict, count: int = 1) -> float:
    """`count` plain loops at once, each in its own process on one core: their pairs/s together
    (with 2, the machine's own ceiling for two busy processes, without Dask)."""
    children = [
        subprocess.Popen(
            [sys.executable, __file__, "--serial-child", str(folder)],
            env={**os.environ, **env},
            stdout=subprocess.PIPE,
            text=True,
        )
        for _ in range(count)
    ]
    answers = []
    for child in children:
        out, _ = child.communicate()
        if child.returncode != 0:
            raise RuntimeError(f"the serial loop's process exited with {child.returncode}")
        answers.append(json.loads(out.strip().splitlines()[-1]))
    return sum(a["pairs"] for a in answers) / max(a["wall_s"] for a in answers)


def cpu_s(pids: list[int]) -> float:
    """The CPU seconds (user + system) the processes ``pids`` have used so far, together."""
    import psutil

    return sum(sum(psutil.Process(pid).cpu_times()[:2]) for pid in pids)


def cluster_processes(address: str) -> dict[str, list[int]]:
    """The worker processes behind ``address`` and their nannies (a LocalCluster's are in this
    process, counted as the client's)."""
    import psutil
    from distributed import Client

    with Client(address) as client:
        workers = sorted(client.run(os.getpid).values())
    nannies = {psutil.Process(pid).ppid() for pid in workers} - {os.getpid()}
    return {"workers": workers, "nannies": sorted(nannies)}


def batch(folder: Path, address: str, processes: dict[str, list[int]]) -> dict:
    """run_batch on the cluster at ``address``, with the CPU every process of it used."""
    from omnipolar.app.batch_store import read_pairs

    (folder / TABLE).unlink(missing_ok=True)
    for extra in ("-wal", "-shm"):
        Path(str(folder / TABLE) + extra).unlink(missing_ok=True)
    load = os.getloadavg()[0]
    before = {name: cpu_s(pids) for name, pids in processes.items()}
    summary = run_batch(folder, "neighbours", scheduler=address, quiet=True, report=False)
    summary["cpu_s"] = {name: cpu_s(pids) - before[name] for name, pids in processes.items()}
    rows = read_pairs(folder / TABLE)
    timings = [r["timings_ms"] for r in rows if r["status"] == "ok"]
    summary["worker_wall_ms"] = statistics.median(t["total"] + t["read"] for t in timings)
    summary["worker_cpu_ms"] = statistics.median(t["cpu"] for t in timings)
    summary["task_cpu_s"] = sum(r["timings_ms"]["cpu"] for r in rows) / 1e3  # refused ones too
    summary["load"] = load
    return summary


def local_batch(folder: Path, workers: int) -> dict:
    """batch's own LocalCluster (its scheduler in this process), reached by its address."""
    start = time.perf_counter()
    with local_cluster(workers) as cluster:
        started_s = time.perf_counter() - start
        address = cluster.scheduler_address
        summary = batch(folder, address, cluster_processes(address))
    summary["startup_s"] += started_s
    return summary


def noop(payload: bytes) -> bytes:
    return payload


class ExternalCluster:
    """`dask scheduler` and `dask worker` processes, started here and stopped on exit."""

    def __init__(self, workers: int, where: Path) -> None:
        self.workers, self.file, self.processes = workers, where / "scheduler.json", []
        self.scheduler_pid = None

    def __enter__(self) -> str:
        from distributed import Client

        env = {**os.environ, **WORKER_ENV, "PYTHONPATH": os.pathsep.join(filter(None, sys.path))}
        quiet = {"stdout": subprocess.DEVNULL, "stderr": subprocess.DEVNULL, "env": env}
        self.processes.append(
            subprocess.Popen(
                [
                    str(DASK),
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(self.file),
                ],
                **quiet,
            )
        )
        self.scheduler_pid = self.processes[0].pid
        deadline = time.monotonic() + 120
        while not self.file.exists() and time.monotonic() < deadline:
            time.sleep(0.1)
        for _ in range(self.workers):
            self.processes.append(
                subprocess.Popen(
                    [
                        str(DASK),
                        "worker",
                        "--scheduler-file",
                        str(self.file),
                        "--nthreads",
                        "1",
                        "--no-dashboard",
                        "--host",
                        "127.0.0.1",
                    ],
                    **quiet,
                )
            )
        with Client(scheduler_file=str(self.file), timeout="60s") as client:
            client.wait_for_workers(self.workers, timeout=300)
            return client.scheduler.address

    def __exit__(self, *exc_info) -> None:
        for process in self.processes:
            process.terminate()
        for process in self.processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()


def task_overhead_ms(address: str, result_bytes: int) -> float:
    """Wall time per empty task carrying a result's bytes, submitted as batch submits."""
    from distributed import Client, as_completed

    payload = b"x" * result_bytes
    with Client(address) as client:
        client.gather(client.map(noop, [payload] * 10, pure=False))  # warm up
        start = time.perf_counter()
        futures = client.map(noop, [payload] * OVERHEAD_TASKS, pure=False)
        for future in as_completed(futures):
            future.result()
        return (time.perf_counter() - start) / OVERHEAD_TASKS * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rail", default="0:200:50")
    parser.add_argument("--turntable", default="0:60:15")
    parser.add_argument("--size", type=int, default=1024)
    parser.add_argument("--rounds", type=int, default=3, help="of the local configurations")
    parser.add_argument("--serial-child", type=Path, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.serial_child:
        from omnipolar import set_feature_threads

        set_feature_threads(1)  # as OnePairPerThread does on a worker: TBB ignores the variable
        answer = serial(args.serial_child)
        print(json.dumps({"pairs": answer["pairs"], "wall_s": answer["wall_s"]}))
        return

    with tempfile.TemporaryDirectory(prefix="batch_scaling_") as tmp:
        folder = Path(tmp) / "sweep"
        plan = grid_plan(parse_range(args.rail, "--rail"), parse_range(args.turntable, "--t"))
        run_sweep(folder, plan, size_px=args.size, quiet=True)
        print(
            f"sweep: {len(plan)} poses at {args.size} px; load average before "
            f"{os.getloadavg()[0]:.1f} on {os.cpu_count()} cores"
        )

        plain = serial(folder)
        pairs = plain["pairs"]
        # The host's speed drifts by tens of per cent within minutes: each round measures every
        # local configuration back to back, and the scaling is each round's ratio.
        rounds, runs = [], {}  # pairs/s of each round; the batches' summaries of the last
        for _ in range(args.rounds):
            one = {
                "serial loop, 1 core": serial_in_children(folder, WORKER_ENV),
                "2 serial loops at once, 1 core each": serial_in_children(folder, WORKER_ENV, 2),
            }
            for workers in (1, 2):
                name = f"LocalCluster, {workers} worker(s)"
                runs[name] = local_batch(folder, workers)
                one[name] = runs[name]["computed"] / runs[name]["compute_s"]
            rounds.append(one)
        external = ExternalCluster(2, Path(tmp))
        with external as address:
            processes = cluster_processes(address)  # the `dask worker`s are the nannies
            processes["scheduler"] = [external.scheduler_pid]
            runs["scheduler + 2 dask workers"] = batch(folder, address, processes)
            overhead = {}
            result_bytes = statistics.median(len(pickle.dumps(r)) for r in plain["results"])
            overhead["result"] = task_overhead_ms(address, int(result_bytes))

        print(f"\n{pairs} pairs (neighbours, diagonals included), pairs/s in each round:")
        print(f"  {'serial loop (OpenCV pool)':<36} {pairs / plain['wall_s']:6.2f}")
        for name in rounds[0]:
            cells = " ".join(f"{one[name]:6.2f}" for one in rounds)
            print(f"  {name:<36} {cells}")
        separate = runs["scheduler + 2 dask workers"]
        external_rate = separate["computed"] / separate["compute_s"]
        print(f"  {'scheduler + 2 dask workers':<36} {external_rate:6.2f}")

        def ratios(top: str, bottom: str) -> str:
            values = [one[top] / one[bottom] for one in rounds]
            each = ", ".join(f"{value:.2f}" for value in values)
            return f"{each} (median {statistics.median(values):.2f})"

        local = ratios("LocalCluster, 2 worker(s)", "LocalCluster, 1 worker(s)")
        print(f"  scaling, 2 local workers / 1: {local}x (goal >= 1.8x)")
        ceiling = ratios("2 serial loops at once, 1 core each", "serial loop, 1 core")
        print(f"  the machine's own, 2 plain loops / 1: {ceiling}x")
        last_one = rounds[-1]["LocalCluster, 1 worker(s)"]
        print(
            f"  scaling, 2 dask workers / 1 local worker of the last round: "
            f"{external_rate / last_one:.2f}x"
        )

        ok = [r for r in plain["results"] if r["status"] == "ok"]
        stages = {}
        for stage in ("read", "features", "robust", "refine", "conics", "total"):
            values = [r["timings_ms"][stage] for r in ok if stage in r["timings_ms"]]
            stages[stage] = statistics.median(values) if values else 0.0
        print("\nwhere the time goes (median per pair, serial loop in this process):")
        for stage, ms in stages.items():
            print(f"  {stage:<10} {ms:8.1f} ms")
        print("  per configuration (of the last round): the client's wall time per pair and its")
        print("  SQLite writes; on the worker, a pair's wall time (read + pipeline) beside its CPU")
        print("  time (the gap is waiting for a core); the load average when the run started:")
        for name, summary in runs.items():
            per_pair_ms = summary["compute_s"] / summary["computed"] * 1e3
            write_ms = summary["write_s"] / summary["computed"] * 1e3
            print(
                f"  {name:<28} client {per_pair_ms:6.1f} ms/pair (writes {write_ms:.2f} ms), "
                f"worker {summary['worker_wall_ms']:6.1f} ms wall / {summary['worker_cpu_ms']:6.1f}"
                f" ms CPU, load {summary['load']:.1f}, start {summary['startup_s']:.1f} s"
            )
        print("  CPU per pair, ms, by process (the pairs' own, the rest of the worker processes,")
        print("  their nannies, the scheduler, this client; LocalCluster's scheduler is in the")
        print("  client), and the cores' time left idle (wall x cores - all of it):")
        cores = os.cpu_count()
        for name, summary in runs.items():
            n = summary["computed"]
            used = summary["cpu_s"]
            parts = {
                "pairs": summary["task_cpu_s"],
                "worker rest": used["workers"] - summary["task_cpu_s"],
                "nannies": used["nannies"],
                "scheduler": used.get("scheduler", 0.0),
                "client": summary["client_cpu_s"],
            }
            idle = summary["compute_s"] * cores - sum(parts.values())
            cells = ", ".join(f"{part} {seconds / n * 1e3:.1f}" for part, seconds in parts.items())
            print(f"  {name:<28} {cells}; idle {idle / n * 1e3:.1f}")
        tasks = sweep_tasks(folder)
        task_bytes = statistics.median(len(pickle.dumps(t)) for t in tasks)
        frames = read_sweep(folder).frames()
        png_bytes = statistics.median(f.png.stat().st_size for f in frames.values())
        print(
            f"  scheduler overhead: {overhead['result']:.2f} ms per empty task carrying "
            f"{result_bytes / 1024:.1f} KiB (the median result) on 2 dask workers"
        )

        print("\na 100-node cluster (per pair):")
        print(
            f"  reads 2 frames: {2 * png_bytes / 1e6:.2f} MB of PNG (from shared storage, or "
            "in the task with --send-frames)"
        )
        print(
            f"  task {task_bytes / 1024:.2f} KiB out, result {result_bytes / 1024:.1f} KiB back "
            "to the client, one SQLite row"
        )
        best_ms = stages["total"] + stages["read"]
        rate_per_core = 1e3 / best_ms
        print(
            f"  one core does {rate_per_core:.1f} pairs/s: 100 nodes x 2 cores need "
            f"{200 * rate_per_core:.0f} pairs/s of scheduling ({1e3 / (200 * rate_per_core):.2f}"
            f" ms per task; measured overhead here {overhead['result']:.2f} ms), "
            f"{200 * rate_per_core * 2 * png_bytes / 1e6:.0f} MB/s of frame reads and "
            f"{200 * rate_per_core * result_bytes / 1e6:.1f} MB/s of results into one client"
        )
        shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    main()
