"""Pairs survive a kill -9 of the real service: one computing and one queued when it dies are
both computed after a restart on the same data folder, each once, to the result an
uninterrupted run of the same frames gives.

To kill it while a pair is computing, and not before or after, the first service runs with
the test-only option ``--test-hold-jobs FILE``: every job, once it is computing (and has said
so in its events), waits until FILE exists. The test never creates FILE: it waits for the
"computing" event through the API, then kills. The restarted service runs without the option.
"""

from __future__ import annotations

import signal
import sqlite3

import httpx
import numpy as np
import pytest
from service_harness import follow_job, start_service_process, wait_job

from omnipolar.service.store import Store

# Same frames, same calibration, same fixed RANSAC seed (PipelineOptions.seed): the pipeline
# is deterministic, so the recomputed E equals the uninterrupted run's but for floating-point
# summation order (OpenCV threads); 1e-9 of a unit-norm E is far below the estimate's own
# uncertainty (~1e-4) and far above that order's effect.
E_TOLERANCE = 1e-9
CONIC_TOLERANCE = 1e-9
POINTS = [[300.0, 420.0], [700.0, 650.0]]
# Two service starts (each opens and homes the lab) and four pairs: a few seconds when the
# machine is idle; the bound is for a machine whose cores are all taken by other work.
RESTART_WATCHDOG_S = 600.0


def _capture_pair_frames(client) -> tuple[str, str, str]:
    session = client.post("/api/sessions", json={"name": "restart"}).json()["id"]
    frames = []
    for rail_mm, turntable_deg in ((0.0, 0.0), (120.0, 20.0)):
        moved = client.post(
            "/api/rig/move", json={"rail_mm": rail_mm, "turntable_deg": turntable_deg}
        )
        assert moved.status_code == 200, moved.text
        frame = client.post(f"/api/sessions/{session}/capture", json={"role": "AB"[len(frames)]})
        assert frame.status_code == 201, frame.text
        frames.append(frame.json()["id"])
    return session, frames[0], frames[1]


def _submit(client, session: str, frame_a: str, frame_b: str) -> dict:
    created = client.post(
        f"/api/sessions/{session}/pairs",
        json={"frame_a": frame_a, "frame_b": frame_b, "points": POINTS},
    )
    assert created.status_code == 202, created.text
    return created.json()


def _job_rows(data_dir) -> dict[str, dict]:
    db = sqlite3.connect(f"file:{data_dir / 'omnipolar.sqlite3'}?mode=ro", uri=True)
    db.row_factory = sqlite3.Row
    try:
        return {row["id"]: dict(row) for row in db.execute("SELECT * FROM jobs")}
    finally:
        db.close()


def _same_up_to_sign(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(min(np.abs(a - b).max(), np.abs(a + b).max()))


@pytest.mark.watchdog(RESTART_WATCHDOG_S)
def test_pairs_computing_and_queued_at_a_kill_9_are_computed_once_after_restart(tmp_path):
    data = tmp_path / "data"
    release = tmp_path / "release-held-jobs"  # never created: the held job dies computing
    process, url = start_service_process(data, "--test-hold-jobs", str(release))

    with httpx.Client(base_url=url, timeout=30.0) as client:
        session, frame_a, frame_b = _capture_pair_frames(client)
        computing = _submit(client, session, frame_a, frame_b)
        queued = _submit(client, session, frame_a, frame_b)  # one worker: it waits its turn
        event = follow_job(client, computing["job"]["id"], ("computing",))
        assert event["attempts"] == 1
        assert client.get(f"/api/jobs/{queued['job']['id']}").json()["state"] == "queued"
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)

    # What the kill left in the store: one job computing (attempt 1), one queued.
    jobs = _job_rows(data)
    assert jobs[computing["job"]["id"]]["state"] == "computing"
    assert jobs[computing["job"]["id"]]["attempts"] == 1
    assert jobs[queued["job"]["id"]]["state"] == "queued"
    assert jobs[queued["job"]["id"]]["attempts"] == 0

    process, url = start_service_process(data)  # no hold this time
    try:
        with httpx.Client(base_url=url, timeout=30.0) as client:
            # Followed through the same job ids and their events, across the restart.
            resumed = wait_job(client, computing["job"]["id"])
            assert resumed["state"] == "done", resumed["error"]
            assert resumed["attempts"] == 2  # the killed attempt, then this one
            waited = wait_job(client, queued["job"]["id"])
            assert waited["state"] == "done", waited["error"]
            assert waited["attempts"] == 1

            uninterrupted = _submit(client, session, frame_a, frame_b)
            fresh = wait_job(client, uninterrupted["job"]["id"])
            assert fresh["state"] == "done" and fresh["attempts"] == 1, fresh["error"]

            reference = client.get(f"/api/pairs/{uninterrupted['pair']['id']}").json()["result"]
            for created in (computing, queued):
                pair = client.get(f"/api/pairs/{created['pair']['id']}").json()
                assert pair["state"] == "done" and pair["job_id"] == created["job"]["id"]
                result = pair["result"]
                assert _same_up_to_sign(result["E"], reference["E"]) < E_TOLERANCE
                assert result["inliers"] == reference["inliers"]
                assert result["num_inliers"] == reference["num_inliers"] > 50
                for conic, expected in zip(result["conics"], reference["conics"]):
                    assert _same_up_to_sign(conic, expected) < CONIC_TOLERANCE
                assert result["rig"]["rotation_error_deg"] == reference["rig"]["rotation_error_deg"]
            # Each pair once: no pair or job was added by the restart.
            pairs = client.get(f"/api/sessions/{session}").json()["pairs"]
            assert sorted(p["id"] for p in pairs) == sorted(
                c["pair"]["id"] for c in (computing, queued, uninterrupted)
            )
            assert {p["state"] for p in pairs} == {"done"}
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=30)
    assert len(_job_rows(data)) == 3
    store = Store(data)
    assert store.verify() == [] and store.recovered["queued_jobs"] == 0
    store.close()
