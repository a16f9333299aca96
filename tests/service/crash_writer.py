"""The victim of test_crash.py: stores frames and pair results in a loop, forever, and prints a
line for each one only after its commit returned: ``frame <index> <id>`` or
``pair <index> <id>``. Frame ``index`` holds ``frame_pixels(index)``; pair ``index`` holds
``pair_result(index)``, so a survivor can be checked exactly.

    python crash_writer.py DATA_DIR FIRST_INDEX [WINDOW COUNT]

With WINDOW and COUNT the writer also stops for a while the COUNT-th time (from 0) it is in
WINDOW, one of the two moments a random kill rarely hits, after announcing ``at WINDOW``, so
that the test kills it there: ``temp-complete`` (a frame's bytes are in its temporary file,
not yet renamed) or ``renamed`` (the file has its final name, its row is not committed).
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

from omnipolar import files
from omnipolar.service.store import Store

SIDE_PX = 384  # 147 KiB of noise a frame: a write is long enough to be killed in


def frame_pixels(index: int) -> np.ndarray:
    return np.random.default_rng(index).integers(0, 256, size=(SIDE_PX, SIDE_PX), dtype=np.uint8)


def pair_result(index: int) -> dict:
    values = np.random.default_rng(10_000 + index).normal(size=(3, 3))
    return {"index": index, "E": values.tolist(), "inliers": [True] * 50 + [False] * 5}


PAUSE_S = 10.0  # far longer than the test takes to kill; the kill ends the pause


def pause_in(window: str, count: int) -> None:
    real_replace = os.replace
    seen = {"temp-complete": 0, "renamed": 0}

    def linger(name: str) -> None:
        if name == window and seen[name] == count:
            print(f"at {name}", flush=True)
            time.sleep(PAUSE_S)
        seen[name] += 1

    def replace(source, target):
        linger("temp-complete")
        real_replace(source, target)
        linger("renamed")

    files.os.replace = replace  # only files.write_atomic renames


def main(data_dir: str, first: int, window: str | None, count: int) -> None:
    if window is not None:
        pause_in(window, count)
    store = Store(data_dir)
    session = store.create_session(f"crash {first}")
    print("ready", flush=True)
    index, previous = first, None
    while True:
        frame = store.add_frame(
            session["id"],
            frame_pixels(index),
            role="",
            camera_id="crash",
            calibration_id=None,
            position={"rail_mm": float(index)},
            timestamp_ns=index,
            source="capture",
        )
        print(f"frame {index} {frame['id']}", flush=True)
        if previous is not None:
            pair, job = store.create_pair(session["id"], previous, frame["id"], {"index": index})
            job = store.claim_job(job["id"])
            store.finish_job(job["id"], job["attempts"], pair_result(index))
            print(f"pair {index} {pair['id']}", flush=True)
        previous = frame["id"]
        index += 1


if __name__ == "__main__":
    window, count = (sys.argv[3], int(sys.argv[4])) if len(sys.argv) > 4 else (None, 0)
    main(sys.argv[1], int(sys.argv[2]), window, count)
