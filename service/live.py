"""The live view: one thread grabs the lab's latest frame, draws the mirror rim over it and
encodes it as JPEG, at most ``fps`` times a second, while anyone watches; every stream client
shares that one encoding. The rim drawn is the calibration's (green) and, when omnipolar.calib
has ``fit_rim``, the one fitted to the frame (magenta, refitted about once a second)."""

from __future__ import annotations

import logging
import threading
import time

import numpy as np

from . import images
from .calibration_view import fitted_rim

log = logging.getLogger("omnipolar.service")
IDLE_STOP_S = 5.0  # the grabber stops this long after the last client asked
FIT_PERIOD_S = 1.0


def fitted_rim_polyline(image: np.ndarray) -> tuple[np.ndarray | None, dict | None]:
    """The rim fitted by omnipolar.calib (if it has fit_rim) as a polyline, and its summary."""
    fit, note = fitted_rim(image)
    if fit is None:
        return None, {"note": note}
    (u, v), radius = fit["center"], fit["radius"]
    angle = np.linspace(0.0, 2.0 * np.pi, 181)
    return np.column_stack([u + radius * np.cos(angle), v + radius * np.sin(angle)]), fit


class LiveFeed:
    """Latest JPEG of the live view; ``get(after)`` waits for one newer than ``after``."""

    def __init__(self, grab, model_rim, fps: float, width_px: int) -> None:
        self._grab = grab  # () -> (H, W) uint8
        self._model_rim = model_rim  # () -> (M, 2) rim pixels of the calibration in use
        self._period_s = 1.0 / fps
        self._width_px = width_px
        self._cond = threading.Condition()
        self._jpeg: bytes | None = None
        self._sequence = 0
        self._last_wanted = 0.0
        self._thread: threading.Thread | None = None
        self._closed = False
        self.error: str | None = None
        self.fitted_rim: dict | None = None
        self._fit_polyline = None
        self._last_fit = 0.0

    def get(self, after: int, timeout_s: float = 2.0) -> tuple[int, bytes | None]:
        """(sequence, jpeg) of a frame newer than ``after``, or the current one on timeout."""
        with self._cond:
            self._last_wanted = time.monotonic()
            if not self._closed and (self._thread is None or not self._thread.is_alive()):
                self._thread = threading.Thread(target=self._run, name="live-feed", daemon=True)
                self._thread.start()
            self._cond.wait_for(lambda: self._sequence > after or self._closed, timeout_s)
            return self._sequence, self._jpeg

    def close(self) -> None:
        with self._cond:
            self._closed = True
            self._cond.notify_all()
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while True:
            start = time.monotonic()
            with self._cond:
                if self._closed or start - self._last_wanted > IDLE_STOP_S:
                    self._thread = None
                    return
            try:
                jpeg = self._render()
                error = None
            except Exception as exc:  # a device hiccup must not kill the view
                jpeg, error = None, f"{type(exc).__name__}: {exc}"
                log.warning("live frame failed: %s", error)
            with self._cond:
                self.error = error
                if jpeg is not None:
                    self._jpeg = jpeg
                    self._sequence += 1
                self._cond.notify_all()
            time.sleep(max(0.0, self._period_s - (time.monotonic() - start)))

    def _render(self) -> bytes:
        image = self._grab()
        overlays = []
        model_rim = self._model_rim()
        if model_rim is not None and len(model_rim):
            overlays.append((np.vstack([model_rim, model_rim[:1]]), "#00e060"))
        now = time.monotonic()
        if now - self._last_fit > FIT_PERIOD_S:
            self._last_fit = now
            self._fit_polyline, self.fitted_rim = fitted_rim_polyline(image)
        if self._fit_polyline is not None:
            overlays.append((self._fit_polyline, "#ff40ff"))
        return images.encode_live_jpeg(image, self._width_px, overlays)
