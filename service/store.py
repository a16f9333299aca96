"""The service's record: a SQLite database (WAL, full sync) and frame files under a data folder.

Invariant: a database row refers only to a complete file. A frame is written as a file first
(``files.write_atomic``: temp + fsync + rename) and its row is committed after, with the
file's size and SHA-256; results live inside the database, so a transaction covers them.
A process killed at any moment therefore loses at most the frame or result it had not yet
committed, and ``recover()`` (run when the store opens) removes what such a death leaves:
temporary files, frame files whose row never committed, pairs that were still computing.
One process owns a data folder at a time (an exclusive lock on ``lock``).

Ids are 32 lowercase hex digits made here; file names are made from ids only, so nothing a
client sends becomes part of a path.
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import re
import sqlite3
import threading
import time
import uuid
from pathlib import Path

import numpy as np

from . import files, images

ID_PATTERN = r"^[0-9a-f]{32}$"
_ID = re.compile(ID_PATTERN)
SCHEMA_VERSION = 1

_SCHEMA = """
CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, created_ns INTEGER NOT NULL);
CREATE TABLE IF NOT EXISTS calibrations (
    id TEXT PRIMARY KEY, camera_id TEXT NOT NULL, model_json TEXT NOT NULL,
    source TEXT NOT NULL, created_ns INTEGER NOT NULL);
CREATE INDEX IF NOT EXISTS calibrations_by_camera ON calibrations (camera_id, created_ns);
CREATE TABLE IF NOT EXISTS frames (
    id TEXT PRIMARY KEY, session_id TEXT NOT NULL REFERENCES sessions (id),
    role TEXT NOT NULL, camera_id TEXT NOT NULL,
    calibration_id TEXT REFERENCES calibrations (id),
    width INTEGER NOT NULL, height INTEGER NOT NULL,
    file_bytes INTEGER NOT NULL, sha256 TEXT NOT NULL,
    position_json TEXT, timestamp_ns INTEGER, source TEXT NOT NULL,
    created_ns INTEGER NOT NULL);
CREATE INDEX IF NOT EXISTS frames_by_session ON frames (session_id, created_ns);
CREATE TABLE IF NOT EXISTS pairs (
    id TEXT PRIMARY KEY, session_id TEXT NOT NULL REFERENCES sessions (id),
    frame_a TEXT NOT NULL REFERENCES frames (id), frame_b TEXT NOT NULL REFERENCES frames (id),
    state TEXT NOT NULL, request_json TEXT NOT NULL, result_json TEXT, error TEXT,
    created_ns INTEGER NOT NULL, finished_ns INTEGER);
