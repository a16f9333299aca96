"""The work of one batch task, run where a Dask worker runs: read two frames, rebuild the
camera, run the pipeline, hand back plain data.

A task is a small dict of plain data: frame sources (a path the worker can read, or the PNG's
bytes), the camera as its payload (omnipolar.app.camera_payload) and the pipeline options. No
native object crosses a process boundary in either direction, and a result holds numbers and
short lists only (the inliers' residuals as float32 bytes), so a task costs the scheduler a few
hundred bytes out and a few kilobytes back.
"""

from __future__ import annotations

import io
import os
import socket
import time

import numpy as np
from distributed.diagnostics.plugin import WorkerPlugin

_CAMERAS: dict[str, object] = {}  # payload text -> camera, per worker process


class OnePairPerThread(WorkerPlugin):
    """Each worker thread runs one pair on one core: OpenCV's pool is sized to 1 in the worker,
    and a pair's image buffers are reused from one pair to the next.

    Debian's OpenCV runs its pool on TBB, which takes every core and ignores
    OPENCV_FOR_THREADS_NUM; two workers on two cores then fought over four threads and scaled
    1.3x (docs/design.md §11). A plugin, so that workers that join the cluster later get it too.
    """

    name = "omnipolar-one-pair-per-thread"

    def setup(self, worker) -> None:
        from omnipolar import set_feature_threads
        from omnipolar.app.image_buffers import keep_image_buffers

        set_feature_threads(1)
        keep_image_buffers()


def read_frame(source) -> np.ndarray:
    """A frame as an (H, W) uint8 array from a path or {"png": bytes}."""
    from PIL import Image

    if isinstance(source, dict) and "png" in source:
        image = Image.open(io.BytesIO(source["png"]))
    elif isinstance(source, (str, os.PathLike)):
        image = Image.open(source)
    else:
        raise ValueError(f"a frame source is a path or {{'png': bytes}}, got {type(source)}")
    with image:
        if image.mode != "L":
            image = image.convert("L")
        return np.asarray(image, dtype=np.uint8).copy()


def pair_task(task: dict) -> dict:
    """Run the pipeline on one pair; a pair the pipeline refuses (PairError) is a result too."""
    import json

    from omnipolar import pipeline
    from omnipolar.app.camera_payload import camera_from_payload

    start, cpu_start = time.perf_counter(), time.thread_time()
    image_a = read_frame(task["frame_a"])
    image_b = read_frame(task["frame_b"])
    read_ms = (time.perf_counter() - start) * 1e3
    key = json.dumps(task["camera"], sort_keys=True)
    if key not in _CAMERAS:
        _CAMERAS[key] = camera_from_payload(task["camera"])
    cam = _CAMERAS[key]
    answer = {"a": task["a"], "b": task["b"], "worker": f"{socket.gethostname()}:{os.getpid()}"}
    try:
        result = pipeline.estimate_pair(
            image_a, image_b, cam, cam, options=pipeline.PairOptions(**task["options"])
        )
    except pipeline.PairError as error:
        cpu_ms = (time.thread_time() - cpu_start) * 1e3
        answer.update(
            status="failed", error=str(error), timings_ms={"read": read_ms, "cpu": cpu_ms}
        )
        return answer
    # This thread's CPU time: all of the pair's work where OpenCV's pool is this thread alone
    # (a batch worker, see OnePairPerThread); elsewhere the pool's other threads are not in it.
    cpu_ms = (time.thread_time() - cpu_start) * 1e3
    inliers = result.inliers
    answer.update(
        status="ok",
        error=None,
        E=result.E.tolist(),
        R=result.R.tolist(),
        t=result.t.tolist(),
        covariance=result.covariance.tolist(),
        sigma_rotation_deg=float(result.sigma_rotation_deg),
        sigma_translation_deg=float(result.sigma_translation_deg),
        num_matches=int(len(result.u_a)),
        num_inliers=result.num_inliers,
        median_residual_px=result.median_residual_px,
        residuals_px=result.residuals_px[inliers].astype("<f4").tobytes(),
        timings_ms={"read": read_ms, **result.timings_ms, "cpu": cpu_ms},
    )
    return answer
