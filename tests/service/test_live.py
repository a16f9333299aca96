"""The live view: an MJPEG stream of fresh frames with the calibration's rim drawn in green."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

FRAMES_READ = 3
STREAM_WIDTH_PX = 512  # Settings.stream_width_px default: a 1024 px frame at half scale


def read_parts(stream, count: int) -> list[bytes]:
    """The first ``count`` JPEG parts of a multipart/x-mixed-replace stream."""
    parts, buffer = [], b""
    for chunk in stream.iter_bytes():
        buffer += chunk
        while True:
            head_end = buffer.find(b"\r\n\r\n")
            if head_end < 0:
                break
            headers = buffer[:head_end].decode("latin-1").lower()
            length = int(headers.split("content-length:")[1].split("\r\n")[0])
            start = head_end + 4
            if len(buffer) < start + length + 2:
                break
            parts.append(buffer[start : start + length])
            buffer = buffer[start + length + 2 :]
            if len(parts) == count:
                return parts
    return parts


def test_stream_sends_fresh_jpeg_frames_with_the_rim(server):
    with server.client() as c:
        rim = np.array(c.get("/api/devices").json()["rim_px"]) * (STREAM_WIDTH_PX / 1024)
        with c.stream("GET", "/api/stream.mjpg") as stream:
            assert stream.headers["content-type"].startswith("multipart/x-mixed-replace")
            parts = read_parts(stream, FRAMES_READ)
    assert len(parts) == FRAMES_READ
    frames = [np.asarray(Image.open(io.BytesIO(p)).convert("RGB")).astype(int) for p in parts]
    assert frames[0].shape == (STREAM_WIDTH_PX, STREAM_WIDTH_PX, 3)
    # The sim adds noise to every frame: consecutive parts are new exposures, not one repeated.
    assert np.abs(frames[0] - frames[-1]).mean() > 0.5

    # Along the rim the pixels are coloured: the calibration's rim in green, and over it, when
    # omnipolar.calib can fit the rim, the fitted one in magenta (they coincide on the sim).
    # On a circle 10 % inside they are grey (R = G = B) up to JPEG's chroma blur, which also
    # halves the colour of a 2 px line.
    def chroma(points: np.ndarray) -> float:
        u, v = np.round(points).astype(int).T
        rgb = frames[-1][v.clip(0, 511), u.clip(0, 511)]
        return float(np.median(rgb.max(axis=1) - rgb.min(axis=1)))

    centre = np.array([STREAM_WIDTH_PX / 2 - 0.25] * 2)
    assert chroma(rim) > 30, chroma(rim)
    assert chroma(centre + 0.9 * (rim - centre)) < 8


def test_snapshot_is_one_jpeg(server):
    with server.client() as c:
        answer = c.get("/api/live.jpg")
    assert answer.headers["content-type"] == "image/jpeg"
    assert Image.open(io.BytesIO(answer.content)).size == (STREAM_WIDTH_PX, STREAM_WIDTH_PX)