CREATE INDEX IF NOT EXISTS pairs_by_session ON pairs (session_id, created_ns);
"""

PAIR_STATES = ("queued", "running", "done", "failed")


class StoreBusy(RuntimeError):
    """Another process owns this data folder."""


def new_id() -> str:
    return uuid.uuid4().hex


def valid_id(text: str) -> bool:
    return isinstance(text, str) and bool(_ID.match(text))


class Store:
    """Sessions, frames, calibrations and pairs of one data folder (thread-safe)."""

    def __init__(self, data_dir: Path) -> None:
        self.data_dir = Path(data_dir)
        self.frames_dir = self.data_dir / "frames"
        self.frames_dir.mkdir(parents=True, exist_ok=True)
        self._lock_file = open(self.data_dir / "lock", "a+")  # noqa: SIM115 (held while open)
        try:
            fcntl.flock(self._lock_file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            self._lock_file.close()
            raise StoreBusy(f"another process is using the data folder {self.data_dir}") from None
        self._lock = threading.RLock()
        self._db = sqlite3.connect(
            self.data_dir / "omnipolar.sqlite3",
            check_same_thread=False,
            isolation_level=None,
            timeout=10.0,
        )
        self._db.row_factory = sqlite3.Row
        self._db.execute("PRAGMA journal_mode=WAL")
        self._db.execute("PRAGMA synchronous=FULL")  # a commit survives a power cut too
        self._db.execute("PRAGMA foreign_keys=ON")
        self._db.executescript(_SCHEMA)
        self._db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")
        self.recovered = self.recover()

    # --- lifetime ------------------------------------------------------------------------

    def close(self) -> None:
        with self._lock:
            if self._db is not None:
                self._db.close()
                self._db = None
            if not self._lock_file.closed:
                self._lock_file.close()

    def _transaction(self):
        store = self

        class _Tx:
            def __enter__(self):
                store._lock.acquire()
                store._db.execute("BEGIN IMMEDIATE")
                return store._db

            def __exit__(self, kind, value, trace):
                try:
                    store._db.execute("COMMIT" if kind is None else "ROLLBACK")
                finally:
                    store._lock.release()
                return False

        return _Tx()

    def _query(self, sql: str, args: tuple = ()) -> list[sqlite3.Row]:
        with self._lock:
            return self._db.execute(sql, args).fetchall()

    # --- recovery ------------------------------------------------------------------------

    def recover(self) -> dict:
        """Remove what a killed process left: temp files, frame files without a committed row,
        pairs that were queued or running. Returns the counts."""
        with self._lock:
            known = {row["id"] for row in self._db.execute("SELECT id FROM frames")}
            temps = orphans = 0
            for path in self.frames_dir.iterdir():
                if files.is_temp(path):
                    path.unlink(missing_ok=True)
                    temps += 1
                elif path.suffix == ".png" and path.stem not in known:
                    path.unlink(missing_ok=True)
                    orphans += 1
            with self._transaction() as db:
                interrupted = db.execute(
                    "UPDATE pairs SET state='failed', error='interrupted: the service stopped "
                    "while computing this pair', finished_ns=? WHERE state IN "
                    "('queued','running')",
                    (time.time_ns(),),
                ).rowcount
            if temps or orphans:
                files.fsync_dir(self.frames_dir)
            return {"temp_files": temps, "orphan_files": orphans, "interrupted_pairs": interrupted}

    def verify(self) -> list[str]:
        """Every problem found: SQLite's integrity check, and each frame row's file present,
        of the recorded size and hash, and decodable to the recorded shape. [] when sound."""
        problems = []
        with self._lock:
            check = self._db.execute("PRAGMA integrity_check").fetchone()[0]
            rows = self._db.execute("SELECT * FROM frames").fetchall()
            results = self._db.execute(
                "SELECT id, result_json FROM pairs WHERE state='done'"
            ).fetchall()
        if check != "ok":
            problems.append(f"sqlite integrity_check: {check}")
        for row in rows:
            path = self.frame_path(row["id"])
            if not path.is_file():
                problems.append(f"frame {row['id']}: file missing")
                continue
            data = path.read_bytes()
            if len(data) != row["file_bytes"] or hashlib.sha256(data).hexdigest() != row["sha256"]:
                problems.append(f"frame {row['id']}: file differs from its record")
                continue
            image = images.decode_png(data, max_side_px=1 << 16)
            if image.shape != (row["height"], row["width"]):
                problems.append(f"frame {row['id']}: decodes to {image.shape}")
        for row in results:
            try:
                json.loads(row["result_json"])
            except (TypeError, ValueError) as error:
                problems.append(f"pair {row['id']}: result unreadable ({error})")
        return problems

    # --- sessions ------------------------------------------------------------------------

    def create_session(self, name: str) -> dict:
        session = {"id": new_id(), "name": name, "created_ns": time.time_ns()}
        with self._transaction() as db:
            db.execute("INSERT INTO sessions VALUES (:id, :name, :created_ns)", session)
        return session

    def list_sessions(self) -> list[dict]:
        rows = self._query(
            "SELECT s.*, (SELECT COUNT(*) FROM frames f WHERE f.session_id = s.id) AS frames, "
            "(SELECT COUNT(*) FROM pairs p WHERE p.session_id = s.id) AS pairs "
            "FROM sessions s ORDER BY created_ns"
        )
        return [dict(row) for row in rows]

    def get_session(self, session_id: str) -> dict | None:
        rows = self._query("SELECT * FROM sessions WHERE id=?", (session_id,))
        if not rows:
            return None
        session = dict(rows[0])
        session["frames"] = [
            self._frame_dict(r)
            for r in self._query(
                "SELECT * FROM frames WHERE session_id=? ORDER BY created_ns", (session_id,)
            )
        ]
        session["pairs"] = [
            self._pair_summary(r)
            for r in self._query(
                "SELECT * FROM pairs WHERE session_id=? ORDER BY created_ns", (session_id,)
            )
        ]
        return session

    # --- frames --------------------------------------------------------------------------

    def frame_path(self, frame_id: str) -> Path:
        if not valid_id(frame_id):
            raise ValueError(f"frame id must be 32 hex digits, got {frame_id!r}")
        return self.frames_dir / f"{frame_id}.png"

    def add_frame(
        self,
        session_id: str,
        image: np.ndarray,
        *,
        role: str,
        camera_id: str,
        calibration_id: str | None,
        position: dict | None,
        timestamp_ns: int | None,
        source: str,
    ) -> dict:
        """Store ``image`` as a PNG file, then commit its row (see the module docstring)."""
        data = images.encode_png(image)
        frame_id = new_id()
        files.write_atomic(self.frame_path(frame_id), data)
        row = {
            "id": frame_id,
            "session_id": session_id,
            "role": role,
            "camera_id": camera_id,
            "calibration_id": calibration_id,
            "width": int(image.shape[1]),
            "height": int(image.shape[0]),
            "file_bytes": len(data),
            "sha256": hashlib.sha256(data).hexdigest(),
            "position_json": json.dumps(position) if position is not None else None,
            "timestamp_ns": timestamp_ns,
            "source": source,
            "created_ns": time.time_ns(),
        }
        try:
            with self._transaction() as db:
                db.execute(
                    "INSERT INTO frames VALUES (:id, :session_id, :role, :camera_id, "
                    ":calibration_id, :width, :height, :file_bytes, :sha256, "
                    ":position_json, :timestamp_ns, :source, :created_ns)",
                    row,
                )
        except BaseException:
            self.frame_path(frame_id).unlink(missing_ok=True)
            raise
        return self._frame_dict(row)

    def get_frame(self, frame_id: str) -> dict | None:
        rows = self._query("SELECT * FROM frames WHERE id=?", (frame_id,))
        return self._frame_dict(rows[0]) if rows else None

    def frame_bytes(self, frame_id: str) -> bytes:
        """The PNG of a committed frame, checked against its recorded hash."""
        rows = self._query("SELECT file_bytes, sha256 FROM frames WHERE id=?", (frame_id,))
        if not rows:
            raise KeyError(frame_id)
        data = self.frame_path(frame_id).read_bytes()
        if hashlib.sha256(data).hexdigest() != rows[0]["sha256"]:
            raise OSError(f"frame {frame_id}: its file no longer matches its record")
        return data

    def frame_image(self, frame_id: str) -> np.ndarray:
        return images.decode_png(self.frame_bytes(frame_id), max_side_px=1 << 16)

    @staticmethod
    def _frame_dict(row) -> dict:
        frame = dict(row)
        position = frame.pop("position_json")
        frame["position"] = json.loads(position) if position else None
        frame.pop("sha256", None)
        return frame

    # --- calibrations --------------------------------------------------------------------

    def add_calibration(self, camera_id: str, model: dict, source: str) -> dict:
        row = {
            "id": new_id(),
            "camera_id": camera_id,
            "model_json": json.dumps(model),
            "source": source,
            "created_ns": time.time_ns(),
        }
        with self._transaction() as db:
            db.execute(
                "INSERT INTO calibrations VALUES (:id, :camera_id, :model_json, "
                ":source, :created_ns)",
                row,
            )
        return self._calibration_dict(row)

    def current_calibration(self, camera_id: str) -> dict | None:
        """The newest calibration of ``camera_id``: the one in use."""
        rows = self._query(
            "SELECT * FROM calibrations WHERE camera_id=? "
            "ORDER BY created_ns DESC, rowid DESC LIMIT 1",
            (camera_id,),
        )
        return self._calibration_dict(rows[0]) if rows else None

    def get_calibration(self, calibration_id: str) -> dict | None:
        rows = self._query("SELECT * FROM calibrations WHERE id=?", (calibration_id,))
        return self._calibration_dict(rows[0]) if rows else None

    @staticmethod
    def _calibration_dict(row) -> dict:
        calibration = dict(row)
        calibration["model"] = json.loads(calibration.pop("model_json"))
        return calibration

    # --- pairs ---------------------------------------------------------------------------

    def create_pair(self, session_id: str, frame_a: str, frame_b: str, request: dict) -> dict:
        row = {
            "id": new_id(),
            "session_id": session_id,
            "frame_a": frame_a,
            "frame_b": frame_b,
            "state": "queued",
            "request_json": json.dumps(request),
            "result_json": None,
            "error": None,
            "created_ns": time.time_ns(),
            "finished_ns": None,
        }
        with self._transaction() as db:
            db.execute(
                "INSERT INTO pairs VALUES (:id, :session_id, :frame_a, :frame_b, :state, "
                ":request_json, :result_json, :error, :created_ns, :finished_ns)",
                row,
            )
        return self._pair_dict(row)

    def set_pair_state(
        self, pair_id: str, state: str, *, result: dict | None = None, error: str | None = None
    ) -> None:
        if state not in PAIR_STATES:
            raise ValueError(f"pair state must be one of {PAIR_STATES}, got {state!r}")
        finished = time.time_ns() if state in ("done", "failed") else None
        text = json.dumps(result, allow_nan=False) if result is not None else None
        with self._transaction() as db:
            db.execute(
                "UPDATE pairs SET state=?, result_json=?, error=?, finished_ns=? WHERE id=?",
                (state, text, error, finished, pair_id),
            )

    def get_pair(self, pair_id: str) -> dict | None:
        rows = self._query("SELECT * FROM pairs WHERE id=?", (pair_id,))
        return self._pair_dict(rows[0]) if rows else None

    @staticmethod
    def _pair_dict(row) -> dict:
        pair = dict(row)
        pair["request"] = json.loads(pair.pop("request_json"))
        result = pair.pop("result_json")
        pair["result"] = json.loads(result) if result else None
        return pair

    @staticmethod
    def _pair_summary(row) -> dict:
        return {
            key: row[key]
            for key in ("id", "frame_a", "frame_b", "state", "error", "created_ns", "finished_ns")
        }
