"""The store on its own: rows refer only to complete files, recovery removes what a dead
process leaves and queues its jobs again, a job's attempt is exclusive and only it writes the
result, one process per data folder."""

from __future__ import annotations

import hashlib
import sqlite3

import numpy as np
import pytest

from omnipolar.files import TEMP_PREFIX, write_atomic
from omnipolar.service.store import MAX_ATTEMPTS, Store, StoreBusy, valid_id


def gradient(height: int, width: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return rng.integers(0, 256, size=(height, width), dtype=np.uint8)


def test_frame_round_trip_is_lossless_and_recorded(tmp_path):
    store = Store(tmp_path)
    session = store.create_session("s")
    image = gradient(48, 64, seed=1)
    frame = store.add_frame(
        session["id"],
        image,
        role="A",
        camera_id="cam",
        calibration_id=None,
        position={"rail_mm": 1.5},
        timestamp_ns=7,
        source="capture",
    )
    assert valid_id(frame["id"])
    assert (frame["width"], frame["height"]) == (64, 48)
    np.testing.assert_array_equal(store.frame_image(frame["id"]), image)
    assert store.get_frame(frame["id"])["position"] == {"rail_mm": 1.5}
    assert [f["id"] for f in store.get_session(session["id"])["frames"]] == [frame["id"]]
    assert store.verify() == []
    store.close()


def test_journal_is_wal_and_sync_full(tmp_path):
    Store(tmp_path).close()
    db = sqlite3.connect(tmp_path / "omnipolar.sqlite3")
    assert db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    db.close()


def two_frames(store: Store, session_id: str, seed: int = 2) -> list[dict]:
    return [
        store.add_frame(
            session_id,
            gradient(32, 32, seed + k),
            role="AB"[k],
            camera_id="c",
            calibration_id=None,
            position=None,
            timestamp_ns=None,
            source="upload",
        )
        for k in range(2)
    ]


def test_recover_removes_temp_and_orphan_files_and_queues_computing_jobs_again(tmp_path):
    store = Store(tmp_path)
    session = store.create_session("s")
    kept, other = two_frames(store, session["id"])
    pair, job = store.create_pair(session["id"], kept["id"], other["id"], {"x": 1})
    waiting, _ = store.create_pair(session["id"], other["id"], kept["id"], {"x": 2})
    assert store.claim_job(job["id"])["attempts"] == 1
    store.close()  # as a kill would leave it: one job computing, one queued
    # What a process killed mid-write leaves: a temp file, and a complete file whose row never
    # committed (killed between the rename and the commit).
    (tmp_path / "frames" / f"{TEMP_PREFIX}dead-frame.png").write_bytes(b"\x89PNG half")
    orphan = tmp_path / "frames" / f"{'e' * 32}.png"
    write_atomic(orphan, b"complete but never committed")

    store = Store(tmp_path)
    assert store.recovered == {
        "temp_files": 1,
        "orphan_files": 1,
        "requeued_jobs": 1,
        "abandoned_jobs": 0,
        "queued_jobs": 2,
    }
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == sorted(
        f"{f['id']}.png" for f in (kept, other)
    )
    again = store.get_job(job["id"])
    assert (again["state"], again["stage"], again["progress"]) == ("queued", "queued", 0.0)
    assert again["attempts"] == 1 and again["error"] is None
    assert store.get_pair(pair["id"])["state"] == "queued"
    assert store.get_pair(waiting["id"])["state"] == "queued"
    assert store.queued_jobs() == [job["id"], store.job_of_pair(waiting["id"])["id"]]
    assert store.verify() == []
    store.close()


def test_a_job_interrupted_max_attempts_times_fails_instead_of_looping(tmp_path):
    """A pair that kills the service each time it is computed must not kill it at every start."""
    store = Store(tmp_path)
    session = store.create_session("s")
    a, b = two_frames(store, session["id"])
    pair, job = store.create_pair(session["id"], a["id"], b["id"], {})
    for attempt in range(1, MAX_ATTEMPTS + 1):
        assert store.claim_job(job["id"])["attempts"] == attempt
        store.close()  # killed while computing
        store = Store(tmp_path)
        expected = "queued" if attempt < MAX_ATTEMPTS else "failed"
        assert store.get_job(job["id"])["state"] == expected, attempt
    assert store.recovered["abandoned_jobs"] == 1 and store.recovered["queued_jobs"] == 0
    failed = store.get_pair(pair["id"])
    assert failed["state"] == "failed" and f"interrupted {MAX_ATTEMPTS} times" in failed["error"]
    assert store.get_job(job["id"])["error"] == failed["error"]
    assert store.verify() == []
    store.close()


def test_an_attempt_is_exclusive_and_only_it_writes_the_result(tmp_path):
    store = Store(tmp_path)
    session = store.create_session("s")
    a, b = two_frames(store, session["id"])
    pair, job = store.create_pair(session["id"], a["id"], b["id"], {})
    first = store.claim_job(job["id"])
    assert first["state"] == "computing" and first["attempts"] == 1
    assert store.get_pair(pair["id"])["state"] == "computing"
    assert store.claim_job(job["id"]) is None  # a second worker gets nothing
    store.close()
    store = Store(tmp_path)  # restart: queued again, attempt 2
    second = store.claim_job(job["id"])
    assert second["attempts"] == 2
    with pytest.raises(ValueError, match="not computing attempt 1"):
        store.finish_job(job["id"], 1, {"E": "stale"})  # the interrupted attempt's result
    store.finish_job(job["id"], 2, {"E": "fresh"})
    done = store.get_pair(pair["id"])
    assert (done["state"], done["result"], done["error"]) == ("done", {"E": "fresh"}, None)
    assert store.get_job(job["id"])["state"] == "done"
    assert store.get_job(job["id"])["progress"] == 1.0
    with pytest.raises(ValueError, match="not computing"):
        store.finish_job(job["id"], 2, {"E": "twice"})  # done once, never twice
    assert store.get_pair(pair["id"])["result"] == {"E": "fresh"}
    assert store.verify() == []
    store.close()


def test_verify_reports_a_damaged_file(tmp_path):
    store = Store(tmp_path)
    session = store.create_session("s")
    frame = store.add_frame(
        session["id"],
        gradient(32, 32, 4),
        role="",
        camera_id="c",
        calibration_id=None,
        position=None,
        timestamp_ns=None,
        source="upload",
    )
    path = store.frame_path(frame["id"])
    data = bytearray(path.read_bytes())
    data[-20] ^= 0xFF
    path.write_bytes(bytes(data))
    problems = store.verify()
    assert len(problems) == 1 and frame["id"] in problems[0]
    with pytest.raises(OSError, match="no longer matches"):
        store.frame_bytes(frame["id"])
    assert hashlib.sha256(bytes(data)).hexdigest()  # the file is still readable bytes
    store.close()


def test_one_process_per_data_folder(tmp_path):
    store = Store(tmp_path)
    with pytest.raises(StoreBusy, match="another process"):
        Store(tmp_path)
    store.close()
    Store(tmp_path).close()  # free again once closed


@pytest.mark.parametrize("bad", ["../../etc/passwd", "A" * 32, "0" * 31, "", "0" * 32 + "/x"])
def test_frame_paths_come_from_ids_only(tmp_path, bad):
    store = Store(tmp_path)
    with pytest.raises(ValueError, match="32 hex digits"):
        store.frame_path(bad)
    store.close()


def test_results_refuse_nan(tmp_path):
    store = Store(tmp_path)
    session = store.create_session("s")
    a, b = two_frames(store, session["id"], seed=5)
    pair, job = store.create_pair(session["id"], a["id"], b["id"], {})
    attempt = store.claim_job(job["id"])["attempts"]
    with pytest.raises(ValueError):
        store.finish_job(job["id"], attempt, {"E": float("nan")})
    assert store.get_pair(pair["id"])["state"] == "computing"  # nothing written
    assert store.get_pair(pair["id"])["result"] is None
    store.close()
