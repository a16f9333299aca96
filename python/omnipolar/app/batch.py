"""`omnipolar batch DIR`: run the pipeline on every selected pair of a sweep's frames, on Dask.

By default it starts a LocalCluster of --workers processes on this machine (one thread and
one core each); --scheduler tcp://host:8786 sends the pairs to a running cluster instead. Each
task carries the two frames' paths (the workers read them where they run: the folder must be
readable there, or use --send-frames to carry the PNG bytes in the tasks), the camera's
payload and the pipeline options; results stream back as they finish and the client alone
writes them to DIR/pairs.sqlite, one row per pair, committed at once. Pairs already in the
table are skipped, so a batch stopped at any point, or one whose worker died (its pairs are
re-run by the others), loses nothing and computes no pair twice. Then DIR/report.html: the
error against the baseline and the turntable angle, the inlier counts and repeatability.
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import sys
import time
import uuid
from pathlib import Path

import numpy as np

from omnipolar.app.batch_store import TABLE
from omnipolar.app.downscale_option import add_downscale_option
from omnipolar.app.rig_model_option import add_rig_model_argument, rig_model_from

# One core per worker thread: OpenCV's pool (sized by OnePairPerThread, as TBB ignores the
# variable) and OpenBLAS' would otherwise spread each worker over every core, and N workers on N
# cores would fight for them (docs/design.md §11).
WORKER_ENV = {"OPENCV_FOR_THREADS_NUM": "1", "OMP_NUM_THREADS": "1"}
# Dask's periodic chores, for a LocalCluster nobody watches (it has no dashboard). At Dask's
# defaults an idle 2-worker cluster took 49 ms of CPU per second in this process (scheduler and
# nannies) and 40 in each worker, 6 % of two cores, which the pairs lose once every core runs
# one; with these 9 and 3.5. The largest parts: the event loops' health tick (50/s; 1/s still
# warns of a loop blocked for 3 s), the workers' statistical profiler (100 samples/s, for the
# dashboard only), the memory monitors (10/s; the memory limit is then enforced within 1 s).
QUIET_CLUSTER = {
    "distributed.admin.tick.interval": "1s",
    "distributed.worker.profile.enabled": False,
    "distributed.worker.memory.monitor-interval": "1s",
    "distributed.admin.system-monitor.interval": "5s",
}
# The pipeline's options a batch runs with unless told otherwise: features at full resolution,
# since a batch is offline and the rig model's fit needs translations whose errors do not share
# a part across pairs, as the reduced image's do (docs/design.md §11).
DEFAULT_OPTIONS = {"detector": "akaze", "downscale": 1}


def batch_tasks(sweep, pairs, options: dict, send_frames: bool = False) -> list[dict]:
    """The plain-data task of each pair (see omnipolar.app.batch_tasks)."""
    frames = sweep.frames()

    def source(index: int):
        path = frames[index].png.resolve()
        return {"png": path.read_bytes()} if send_frames else str(path)

    return [
        {
            "a": a,
            "b": b,
            "frame_a": source(a),
            "frame_b": source(b),
            "camera": sweep.camera,
            "options": options,
        }
        for a, b in pairs
    ]


def pair_row(result: dict, frames: dict, rig_model) -> dict:
    """The table row of a task's result: the result beside the rig's motion."""
    from omnipolar.metrics import angle_deg, rotation_error_deg

    a, b = result["a"], result["b"]
    rig_R, rig_t = rig_model.motion(frames[a].position, frames[b].position)
    row = dict(result)
    row.update(
        rig_R=rig_R.tolist(),
        rig_t_mm=rig_t.tolist(),
        rig_baseline_mm=float(np.linalg.norm(rig_t)),
        rig_rotation_deg=rotation_error_deg(np.eye(3), rig_R),
        position_a=frames[a].position,
        position_b=frames[b].position,
        pass_a=frames[a].pose.pass_index,
        pass_b=frames[b].pose.pass_index,
        finished_unix_s=time.time(),
    )
    if result["status"] == "ok":
        row["rotation_error_deg"] = rotation_error_deg(np.array(result["R"]), rig_R)
        row["translation_error_deg"] = (
            angle_deg(np.array(result["t"]), rig_t) if np.linalg.norm(rig_t) > 0 else None
        )
    return row


def run_batch(
    folder: Path,
    pairs_rule: str = "neighbours",
    *,
    workers: int = 2,
    scheduler: str | None = None,
    rig_model_path: Path | None = None,
    options: dict | None = None,
    send_frames: bool = False,
    quiet: bool = False,
    report: bool = True,
) -> dict:
    """Compute the pairs not yet in DIR/pairs.sqlite; returns counts (and the report path)."""
    from tqdm import tqdm

    from omnipolar.app.batch_pairs import parse_rule, select_pairs
    from omnipolar.app.batch_store import PairStore
    from omnipolar.app.sweep_files import read_sweep

    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    rule, limit = parse_rule(pairs_rule)
    sweep = read_sweep(folder)
    rig_model = rig_model_from(rig_model_path) or sweep.rig_model
    frames = sweep.frames()
    pairs = select_pairs(frames, rule, limit, rig_model)
    options = {**DEFAULT_OPTIONS, **(options or {})}
    rig_model_text = (
        Path(rig_model_path).read_text(encoding="utf-8") if rig_model_path else sweep.rig_model_toml
    )
    summary = {
        "pairs": len(pairs),
        "already_done": 0,
        "computed": 0,
        "failed": 0,
        "lost": [],
        "startup_s": 0.0,  # starting or reaching the cluster
        "compute_s": 0.0,  # first submission to last result
        "write_s": 0.0,  # the client's SQLite writes, within compute_s
        "client_cpu_s": 0.0,  # this process's CPU within compute_s (a LocalCluster's scheduler too)
    }
    with PairStore(Path(folder) / TABLE) as store:
        # A pair's row depends on the options and the rig model, not on the rule that chose it.
        store.check_settings({"options": options, "rig_model_toml": rig_model_text})
        done = store.done()
        todo = [pair for pair in pairs if pair not in done]
        summary["already_done"] = len(pairs) - len(todo)
        if todo:
            tasks = batch_tasks(sweep, todo, options, send_frames)
            clock = time.perf_counter()
            with (
                _dask_client(workers, scheduler) as client,
                tqdm(
                    total=len(pairs),
                    initial=summary["already_done"],
                    unit="pair",
                    desc="batch",
                    disable=quiet,
                ) as bar,
            ):
                summary["startup_s"] = time.perf_counter() - clock
                clock, cpu = time.perf_counter(), time.process_time()
                for result in _stream_results(client, tasks, summary):
                    written = time.perf_counter()
                    store.insert(pair_row(result, frames, rig_model))
                    summary["write_s"] += time.perf_counter() - written
                    summary["computed"] += 1
                    summary["failed"] += result["status"] != "ok"
                    bar.update(1)
                summary["compute_s"] = time.perf_counter() - clock
                summary["client_cpu_s"] = time.process_time() - cpu
    if report:
        from omnipolar.app.batch_report import write_report

        summary["report"] = str(write_report(Path(folder), sweep))
    if summary["lost"]:
        raise OSError(
            f"{len(summary['lost'])} pairs were lost ({summary['lost'][0][1]}); the "
            f"{summary['computed']} computed are in {Path(folder) / TABLE}: run the batch again "
            "to compute the rest"
        )
    return summary


def _stream_results(client, tasks: list[dict], summary: dict):
    """Submit every task and yield results as they finish; a task that failed on the cluster
    (its workers died too often, or a bug) is counted as lost, not written."""
    from distributed import as_completed

    from omnipolar.app.batch_tasks import OnePairPerThread, pair_task

    client.register_plugin(OnePairPerThread())  # on every worker, and on those that join later
    run = uuid.uuid4().hex[:8]  # keys unique to this run: another client's pairs are not ours
    futures = [
        client.submit(pair_task, task, key=f"omnipolar-pair-{task['a']}-{task['b']}-{run}")
        for task in tasks
    ]
    for future in as_completed(futures):
        try:
            result = future.result()
        except Exception as error:  # KilledWorker, or an exception raised inside the task
            summary["lost"].append(((future.key), f"{type(error).__name__}: {error}"))
            continue
        finally:
            future.release()
        yield result


@contextlib.contextmanager
def local_cluster(workers: int):
    """The LocalCluster a batch starts: ``workers`` processes of one thread, on this machine,
    with Dask's periodic chores made rare (QUIET_CLUSTER) for as long as it lives."""
    import dask
    from distributed import LocalCluster

    # Set in this process's Dask config for the cluster's whole life: its scheduler and nannies
    # read them here, and each nanny hands its copy of the config to its worker at every start,
    # also after a worker's death. Leaving the setting while the cluster lived undid it in the
    # nannies' copies too (seen with Dask 2026.8), so it ends only after the cluster.
    with (
        dask.config.set(QUIET_CLUSTER),
        LocalCluster(
            n_workers=workers,
            threads_per_worker=1,
            processes=True,
            host="127.0.0.1",
            dashboard_address=None,
            silence_logs=logging.CRITICAL,  # not the workers' notes on a slow shutdown
            env=WORKER_ENV,
        ) as cluster,
    ):
        yield cluster


