"""Capture devices behind one interface, named by URI.

    from omnipolar import capture
    capture.devices()                      # [{"uri": ..., "backend": ..., "model": ...}, ...]
    with capture.open("sim://", width=1024, height=1024, pixel_format="Mono8") as cam:
        frame = cam.next_frame(timeout_ms=1000)   # raises CaptureTimeout / DeviceLost
        frame.array, frame.timestamp_ns, frame.sequence, frame.complete
        cam.stats()

URIs: sim://, aravis://<id-or-ip>, v4l2:///dev/videoN, libcamera://<id>, replay://<folder>.
"""

from omnipolar._core.capture import (
    CaptureError,
    CaptureTimeout,
    Device,
    DeviceLost,
    Frame,
    backends,
    devices,
    open,
    save_frame,
)

__all__ = [
    "CaptureError",
    "CaptureTimeout",
    "Device",
    "DeviceLost",
    "Frame",
    "backends",
    "devices",
    "open",
    "save_frame",
]
