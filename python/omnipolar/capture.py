"""Capture devices behind one interface, named by URI.

    from omnipolar import capture
    capture.devices()                      # [{"uri": ..., "backend": ..., "model": ...}, ...]
    with capture.open("sim://", width=1024, height=1024, pixel_format="Mono8") as cam:
        frame = cam.next_frame(timeout_ms=1000)   # raises CaptureTimeout / DeviceLost
        frame.array, frame.timestamp_ns, frame.sequence, frame.complete
        cam.stats()
        cam.frame_meta(frame.sequence)   # sim:// only: its pose and the true camera

sim:// renders the believed camera exactly by default; offset_mm, tilt_deg, distortion and
camera=FILE make the true camera differ from it (capture/sim/sim_truth.h), and frame_meta says
what the frame was made by. sim_boards(scene) lists the sim's checkerboards (world frame).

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
    sim_boards,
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
    "sim_boards",
]