class _dask_client:
    """A Client on a LocalCluster of ``workers`` processes, or on ``scheduler``."""

    def __init__(self, workers: int, scheduler: str | None) -> None:
        self.workers, self.scheduler = workers, scheduler
        self.client = None
        self.owned = contextlib.ExitStack()  # the LocalCluster, when we start one

    def __enter__(self):
        from distributed import Client

        if self.scheduler:
            try:
                self.client = Client(self.scheduler, timeout="30s")
            except (OSError, TimeoutError) as error:
                raise OSError(
                    f"cannot reach the Dask scheduler {self.scheduler}: {error}"
                ) from None
        else:
            self.client = Client(self.owned.enter_context(local_cluster(self.workers)))
        return self.client

    def __exit__(self, *exc_info: object) -> None:
        if self.client is not None:
            self.client.close()
        self.owned.close()


def register(commands: argparse._SubParsersAction) -> None:
    parser = commands.add_parser(
        "batch",
        help="run the pipeline on every selected pair of a sweep, on Dask",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="examples:\n"
        "  omnipolar batch out/sweep                               # neighbours, 2 local workers\n"
        "  omnipolar batch out/sweep --pairs all --workers 4\n"
        "  omnipolar batch out/sweep --pairs max-baseline-mm=200 --scheduler tcp://head:8786",
    )
    parser.add_argument("folder", type=Path, metavar="DIR", help="a folder of omnipolar sweep")
    parser.add_argument(
        "--pairs",
        default="neighbours",
        help="all | neighbours | max-baseline-mm=X (default neighbours)",
    )
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    parser.add_argument(
        "--scheduler", metavar="ADDRESS", default=None, help="a running Dask scheduler instead"
    )
    add_rig_model_argument(parser)
    parser.add_argument(
        "--send-frames",
        action="store_true",
        help="carry the frames' bytes in the tasks (workers without the folder)",
    )
    parser.add_argument(
        "--detector",
        choices=("akaze", "sift"),
        default=DEFAULT_OPTIONS["detector"],
        help="default akaze",
    )
    add_downscale_option(parser, default=DEFAULT_OPTIONS["downscale"])
    parser.add_argument("--quiet", action="store_true", help="no progress bar")

    def run(args: argparse.Namespace) -> int:
        summary = run_batch(
            args.folder,
            args.pairs,
            workers=args.workers,
            scheduler=args.scheduler,
            rig_model_path=args.rig_model,
            options={"detector": args.detector, "downscale": args.downscale},
            send_frames=args.send_frames,
            quiet=args.quiet,
        )
        rate = (
            f" in {summary['compute_s']:.1f} s ({summary['computed'] / summary['compute_s']:.2f} "
            "pairs/s)"
            if summary["computed"]
            else ""
        )
        print(
            f"omnipolar batch: {summary['pairs']} pairs, {summary['already_done']} done before, "
            f"{summary['computed']} now{rate} ({summary['failed']} refused by the pipeline); "
            f"{Path(args.folder) / TABLE}, {summary['report']}",
            file=sys.stderr if args.quiet else sys.stdout,
        )
        return 0

    parser.set_defaults(run=run)
