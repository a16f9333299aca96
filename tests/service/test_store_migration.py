"""The schema version: a store written by the version 1 code (tests/service/data/store_v1, made
by that code; see the README there) migrates at open keeping every row and frame, its
interrupted pairs are computed by the service; a newer store, or one the migration cannot
take, is refused with both versions named and left as it was."""

from __future__ import annotations

import json
import math
import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from service_harness import start_server, wait_job

from omnipolar.service.store import (
    DATABASE_NAME,
    MIGRATIONS,
    SCHEMA_VERSION,
    Store,
    StoreVersionError,
    schema_version,
)

DATA = Path(__file__).resolve().parent / "data"
MANIFEST = json.loads((DATA / "store_v1.json").read_text())
PAIRS = MANIFEST["pairs"]
# The fixture's pairs are 60 manual matches of a synthetic scene at 0.3 px through the paper
# camera (1300 px lens): the motion comes out within ~0.05 deg; 0.3 and 1.5 deg (as in
# test_api's uploads) catch a wrong convention or a pair computed from the wrong request.
ROTATION_TOLERANCE_DEG = 0.3
DIRECTION_TOLERANCE_DEG = 1.5
SERVICE_WATCHDOG_S = 300.0  # a service start and three pairs, on a machine with busy cores


def v1_copy(tmp_path: Path) -> Path:
    folder = tmp_path / "data"
    shutil.copytree(DATA / "store_v1", folder)
    return folder


def rows(folder: Path, table: str) -> dict[str, dict]:
    db = sqlite3.connect(f"file:{folder / DATABASE_NAME}?mode=ro", uri=True)
    db.row_factory = sqlite3.Row
    try:
        return {row["id"]: dict(row) for row in db.execute(f"SELECT * FROM {table}")}
    finally:
        db.close()


def snapshot(folder: Path) -> dict[str, bytes]:
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and p.name != "lock"
    }


def test_the_fixture_is_a_version_1_store():
    # Read from the file's header (user_version: 4 bytes at offset 60), not through SQLite,
    # which would leave -wal and -shm files beside the committed file.
    header = (DATA / "store_v1" / DATABASE_NAME).read_bytes()[:100]
    assert header.startswith(b"SQLite format 3\x00")
    assert int.from_bytes(header[60:64], "big") == 1 == MANIFEST["schema_version"]
    assert SCHEMA_VERSION == 2 and sorted(MIGRATIONS) == [0, 1]


def test_a_v1_store_migrates_keeping_every_row_and_frame(tmp_path):
    folder = v1_copy(tmp_path)
    before = {table: rows(folder, table) for table in ("sessions", "calibrations", "frames")}
    pairs_before = rows(folder, "pairs")
    store = Store(folder)
    try:
        assert store.migrated_from == 1 and schema_version(folder / DATABASE_NAME) == 2
        for table, old in before.items():
            assert rows(folder, table) == old, table  # every row, every column, unchanged
        assert set(rows(folder, "pairs")) == set(pairs_before) == set(PAIRS.values())
        assert store.verify() == []  # frame files present, of their size and hash, decodable
        for frame_id in MANIFEST["frames"]:
            assert store.frame_image(frame_id).shape == (1024, 1024)

        done = store.get_pair(PAIRS["done"])
        assert done["state"] == "done" and done["error"] is None
        assert done["result"] == json.loads(pairs_before[PAIRS["done"]]["result_json"])
        failed = store.get_pair(PAIRS["failed"])
        assert failed["state"] == "failed"
        assert failed["error"] == pairs_before[PAIRS["failed"]]["error"]
        for name in ("done", "failed"):
            job = store.job_of_pair(PAIRS[name])
            assert (job["state"], job["attempts"]) == (name, 1)
        # Never started, killed mid-pair, failed by v1's restart: queued again, nothing lost.
        attempts = {"queued": 0, "running": 1, "interrupted": 1}
        for name, tried in attempts.items():
            pair, job = store.get_pair(PAIRS[name]), store.job_of_pair(PAIRS[name])
            assert (pair["state"], pair["error"], pair["result"]) == ("queued", None, None), name
            assert (job["state"], job["attempts"], job["progress"]) == ("queued", tried, 0.0)
            assert pair["request"] == json.loads(pairs_before[PAIRS[name]]["request_json"])
        queued = [store.get_job(j)["subject_id"] for j in store.queued_jobs()]
        oldest_first = sorted(attempts, key=lambda n: pairs_before[PAIRS[n]]["created_ns"])
        assert queued == [PAIRS[n] for n in oldest_first]
        assert store.recovered["queued_jobs"] == 3
    finally:
        store.close()
    reopened = Store(folder)  # the second open migrates nothing
    assert reopened.migrated_from == 2 and reopened.verify() == []
    reopened.close()


