"""DIR/pairs.sqlite: one row per pair of a batch, written by the one client as results arrive.

Table ``pairs`` (primary key (a, b), so a pair re-run after a worker died can never appear
twice: rows go in with INSERT OR IGNORE, and the first result stays):
    a, b                    frame indices (a < b)
    status, error           'ok', or 'failed' with the pipeline's reason (no baseline, ...)
    rotation_error_deg      estimated R against the rig's, translation_error_deg likewise for t
    num_inliers, num_matches, median_residual_px, residuals_px (float32 LE bytes, the inliers')
    sigma_rotation_deg, sigma_translation_deg, E, R, t, covariance (JSON; t unit)
    rig_R, rig_t_mm (JSON), rig_baseline_mm, rig_rotation_deg: the rig's motion a -> b through
                            the rig model (table ``batch`` says which one)
    position_a, position_b  the rig's reported positions (JSON), pass_a, pass_b
    timings_ms (JSON: read, features, robust, refine, ...), worker, finished_unix_s
Table ``batch``: key / value, the settings every row was computed with (pairs rule, pipeline
options, rig model); a run with other settings is refused rather than mixing the two.
"""

from __future__ import annotations

import json
import sqlite3
from pathlib import Path

import numpy as np

TABLE = "pairs.sqlite"  # the file, in the sweep's folder

COLUMNS = {
    "a": "INTEGER NOT NULL",
    "b": "INTEGER NOT NULL",
    "status": "TEXT NOT NULL",
    "error": "TEXT",
    "rotation_error_deg": "REAL",
    "translation_error_deg": "REAL",
    "num_inliers": "INTEGER",
    "num_matches": "INTEGER",
    "median_residual_px": "REAL",
    "residuals_px": "BLOB",
    "sigma_rotation_deg": "REAL",
    "sigma_translation_deg": "REAL",
    "E": "TEXT",
    "R": "TEXT",
    "t": "TEXT",
    "covariance": "TEXT",
    "rig_R": "TEXT",
    "rig_t_mm": "TEXT",
    "rig_baseline_mm": "REAL",
    "rig_rotation_deg": "REAL",
    "position_a": "TEXT",
    "position_b": "TEXT",
    "pass_a": "INTEGER",
    "pass_b": "INTEGER",
    "timings_ms": "TEXT",
    "worker": "TEXT",
    "finished_unix_s": "REAL",
}
JSON_COLUMNS = {
    "E",
    "R",
    "t",
    "covariance",
    "rig_R",
    "rig_t_mm",
    "position_a",
    "position_b",
    "timings_ms",
}
# What differs between two runs of the same pairs: where and when they ran, and how long.
RUN_COLUMNS = {"timings_ms", "worker", "finished_unix_s"}


class PairStore:
    """The pairs table of one batch folder; one writer (the client), any number of readers."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._db = sqlite3.connect(self.path, timeout=30.0)
        self._db.execute("PRAGMA journal_mode=WAL")
        # A commit survives the client being killed (kill -9, a crash) without an fsync of its
        # own; a power cut may lose the last rows, which the next run computes again. An fsync
        # per row cost 12-27 ms here, more than a pair's result is worth to a large cluster.
        self._db.execute("PRAGMA synchronous=NORMAL")
        columns = ", ".join(f"{name} {kind}" for name, kind in COLUMNS.items())
        with self._db:
            self._db.execute(f"CREATE TABLE IF NOT EXISTS pairs ({columns}, PRIMARY KEY (a, b))")
            self._db.execute("CREATE TABLE IF NOT EXISTS batch (key TEXT PRIMARY KEY, value TEXT)")

    def check_settings(self, settings: dict) -> None:
        """Record the batch's settings, or refuse ones that differ from the recorded."""
        held = dict(self._db.execute("SELECT key, value FROM batch").fetchall())
        wanted = {key: json.dumps(value, sort_keys=True) for key, value in settings.items()}
        if held and self.count() and held != wanted:
            changed = sorted(k for k in wanted.keys() | held.keys() if held.get(k) != wanted.get(k))
            raise ValueError(
                f"{self.path} holds pairs computed with other settings ({', '.join(changed)}); "
                "run with the same options, or remove the file to start again"
            )
        with self._db:
            self._db.execute("DELETE FROM batch")
            self._db.executemany("INSERT INTO batch VALUES (?, ?)", wanted.items())

    def done(self) -> set[tuple[int, int]]:
        return {(a, b) for a, b in self._db.execute("SELECT a, b FROM pairs")}

    def count(self) -> int:
        return int(self._db.execute("SELECT COUNT(*) FROM pairs").fetchone()[0])

    def insert(self, row: dict) -> bool:
        """Write one pair's row (committed at once); False when the pair was already there."""
        values = [_encoded(name, row.get(name)) for name in COLUMNS]
        with self._db:
            cursor = self._db.execute(
                f"INSERT OR IGNORE INTO pairs ({', '.join(COLUMNS)}) "
                f"VALUES ({', '.join('?' for _ in COLUMNS)})",
                values,
            )
        return cursor.rowcount == 1

    def close(self) -> None:
        self._db.close()

    def __enter__(self) -> PairStore:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def read_settings(path: Path) -> dict:
    """The settings a pairs table was computed with (check_settings' record), JSON decoded."""
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        return {key: json.loads(value) for key, value in db.execute("SELECT key, value FROM batch")}
    finally:
        db.close()


def read_pairs(path: Path) -> list[dict]:
    """Every row of a pairs table, JSON decoded, residuals as float32 arrays, sorted by (a, b)."""
    db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    try:
        db.row_factory = sqlite3.Row
        rows = db.execute("SELECT * FROM pairs ORDER BY a, b").fetchall()
    finally:
        db.close()
    decoded = []
    for row in rows:
        item = dict(row)
        for name in JSON_COLUMNS:
            if item.get(name) is not None:
                item[name] = json.loads(item[name])
        if item.get("residuals_px") is not None:
            item["residuals_px"] = np.frombuffer(item["residuals_px"], dtype="<f4")
        decoded.append(item)
    return decoded


def _encoded(name: str, value):
    if value is None or name not in JSON_COLUMNS:
        return value
    return json.dumps(value)
