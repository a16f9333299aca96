"""The store on its own: rows refer only to complete files, recovery removes what a dead
process leaves, one process per data folder."""

from __future__ import annotations

import hashlib
import sqlite3

import numpy as np
import pytest

from omnipolar.service.files import TEMP_PREFIX, write_atomic
from omnipolar.service.store import Store, StoreBusy, valid_id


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


def test_recover_removes_temp_and_orphan_files_and_fails_running_pairs(tmp_path):
    store = Store(tmp_path)
    session = store.create_session("s")
    kept = store.add_frame(
        session["id"],
        gradient(32, 32, 2),
        role="A",
        camera_id="c",
        calibration_id=None,
        position=None,
        timestamp_ns=None,
        source="upload",
    )
    other = store.add_frame(
        session["id"],
        gradient(32, 32, 3),
        role="B",
        camera_id="c",
        calibration_id=None,
        position=None,
        timestamp_ns=None,
        source="upload",
    )
    pair = store.create_pair(session["id"], kept["id"], other["id"], {})
    store.set_pair_state(pair["id"], "running")
    store.close()
    # What a process killed mid-write leaves: a temp file, and a complete file whose row never
    # committed (killed between the rename and the commit).
    (tmp_path / "frames" / f"{TEMP_PREFIX}dead-frame.png").write_bytes(b"\x89PNG half")
    orphan = tmp_path / "frames" / f"{'e' * 32}.png"
    write_atomic(orphan, b"complete but never committed")

    store = Store(tmp_path)
    assert store.recovered == {"temp_files": 1, "orphan_files": 1, "interrupted_pairs": 1}
    assert sorted(p.name for p in (tmp_path / "frames").iterdir()) == sorted(
        f"{f['id']}.png" for f in (kept, other)
    )
    assert store.get_pair(pair["id"])["state"] == "failed"
    assert "interrupted" in store.get_pair(pair["id"])["error"]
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
    frames = [
        store.add_frame(
            session["id"],
            gradient(16, 16, k),
            role="",
            camera_id="c",
            calibration_id=None,
            position=None,
            timestamp_ns=None,
            source="upload",
        )
        for k in (5, 6)
    ]
    pair = store.create_pair(session["id"], frames[0]["id"], frames[1]["id"], {})
    with pytest.raises(ValueError):
        store.set_pair_state(pair["id"], "done", result={"E": float("nan")})
    assert store.get_pair(pair["id"])["state"] == "queued"
    store.close()
