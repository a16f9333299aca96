"""kill -9 at random moments loses no committed frame or result and leaves nothing that a
restart would read half-written.

Two victims: a loop writing frames and pair results through the store (killed many times,
cheap), and the real service capturing frames over HTTP (killed once mid-stream). Half the
store loop's kills are at random moments; the others land inside the two windows a random
kill rarely hits (the writer announces them and lingers there): a frame complete in its
temporary file, and a frame under its final name whose row is not yet committed. After each
kill the store is reopened as a restart would (``recover``) and checked: SQLite's integrity
check, every row's file present with its recorded size and hash, decoding to the very pixels
that were written, every acknowledged frame and result present, no temporary file left.
"""

from __future__ import annotations

import random
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import httpx
import numpy as np
import pytest
from service_harness import start_service_process, subprocess_env

from omnipolar.files import TEMP_PREFIX
from omnipolar.service.store import Store

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from crash_writer import frame_pixels, pair_result  # noqa: E402

KILLS = 16  # rounds of the store loop, ~0.5 s each
KILL_AFTER_S = (0.0, 0.3)  # the loop commits a frame every ~10-30 ms: many states hit
SEED = 20250705
# Sixteen processes started and killed, or two service starts: seconds on an idle machine; the
# bound (a hang detector, not a speed) is for one whose cores are all taken by other work.
CRASH_WATCHDOG_S = 600.0


def _check_store(data_dir: Path, frames: dict[str, int], pairs: dict[str, int]) -> dict:
    store = Store(data_dir)  # what a restart does: recover, then read
    try:
        recovered = store.recovered
        assert store.verify() == []
        assert not [p for p in (data_dir / "frames").iterdir() if p.name.startswith(TEMP_PREFIX)]
        for frame_id, index in frames.items():
            np.testing.assert_array_equal(store.frame_image(frame_id), frame_pixels(index))
        for pair_id, index in pairs.items():
            pair = store.get_pair(pair_id)
            assert pair["state"] == "done" and pair["result"] == pair_result(index)
        with store._lock:  # no row without its data: every done pair has a result
            bad = store._db.execute(
                "SELECT COUNT(*) FROM pairs WHERE state='done' AND result_json IS NULL"
            ).fetchone()
        assert bad[0] == 0
        return recovered
    finally:
        store.close()


def _kill_round(
    data_dir: Path, first: int, target: str, rng: random.Random, frames: dict, pairs: dict
) -> None:
    """Start the writer, kill -9 it (at a random moment, or inside the window ``target``),
    and record what it acknowledged."""
    arguments = [sys.executable, str(HERE / "crash_writer.py"), str(data_dir), str(first)]
    if target != "random":
        arguments += [target, str(rng.randrange(3))]  # not always the first frame's window
    victim = subprocess.Popen(
        arguments, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=subprocess_env()
    )
    lines = []
    assert victim.stdout.readline().strip() == "ready", victim.stderr.read()
    if target == "random":
        lines.append(victim.stdout.readline())  # one frame in, however loaded the machine
        time.sleep(rng.uniform(*KILL_AFTER_S))
    else:
        for line in victim.stdout:  # the writer waits inside the window once it says so
            lines.append(line)
            if line.strip() == f"at {target}":
                break
    victim.send_signal(signal.SIGKILL)
    victim.wait(timeout=10)
    lines += victim.stdout.readlines()
    for line in lines:  # only acknowledged (committed) work
        if line.startswith("at "):
            continue
        kind, index, item_id = line.split()
        if kind == "frame":
            frames[item_id] = int(index)
        elif kind == "pair":
            pairs[item_id] = int(index)


@pytest.mark.watchdog(CRASH_WATCHDOG_S)
def test_store_survives_kill_9_at_random_moments(tmp_path):
    rng = random.Random(SEED)
    frames: dict[str, int] = {}
    pairs: dict[str, int] = {}
    targets = ["random", "temp-complete", "random", "renamed"] * (KILLS // 4)
    for round_index, target in enumerate(targets):
        _kill_round(tmp_path, round_index * 1000, target, rng, frames, pairs)
        recovered = _check_store(tmp_path, frames, pairs)
        # A kill inside a window must leave (and recovery remove) what that window holds.
        if target == "temp-complete":
            assert recovered["temp_files"] == 1, (recovered, SEED)
        if target == "renamed":
            assert recovered["orphan_files"] == 1, (recovered, SEED)
    assert len(frames) >= len(targets) // 2, f"only {len(frames)} frames (seed {SEED})"


@pytest.mark.watchdog(CRASH_WATCHDOG_S)
def test_service_killed_mid_capture_keeps_every_acknowledged_frame(tmp_path):
    process, url = start_service_process(tmp_path)
    acknowledged: list[str] = []
    with httpx.Client(base_url=url, timeout=10.0) as client:
        session = client.post("/api/sessions", json={"name": "kill"}).json()

        def capture_forever() -> None:
            try:
                while True:
                    answer = client.post(
                        f"/api/sessions/{session['id']}/capture", json={"role": "A"}
                    )
                    if answer.status_code == 201:
                        acknowledged.append(answer.json()["id"])
                        if len(acknowledged) >= 3:
                            three_stored.set()
            except httpx.HTTPError:
                return  # the server died under us

        three_stored = threading.Event()
        worker = threading.Thread(target=capture_forever, daemon=True)
        worker.start()
        assert three_stored.wait(timeout=40.0), "the service stored no 3 frames"
        # A random moment of the capture loop (not a wait for anything): where the kill lands.
        time.sleep(random.Random(SEED).uniform(0.0, 0.2))
        process.send_signal(signal.SIGKILL)
        process.wait(timeout=10)
        worker.join(timeout=10)
    assert len(acknowledged) >= 3

    process, url = start_service_process(tmp_path)
    try:
        with httpx.Client(base_url=url, timeout=10.0) as client:
            stored = client.get(f"/api/sessions/{session['id']}").json()["frames"]
            listed = {f["id"] for f in stored}
            assert set(acknowledged) <= listed
            for frame_id in acknowledged:
                png = client.get(f"/api/frames/{frame_id}/image.png")
                assert png.status_code == 200 and png.content[:8] == b"\x89PNG\r\n\x1a\n"
    finally:
        process.send_signal(signal.SIGTERM)
        process.wait(timeout=15)
    assert _check_store(tmp_path, {}, {}) is not None  # integrity after the second stop too