def test_a_fresh_store_has_the_schema_of_a_migrated_one(tmp_path):
    folder = v1_copy(tmp_path)
    Store(folder).close()
    Store(tmp_path / "fresh").close()

    def schema(path: Path) -> set[str]:
        db = sqlite3.connect(path / DATABASE_NAME)
        try:
            return {row[0] for row in db.execute("SELECT sql FROM sqlite_master WHERE sql")}
        finally:
            db.close()

    assert schema(folder) == schema(tmp_path / "fresh")
    assert schema_version(tmp_path / "fresh" / DATABASE_NAME) == SCHEMA_VERSION


def test_a_v1_store_killed_before_writing_its_version_opens_as_v1(tmp_path):
    """v1 created its tables, then set the version: a kill between left version 0."""
    folder = v1_copy(tmp_path)
    db = sqlite3.connect(folder / DATABASE_NAME)
    db.execute("PRAGMA user_version=0")
    db.close()
    store = Store(folder)
    assert store.migrated_from == 0 and store.verify() == []
    assert store.get_pair(PAIRS["done"])["state"] == "done"
    assert store.get_pair(PAIRS["running"])["state"] == "queued"
    store.close()


def test_a_store_opened_by_v1_after_v2_migrates_again_from_its_pairs(tmp_path):
    """Going back to a v1 omnipolar and forward again: v1 ignores the jobs table, marks the
    pairs it finds queued as failed (interrupted) and writes version 1; the next v2 open makes
    the jobs anew from the pairs, so nothing stale survives and nothing is lost."""
    folder = v1_copy(tmp_path)
    Store(folder).close()  # v2 now, three pairs queued
    db = sqlite3.connect(folder / DATABASE_NAME)
    with db:  # what v1's open does to it
        db.execute(
            "UPDATE pairs SET state='failed', error=? WHERE state='queued'",
            ("interrupted: the service stopped while computing this pair",),
        )
        db.execute("PRAGMA user_version=1")
    db.close()
    store = Store(folder)
    try:
        assert store.migrated_from == 1 and store.verify() == []
        for name in ("queued", "running", "interrupted"):
            assert store.get_pair(PAIRS[name])["state"] == "queued", name
            assert store.job_of_pair(PAIRS[name])["state"] == "queued", name
        assert store.get_pair(PAIRS["done"])["state"] == "done"
        assert len(store.queued_jobs()) == 3
    finally:
        store.close()


def test_a_newer_store_is_refused_naming_both_versions_and_left_unchanged(tmp_path):
    folder = v1_copy(tmp_path)
    Store(folder).close()
    db = sqlite3.connect(folder / DATABASE_NAME)
    db.execute(f"PRAGMA user_version={SCHEMA_VERSION + 1}")
    db.close()
    # What recovery would remove if it ran: it must not.
    (folder / "frames" / ".tmp-left-by-a-newer-omnipolar.png").write_bytes(b"partial")
    before = snapshot(folder)
    with pytest.raises(StoreVersionError) as refused:
        Store(folder)
    message = str(refused.value)
    assert (
        f"schema version {SCHEMA_VERSION + 1}, newer than this omnipolar's {SCHEMA_VERSION}"
        in message
    )
    assert "unchanged" in message
    assert snapshot(folder) == before
    Store(folder.parent / "other").close()  # the lock was released with the refusal
    with pytest.raises(StoreVersionError):  # and it is still refused, not half-opened
        Store(folder)


