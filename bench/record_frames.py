"""Recording one 1024 x 1024 Mono8 sim frame to disk, per frame: omnipolar's
capture.save_frame (PNG at zlib level 1 and a JSON sidecar through nlohmann/json, each written
to a temporary name, fsynced, renamed, the folder fsynced) beside a plain recorder in Python
(cv2.imwrite at the same PNG level and json.dump, straight to the final names, no fsync) and
beside save_frame's own work without the disk's flushes (the same PNG encoded, the files
written and renamed, no fsync). Same frame, same folder, same run: the flushes are what
durability costs; the rest is PNG encoding.

    .venv/bin/python bench/record_frames.py [--frames N] [--folder DIR]

The figures depend on the disk (a flush waits for it); run on the disk you record to.
"""

from __future__ import annotations

import argparse
import json
import os
import tempfile
import time
from pathlib import Path

import cv2
import numpy as np

from bench_common import pin_to_one_core
from omnipolar import capture


def per_frame_ms(write, frames: int) -> float:
    write(0)  # warm up
    start = time.perf_counter()
    for index in range(1, frames + 1):
        write(index)
    return (time.perf_counter() - start) / frames * 1e3


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--frames", type=int, default=40)
    parser.add_argument("--folder", type=Path, default=None, help="default: a temporary folder")
    args = parser.parse_args()
    pin_to_one_core()
    with capture.open("sim://?scene=room&noise=1") as cam:
        frame = cam.next_frame(timeout_ms=5000)
    pixels = np.array(frame.array)
    meta = {
        "width": frame.width,
        "height": frame.height,
        "pixel_format": "Mono8",
        "timestamp_ns": frame.timestamp_ns,
        "sequence": frame.sequence,
        "device_id": frame.device_id,
        "complete": True,
        "exposure_us": 0.0,
        "gain_db": 0.0,
    }
    with tempfile.TemporaryDirectory(dir=args.folder) as temp:
        ours, peer, unsynced = (Path(temp) / name for name in ("ours", "peer", "unsynced"))
        for folder in (ours, peer, unsynced):
            folder.mkdir()

        def save_frame(index: int) -> None:
            capture.save_frame(frame, str(ours), index)

        def plain(index: int) -> None:
            cv2.imwrite(
                str(peer / f"frame_{index:06d}.png"), pixels, [cv2.IMWRITE_PNG_COMPRESSION, 1]
            )
            with open(peer / f"frame_{index:06d}.json", "w") as out:
                json.dump(meta, out)

        def no_flush(index: int) -> None:
            ok, png = cv2.imencode(".png", pixels, [cv2.IMWRITE_PNG_COMPRESSION, 1])
            for suffix, data in ((".png", png.tobytes()), (".json", json.dumps(meta).encode())):
                final = unsynced / f"frame_{index:06d}{suffix}"
                (unsynced / f"{final.name}.tmp").write_bytes(data)
                os.replace(unsynced / f"{final.name}.tmp", final)

        # Interleaved rounds, best of each: the disk's mood changes over seconds.
        results = {"ours": [], "plain": [], "no_flush": []}
        for _ in range(3):
            results["ours"].append(per_frame_ms(save_frame, args.frames))
            results["plain"].append(per_frame_ms(plain, args.frames))
            results["no_flush"].append(per_frame_ms(no_flush, args.frames))
        png_bytes = (ours / "frame_000001.png").stat().st_size
    size_mb = png_bytes / 1e6
    print(f"one 1024x1024 Mono8 sim frame ({size_mb:.2f} MB PNG), {args.frames} frames a round")
    rows = (
        ("omnipolar save_frame (temp, fsync, rename, dir fsync)", "ours"),
        ("the same steps without the fsyncs (Python, cv2)", "no_flush"),
        ("peer: cv2.imwrite + json.dump, no temp, no fsync", "plain"),
    )
    for label, key in rows:
        print(f"  {label:56s} {min(results[key]):7.2f} ms/frame")


if __name__ == "__main__":
    main()
