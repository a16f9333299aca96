"""`omnipolar batch` on a sweep of the simulated bench: on a LocalCluster and on real
`dask scheduler` / `dask worker` processes, one of them killed with a task in hand; both runs
give the same table, and a second run computes only the pairs still missing."""

from __future__ import annotations

import json
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest
from sweep_helpers import (
    SIZE_PX,
    env_with_pythonpath,
    omnipolar,
    start_omnipolar,
    wait_for,
)

from omnipolar.app.batch import TABLE, WORKER_ENV
from omnipolar.app.batch_pairs import select_pairs
from omnipolar.app.batch_store import RUN_COLUMNS, read_pairs
from omnipolar.app.sweep_files import read_sweep

GRID = ["--rail", "0:200:100", "--turntable", "0:30:15"]  # 3 x 3 poses; at 512 px the
# pipeline needs ~100 mm of rail to tell a baseline from a rotation
NEIGHBOUR_PAIRS = 20  # 6 along the rail, 6 along the turntable, 8 diagonal
# The exact sim at 512 px, a baseline of 50 mm or more: rotation within 0.3 deg and the
# direction within 2 deg of the rig's motion (the session test's bounds at 1024 px, the
# direction's loosened for half the resolution).
MAX_ROTATION_ERROR_DEG, MAX_TRANSLATION_ERROR_DEG = 0.3, 2.0
DASK = Path(sys.executable).with_name("dask")


@pytest.fixture(scope="module")
def sweep_folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("batch") / "sweep"
    omnipolar("sweep", "--out", str(out), *GRID, "--size", SIZE_PX, "--quiet")
    return out


def copy_of(sweep: Path, where: Path) -> Path:
    folder = where / "sweep"
    shutil.copytree(sweep, folder, ignore=shutil.ignore_patterns(TABLE + "*", "report*", "*.png.*"))
    return folder


def comparable(folder: Path, pairs: set) -> dict:
    """The table's rows of `pairs`, without what says where and when a pair ran."""
    rows = {}
    for row in read_pairs(folder / TABLE):
        if (row["a"], row["b"]) not in pairs:
            continue
        kept = {k: v for k, v in row.items() if k not in RUN_COLUMNS}
        if kept["residuals_px"] is not None:
            kept["residuals_px"] = kept["residuals_px"].tolist()
        rows[(row["a"], row["b"])] = kept
    return rows


@pytest.fixture(scope="module")
def local_table(sweep_folder, tmp_path_factory):
    """A LocalCluster batch run in two steps: a subset of the pairs, then all of them."""
    folder = copy_of(sweep_folder, tmp_path_factory.mktemp("local"))
    omnipolar("batch", str(folder), "--pairs", "max-baseline-mm=60", "--workers", "2", "--quiet")
    first = {(r["a"], r["b"]): r["finished_unix_s"] for r in read_pairs(folder / TABLE)}
    run = omnipolar("batch", str(folder), "--workers", "2")
    return folder, first, run.stdout


def neighbour_pairs(folder: Path) -> set[tuple[int, int]]:
    sweep = read_sweep(folder)
    return set(select_pairs(sweep.frames(), "neighbours", None, sweep.rig_model))


def test_a_local_batch_writes_one_row_per_pair_and_a_report(local_table):
    folder, first, stdout = local_table
    neighbours = neighbour_pairs(folder)
    assert len(neighbours) == NEIGHBOUR_PAIRS
    every = read_pairs(folder / TABLE)
    assert len(every) == len(neighbours | set(first)) == len({(r["a"], r["b"]) for r in every})
    # The second run computed only the neighbours the first had not: its rows are untouched.
    before = len(neighbours & set(first))
    assert 0 < before < NEIGHBOUR_PAIRS
    assert (
        f"{NEIGHBOUR_PAIRS} pairs, {before} done before, {NEIGHBOUR_PAIRS - before} now" in stdout
    )
    assert {
        (r["a"], r["b"]): r["finished_unix_s"] for r in every if (r["a"], r["b"]) in first
    } == first
    rows = [r for r in every if (r["a"], r["b"]) in neighbours]
    ok = [r for r in rows if r["status"] == "ok"]
    for row in rows:
        assert row["a"] < row["b"]
        if row["status"] != "ok":
            assert row["error"], row  # the pipeline's reason, e.g. no baseline
            continue
        assert row["num_inliers"] >= 50 and row["num_matches"] >= row["num_inliers"]
        assert len(row["residuals_px"]) == row["num_inliers"]
        assert row["median_residual_px"] < 1.0
        assert set(row["timings_ms"]) >= {"read", "features", "robust", "refine", "total"}
        if row["rig_baseline_mm"] >= 50.0:
            assert row["rotation_error_deg"] < MAX_ROTATION_ERROR_DEG, row
            assert row["translation_error_deg"] < MAX_TRANSLATION_ERROR_DEG, row
    # Every pair that moves the rail has a baseline the pipeline can use.
    assert all(r["status"] == "ok" for r in rows if r["rig_baseline_mm"] >= 50.0)
    assert len(ok) >= 14
    summary = json.loads((folder / "report.json").read_text())  # the report covers every row
    assert summary["pairs"] == len(every)
    page = (folder / "report.html").read_text()
    for figure in ("errors_vs_baseline.png", "errors_vs_angle.png", "inliers.png"):
        assert figure in page and (folder / figure).stat().st_size > 5000