def test_a_migration_that_fails_rolls_back_whole(tmp_path):
    folder = v1_copy(tmp_path)
    db = sqlite3.connect(folder / DATABASE_NAME)
    db.execute(  # a state version 1 never wrote: the migration cannot map it
        "INSERT INTO pairs SELECT ?, session_id, frame_a, frame_b, 'weird', request_json, "
        "NULL, NULL, created_ns, NULL FROM pairs WHERE id=?",
        ("f" * 32, PAIRS["queued"]),
    )
    db.commit()
    db.close()
    pairs_before = rows(folder, "pairs")
    with pytest.raises(StoreVersionError) as refused:
        Store(folder)
    message = str(refused.value)
    assert "from schema version 1 to 2" in message and "'weird'" in message, message
    assert schema_version(folder / DATABASE_NAME) == 1
    assert rows(folder, "pairs") == pairs_before  # 'running' is still 'running', and so on
    db = sqlite3.connect(folder / DATABASE_NAME)
    tables = {row[0] for row in db.execute("SELECT name FROM sqlite_master WHERE type='table'")}
    db.close()
    assert "jobs" not in tables  # no half-made jobs table


@pytest.mark.watchdog(SERVICE_WATCHDOG_S)
def test_the_service_computes_the_pairs_v1_left_unfinished(tmp_path):
    """Opened by the real service: the three re-queued pairs are computed from their stored
    requests and frames (each to the motion its matches were made with), the done pair keeps
    its result and answers conics, the failed one keeps its error."""
    folder = v1_copy(tmp_path)
    server = start_server(folder)
    try:
        with server.client() as client:
            session = client.get(f"/api/sessions/{MANIFEST['session']}").json()
            assert {p["id"] for p in session["pairs"]} == set(PAIRS.values())
            assert [f["id"] for f in session["frames"]] == MANIFEST["frames"]
            for name in ("queued", "running", "interrupted"):
                pair = client.get(f"/api/pairs/{PAIRS[name]}").json()
                job = wait_job(client, pair["job_id"])
                assert job["state"] == "done", (name, job["error"])
                result = client.get(f"/api/pairs/{PAIRS[name]}").json()["result"]
                truth = MANIFEST["motions"][name]
                R, t = np.array(truth["R"]), np.array(truth["t_mm"])
                R_est, t_est = np.array(result["R"]), np.array(result["t"])
                cosine = (np.trace(R_est.T @ R) - 1) / 2
                assert math.degrees(math.acos(min(1.0, cosine))) < ROTATION_TOLERANCE_DEG
                cosine = float(t_est @ t) / np.linalg.norm(t)
                assert math.degrees(math.acos(min(1.0, cosine))) < DIRECTION_TOLERANCE_DEG
                assert result["num_inliers"] >= 50 and result["rig"] is None
            done = client.get(f"/api/pairs/{PAIRS['done']}").json()
            assert done["state"] == "done"
            stored = rows(folder, "pairs")[PAIRS["done"]]["result_json"]
            assert done["result"] == json.loads(stored)
            conic = client.get(
                f"/api/pairs/{PAIRS['done']}/conic", params={"u": 300.0, "v": 420.0}
            ).json()
            C, D = np.array(conic["conic"]), np.array(done["result"]["conics"][0])
            assert min(np.abs(C - D).max(), np.abs(C + D).max()) < 1e-9
            failed = client.get(f"/api/pairs/{PAIRS['failed']}").json()
            assert failed["state"] == "failed" and "at least 8" in failed["error"]
    finally:
        server.stop()
    store = Store(folder)
    assert store.verify() == [] and store.recovered["queued_jobs"] == 0
    assert store.migrated_from == 2
    store.close()
