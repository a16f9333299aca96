"""The service's record: a SQLite database (WAL, full sync) and frame files under a data folder.

Invariant: a database row refers only to a complete file. A frame is written as a file first
(``files.write_atomic``: temp + fsync + rename) and its row is committed after, with the
file's size and SHA-256; results live inside the database, so a transaction covers them.
A process killed at any moment therefore loses at most the frame or result it had not yet
committed, and ``recover()`` (run when the store opens) removes what such a death leaves:
temporary files and frame files whose row never committed, and puts the jobs that were
computing back in the queue. One process owns a data folder at a time (a lock on ``lock``).

The schema has a version (``PRAGMA user_version``, docs/design.md §9): opening a store of an
older version migrates it, every step in one transaction (all or nothing); a store of a newer
version is refused untouched. The jobs (pair computations) are rows: ``jobs`` holds the queue,
each job's state (queued, computing, done, failed) and attempts, and its pair row the request
and the result; a job's state and its pair's change in the same transaction. The stage and
progress of a running attempt are not written here (jobs.py keeps them): a restart computes
the pair anew, and a commit per progress report would cost a disk flush each.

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

from omnipolar import files

from . import images

ID_PATTERN = r"^[0-9a-f]{32}$"
_ID = re.compile(ID_PATTERN)
DATABASE_NAME = "omnipolar.sqlite3"
SCHEMA_VERSION = 2
JOB_STATES = ("queued", "computing", "done", "failed")
# A job interrupted this many times while computing (the service killed each time, perhaps by
# the pair itself) is failed at the next start instead of being queued once more.
MAX_ATTEMPTS = 3

# Version 1 (commit fa5ba9e and before): sessions, calibrations, frames, pairs; pair states
# queued, running, done, failed. Written with IF NOT EXISTS, as v1 did, so that it also
# completes a v1 store killed between its tables and its version.
_SCHEMA_V1 = (
    """CREATE TABLE IF NOT EXISTS sessions (
    id TEXT PRIMARY KEY, name TEXT NOT NULL, created_ns INTEGER NOT NULL)""",
    """CREATE TABLE IF NOT EXISTS calibrations (
    id TEXT PRIMARY KEY, camera_id TEXT NOT NULL, model_json TEXT NOT NULL,
    source TEXT NOT NULL, created_ns INTEGER NOT NULL)""",
    "CREATE INDEX IF NOT EXISTS calibrations_by_camera ON calibrations (camera_id, created_ns)",
    """CREATE TABLE IF NOT EXISTS frames (
    id TEXT PRIMARY KEY, session_id TEXT NOT NULL REFERENCES sessions (id),
    role TEXT NOT NULL, camera_id TEXT NOT NULL,
    calibration_id TEXT REFERENCES calibrations (id),
    width INTEGER NOT NULL, height INTEGER NOT NULL,
    file_bytes INTEGER NOT NULL, sha256 TEXT NOT NULL,
    position_json TEXT, timestamp_ns INTEGER, source TEXT NOT NULL,
    created_ns INTEGER NOT NULL)""",
    "CREATE INDEX IF NOT EXISTS frames_by_session ON frames (session_id, created_ns)",
    """CREATE TABLE IF NOT EXISTS pairs (
    id TEXT PRIMARY KEY, session_id TEXT NOT NULL REFERENCES sessions (id),
    frame_a TEXT NOT NULL REFERENCES frames (id), frame_b TEXT NOT NULL REFERENCES frames (id),
    state TEXT NOT NULL, request_json TEXT NOT NULL, result_json TEXT, error TEXT,
    created_ns INTEGER NOT NULL, finished_ns INTEGER)""",
    "CREATE INDEX IF NOT EXISTS pairs_by_session ON pairs (session_id, created_ns)",
)
V1_PAIR_STATES = ("queued", "running", "done", "failed")
# What v1's restart wrote into a pair it found running: the service's failure, not the pair's.
V1_INTERRUPTED = "interrupted: the service stopped while computing this pair"

_JOBS_V2 = (
    # A v1 program run on a v2 store leaves a stale jobs table and sets version 1 again; the
    # pairs are the record, so the table is made anew from them.
    "DROP TABLE IF EXISTS jobs",
    """CREATE TABLE jobs (
    id TEXT PRIMARY KEY, kind TEXT NOT NULL CHECK (kind = 'pair'),
    subject_id TEXT NOT NULL UNIQUE REFERENCES pairs (id),
    state TEXT NOT NULL CHECK (state IN ('queued', 'computing', 'done', 'failed')),
    stage TEXT NOT NULL, progress REAL NOT NULL CHECK (progress BETWEEN 0 AND 1),
    attempts INTEGER NOT NULL CHECK (attempts >= 0), error TEXT,
    created_ns INTEGER NOT NULL, started_ns INTEGER, finished_ns INTEGER)""",
    "CREATE INDEX jobs_by_state ON jobs (state, created_ns)",
)


def _migrate_0_to_1(db: sqlite3.Connection) -> None:
    """An empty file (or a v1 store killed before it wrote its version): the v1 tables."""
    for statement in _SCHEMA_V1:
        db.execute(statement)


def _migrate_1_to_2(db: sqlite3.Connection) -> None:
    """The jobs table, one job a pair. Pairs v1 left queued, running or failed as interrupted
    are queued again (their request and frames are all there); 'running' becomes
    'computing'; done and genuinely failed pairs keep their result or error."""
    unknown = db.execute(
        f"SELECT id, state FROM pairs WHERE state NOT IN {V1_PAIR_STATES} LIMIT 1"
    ).fetchone()
    if unknown is not None:
        raise ValueError(
            f"pair {unknown[0]} has state {unknown[1]!r}; version 1 knows {V1_PAIR_STATES}"
        )
    for statement in _JOBS_V2:
        db.execute(statement)
    again = "(state IN ('queued', 'running') OR (state = 'failed' AND error = ?))"
    db.execute(
        f"""INSERT INTO jobs (id, kind, subject_id, state, stage, progress, attempts, error,
                              created_ns, started_ns, finished_ns)
            SELECT lower(hex(randomblob(16))), 'pair', id,
                   CASE WHEN {again} THEN 'queued' ELSE state END,
                   CASE WHEN {again} THEN 'queued' ELSE state END,
                   CASE WHEN state = 'done' THEN 1.0 ELSE 0.0 END,
                   CASE WHEN state = 'queued' THEN 0 ELSE 1 END,
                   CASE WHEN {again} THEN NULL ELSE error END,
                   created_ns, NULL, CASE WHEN {again} THEN NULL ELSE finished_ns END
            FROM pairs ORDER BY created_ns, rowid""",
        (V1_INTERRUPTED,) * 4,
    )
    db.execute(
        f"UPDATE pairs SET state = 'queued', error = NULL, finished_ns = NULL WHERE {again}",
        (V1_INTERRUPTED,),
    )


_PAIRS_WITH_JOB = "SELECT p.*, j.id AS job_id FROM pairs p LEFT JOIN jobs j ON j.subject_id = p.id"

# MIGRATIONS[v] takes a store of version v to version v + 1.
MIGRATIONS = {0: _migrate_0_to_1, 1: _migrate_1_to_2}
assert sorted(MIGRATIONS) == list(range(SCHEMA_VERSION))


class StoreBusy(OSError):
    """Another process owns this data folder."""


class StoreVersionError(ValueError):
    """The store's schema is newer than this code's, or could not be migrated to it."""


def new_id() -> str:
    return uuid.uuid4().hex


def valid_id(text: str) -> bool:
    return isinstance(text, str) and bool(_ID.match(text))


def schema_version(path: Path) -> int:
    """The schema version of the database file at ``path``, read without changing it."""
    db = sqlite3.connect(f"file:{Path(path)}?mode=ro", uri=True)
    try:
        return int(db.execute("PRAGMA user_version").fetchone()[0])
    finally:
        db.close()


class Store:
    """Sessions, frames, calibrations, pairs and jobs of one data folder (thread-safe).

    Opening it takes the folder's lock (``StoreBusy`` if another process holds it), checks the
    schema version (``StoreVersionError``, and nothing changed, if it is newer than
    ``SCHEMA_VERSION``), migrates an older one, then runs ``recover()``."""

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
        self._db = None
        try:
            self._db = sqlite3.connect(
                self.data_dir / DATABASE_NAME,
                check_same_thread=False,
                isolation_level=None,
                timeout=10.0,
            )
            self._db.row_factory = sqlite3.Row
            # Before anything writes (even the journal mode is written into the file).
            version = int(self._db.execute("PRAGMA user_version").fetchone()[0])
            if version > SCHEMA_VERSION:
                raise StoreVersionError(
                    f"the store {self.data_dir / DATABASE_NAME} has schema version {version}, "
                    f"newer than this omnipolar's {SCHEMA_VERSION}: run a newer omnipolar on "
                    "it (it was left unchanged)"
                )
            self._db.execute("PRAGMA journal_mode=WAL")
            self._db.execute("PRAGMA synchronous=FULL")  # a commit survives a power cut too
            self._db.execute("PRAGMA foreign_keys=ON")
            self.migrated_from = version
            if version < SCHEMA_VERSION:
                self._migrate(version)
            self.recovered = self.recover()
        except BaseException:
            self.close()
            raise

    def _migrate(self, version: int) -> None:
        try:
            with self._transaction() as db:
                for step in range(version, SCHEMA_VERSION):
                    MIGRATIONS[step](db)
                db.execute(f"PRAGMA user_version={SCHEMA_VERSION}")  # inside the transaction
        except (sqlite3.Error, ValueError) as error:
            raise StoreVersionError(
                f"the store {self.data_dir / DATABASE_NAME} could not be migrated from schema "
                f"version {version} to {SCHEMA_VERSION} (it was left unchanged): {error}"
            ) from error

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
        """Clear what a killed process left: temp files, frame files without a committed row;
        jobs that were computing go back to the queue (or fail, after ``MAX_ATTEMPTS``
        interrupted attempts). Returns the counts, and ``queued_jobs``: the jobs to run."""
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
            now = time.time_ns()
            message = (
                f"interrupted {MAX_ATTEMPTS} times while computing (the service stopped each "
                "time): not tried again"
            )
            with self._transaction() as db:
                abandoned = [
                    row["id"]
                    for row in db.execute(
                        "SELECT id FROM jobs WHERE state = 'computing' AND attempts >= ?",
                        (MAX_ATTEMPTS,),
                    )
                ]
                for job_id in abandoned:
                    self._end_job(db, job_id, "failed", None, message, now)
                requeued = db.execute(
                    "UPDATE jobs SET state = 'queued', stage = 'queued', progress = 0, "
                    "started_ns = NULL WHERE state = 'computing'"
                ).rowcount
                db.execute(
                    "UPDATE pairs SET state = 'queued' WHERE id IN "
                    "(SELECT subject_id FROM jobs WHERE state = 'queued')"
                )
                queued = db.execute("SELECT COUNT(*) FROM jobs WHERE state = 'queued'").fetchone()
            if temps or orphans:
                files.fsync_dir(self.frames_dir)
            return {
                "temp_files": temps,
                "orphan_files": orphans,
                "requeued_jobs": requeued,
                "abandoned_jobs": len(abandoned),
                "queued_jobs": queued[0],
            }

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
            disagreeing = self._db.execute(
                "SELECT p.id, p.state, j.state AS job_state FROM pairs p "
                "LEFT JOIN jobs j ON j.subject_id = p.id "
                "WHERE j.state IS NULL OR j.state != p.state"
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
        for row in disagreeing:
            problems.append(f"pair {row['id']} is {row['state']}, its job {row['job_state']}")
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
                _PAIRS_WITH_JOB + " WHERE p.session_id=? ORDER BY p.created_ns", (session_id,)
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

    # --- pairs and their jobs ------------------------------------------------------------

    def create_pair(
        self, session_id: str, frame_a: str, frame_b: str, request: dict
    ) -> tuple[dict, dict]:
        """Record a pair and its job, queued, in one transaction: (pair, job)."""
        now = time.time_ns()
        pair = {
            "id": new_id(),
            "session_id": session_id,
            "frame_a": frame_a,
            "frame_b": frame_b,
            "state": "queued",
            "request_json": json.dumps(request, allow_nan=False),
            "result_json": None,
            "error": None,
            "created_ns": now,
            "finished_ns": None,
        }
        job = {
            "id": new_id(),
            "kind": "pair",
            "subject_id": pair["id"],
            "state": "queued",
            "stage": "queued",
            "progress": 0.0,
            "attempts": 0,
            "error": None,
            "created_ns": now,
            "started_ns": None,
            "finished_ns": None,
        }
        with self._transaction() as db:
            db.execute(
                "INSERT INTO pairs VALUES (:id, :session_id, :frame_a, :frame_b, :state, "
                ":request_json, :result_json, :error, :created_ns, :finished_ns)",
                pair,
            )
            db.execute(
                "INSERT INTO jobs VALUES (:id, :kind, :subject_id, :state, :stage, :progress, "
                ":attempts, :error, :created_ns, :started_ns, :finished_ns)",
                job,
            )
        return self._pair_dict(dict(pair, job_id=job["id"])), job

    def get_pair(self, pair_id: str) -> dict | None:
        rows = self._query(_PAIRS_WITH_JOB + " WHERE p.id=?", (pair_id,))
        return self._pair_dict(rows[0]) if rows else None

    def get_job(self, job_id: str) -> dict | None:
        rows = self._query("SELECT * FROM jobs WHERE id=?", (job_id,))
        return dict(rows[0]) if rows else None

    def job_of_pair(self, pair_id: str) -> dict | None:
        rows = self._query("SELECT * FROM jobs WHERE subject_id=?", (pair_id,))
        return dict(rows[0]) if rows else None

    def queued_jobs(self) -> list[str]:
        """Ids of the queued jobs, oldest first: the order they run in."""
        rows = self._query("SELECT id FROM jobs WHERE state='queued' ORDER BY created_ns, rowid")
        return [row["id"] for row in rows]

    def claim_job(self, job_id: str) -> dict | None:
        """Start an attempt at a queued job: computing, ``attempts`` + 1. None when the job is
        not queued (done, failed, or already claimed), so that no job runs twice at once."""
        with self._transaction() as db:
            started = db.execute(
                "UPDATE jobs SET state='computing', stage='computing', progress=0, "
                "attempts=attempts + 1, started_ns=? WHERE id=? AND state='queued'",
                (time.time_ns(), job_id),
            ).rowcount
            if not started:
                return None
            job = dict(db.execute("SELECT * FROM jobs WHERE id=?", (job_id,)).fetchone())
            db.execute("UPDATE pairs SET state='computing' WHERE id=?", (job["subject_id"],))
        return job

    def finish_job(self, job_id: str, attempt: int, result: dict) -> None:
        """Attempt ``attempt`` succeeded: the job done and its pair done with ``result``, in one
        transaction. ValueError for a result JSON cannot hold (NaN) or an attempt that is not
        the job's current one (its result would be a second one)."""
        text = json.dumps(result, allow_nan=False)
        with self._transaction() as db:
            self._check_attempt(db, job_id, attempt)
            self._end_job(db, job_id, "done", text, None, time.time_ns())

    def fail_job(self, job_id: str, attempt: int, error: str) -> None:
        """Attempt ``attempt`` failed with ``error``: the job and its pair failed."""
        with self._transaction() as db:
            self._check_attempt(db, job_id, attempt)
            self._end_job(db, job_id, "failed", None, error, time.time_ns())

    @staticmethod
    def _check_attempt(db, job_id: str, attempt: int) -> None:
        row = db.execute("SELECT state, attempts FROM jobs WHERE id=?", (job_id,)).fetchone()
        if row is None or row["state"] != "computing" or row["attempts"] != attempt:
            found = "no such job" if row is None else f"{row['state']}, attempt {row['attempts']}"
            raise ValueError(f"job {job_id} is not computing attempt {attempt} ({found})")

    @staticmethod
    def _end_job(db, job_id: str, state: str, result_json, error, now: int) -> None:
        db.execute(
            "UPDATE jobs SET state=?, stage=?, progress=CASE WHEN ?='done' THEN 1.0 "
            "ELSE progress END, error=?, finished_ns=? WHERE id=?",
            (state, state, state, error, now, job_id),
        )
        db.execute(
            "UPDATE pairs SET state=?, result_json=?, error=?, finished_ns=? "
            "WHERE id=(SELECT subject_id FROM jobs WHERE id=?)",
            (state, result_json, error, now, job_id),
        )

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
            for key in (
                "id",
                "job_id",
                "frame_a",
                "frame_b",
                "state",
                "error",
                "created_ns",
                "finished_ns",
            )
        }