def _start(args: list[str], env: dict, log: Path) -> subprocess.Popen:
    return subprocess.Popen(args, env=env, stdout=log.open("w"), stderr=subprocess.STDOUT)


def test_a_cluster_batch_survives_a_killed_worker_and_matches_the_local_table(
    sweep_folder, local_table, tmp_path
):
    from distributed import Client

    folder = copy_of(sweep_folder, tmp_path)
    env = {**env_with_pythonpath(), **WORKER_ENV}
    address_file = tmp_path / "scheduler.json"
    marker = tmp_path / "gate"
    common = ["--nthreads", "1", "--no-dashboard", "--host", "127.0.0.1"]
    processes = []
    try:
        processes.append(
            _start(
                [
                    str(DASK),
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(address_file),
                ],
                env,
                tmp_path / "scheduler.log",
            )
        )
        wait_for(address_file.exists, "the scheduler's address file")
        gated = _start(
            [
                str(DASK),
                "worker",
                "--scheduler-file",
                str(address_file),
                *common,
                "--no-nanny",
                "--preload",
                str(Path(__file__).with_name("batch_worker_gate.py")),
            ],
            {**env, "OMNIPOLAR_GATE_MARKER": str(marker)},
            tmp_path / "gated_worker.log",
        )
        processes.append(gated)
        processes.append(
            _start(
                [str(DASK), "worker", "--scheduler-file", str(address_file), *common],
                env,
                tmp_path / "worker.log",
            )
        )
        with Client(scheduler_file=str(address_file), timeout="60s") as client:
            client.wait_for_workers(2, timeout=300)
            address = client.scheduler.address
        batch = start_omnipolar("batch", str(folder), "--scheduler", address, "--quiet", env=env)
        # The gated worker stops at the start of its second task: kill it there.
        wait_for(marker.exists, "the gated worker holding its second task", process=batch)
        gated.send_signal(signal.SIGKILL)
        out, err = batch.communicate(timeout=600)
        assert batch.returncode == 0, f"{out}\n{err}"
        assert gated.wait(timeout=60) == -signal.SIGKILL
        with Client(scheduler_file=str(address_file), timeout="60s") as client:
            # The batch's plugin sized the surviving worker's OpenCV pool to its one thread.
            pools = client.run(lambda: __import__("omnipolar").feature_threads())
        assert list(pools.values()) == [1]
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()
    held = marker.read_text()  # the task the worker died holding: run again elsewhere
    a, b = (int(v) for v in held.split("-")[2:4])
    rows = read_pairs(folder / TABLE)
    assert len(rows) == NEIGHBOUR_PAIRS == len({(r["a"], r["b"]) for r in rows})
    held_row = next(r for r in rows if (r["a"], r["b"]) == (a, b))
    assert held_row["worker"] and not held_row["worker"].endswith(f":{gated.pid}")
    with sqlite3.connect(folder / TABLE) as db:  # the primary key (a, b) is what forbids twins
        assert db.execute("SELECT COUNT(*) FROM pairs").fetchone()[0] == NEIGHBOUR_PAIRS
    neighbours = neighbour_pairs(folder)
    assert comparable(folder, neighbours) == comparable(local_table[0], neighbours)
    assert os.path.exists(folder / "report.html")


def test_a_task_carrying_the_frames_bytes_gives_the_result_of_one_carrying_paths(sweep_folder):
    from omnipolar.app.batch import batch_tasks
    from omnipolar.app.batch_tasks import pair_task

    sweep = read_sweep(sweep_folder)
    pair = [(0, 5)]  # 100 mm of rail
    by_path = batch_tasks(sweep, pair, {})[0]
    by_bytes = batch_tasks(sweep, pair, {}, send_frames=True)[0]
    assert isinstance(by_path["frame_a"], str) and isinstance(by_bytes["frame_a"]["png"], bytes)
    json.dumps(by_path)  # plain data: nothing native travels
    a, b = pair_task(by_path), pair_task(by_bytes)
    assert a["status"] == b["status"] == "ok"
    for key in ("E", "R", "t", "num_inliers", "residuals_px"):
        assert a[key] == b[key], key
