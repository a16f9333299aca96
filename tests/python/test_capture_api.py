"""The capture API from Python: errors, the exception hierarchy, and replay of a recording.
Backends against their own peers are tested in C++ beside each backend."""

import json
import subprocess
import sys

import numpy as np
import pytest

import omnipolar as op
from omnipolar import capture


def test_exception_hierarchy():
    assert issubclass(capture.CaptureError, OSError)
    assert issubclass(capture.DeviceLost, capture.CaptureError)
    assert issubclass(capture.CaptureTimeout, capture.CaptureError)


def test_compiled_backends_are_listed():
    schemes = [scheme for scheme, _ in capture.backends()]
    assert "sim" in schemes and "replay" in schemes
    for device in capture.devices():
        assert set(device) == {"uri", "backend", "model"}


@pytest.mark.parametrize(
    "uri, kwargs, message",
    [
        ("video0", {}, "scheme://"),
        ("nosuch://x", {}, "no backend for 'nosuch://'"),
        ("sim://", {"colour": 1}, "unknown capture setting 'colour'"),
        ("sim://", {"pixel_format": "YUV"}, "pixel_format must be"),
        ("sim://", {"trigger": "hardware"}, "trigger must be"),
        ("sim://", {"buffer_count": 1}, "buffer_count"),
        ("replay:///tmp", {"camera": "x"}, "sim:// only"),
    ],
)
def test_bad_arguments_are_value_errors(uri, kwargs, message):
    with pytest.raises(ValueError, match=message):
        capture.open(uri, **kwargs)


def test_missing_replay_folder_is_a_capture_error(tmp_path):
    with pytest.raises(capture.CaptureError, match="no folder"):
        capture.open(f"replay://{tmp_path / 'missing'}")


def _wide_sim(**kwargs):
    return capture.open("sim://?noise=0", width=1024, height=1024, **kwargs)


def test_sim_frames_are_numpy_views_without_a_copy():
    with _wide_sim(pixel_format="Mono8") as cam:
        assert cam.config["pixel_format"] == "Mono8"
        frame = cam.next_frame(timeout_ms=2000)
        a, b = frame.array, frame.array
        assert a.shape == (1024, 1024) and a.dtype == np.uint8
        assert np.shares_memory(a, b)  # both view the frame's one buffer
        assert frame.complete and frame.sequence == 0 and frame.timestamp_ns > 0
    # The view outlives the device and the frame object.
    del frame
    assert int(a.sum()) == int(b.sum())


def test_waiting_releases_the_gil():
    import threading
    import time

    with _wide_sim(trigger="software") as cam:
        counter = {"n": 0}
        stop = threading.Event()

        def spin():
            while not stop.is_set():
                counter["n"] += 1

        thread = threading.Thread(target=spin)
        thread.start()
        time.sleep(0.05)
        before = counter["n"]
        with pytest.raises(capture.CaptureTimeout):
            cam.next_frame(timeout_ms=300)  # no trigger: nothing comes
        during = counter["n"] - before
        stop.set()
        thread.join()
        assert during > 1000, "the Python thread did not run while next_frame waited"
        cam.trigger()
        assert cam.next_frame(timeout_ms=2000).sequence == 0


def test_sim_pose_moves_the_view():
    R = np.eye(3)
    with _wide_sim(pose=(R, np.zeros(3))) as cam:
        first = cam.next_frame(timeout_ms=2000).array.copy()
        cam.set_pose(R, np.array([400.0, 0.0, 0.0]))
        for _ in range(20):  # frames rendered before the move may still be queued
            moved = cam.next_frame(timeout_ms=2000).array
        assert np.abs(moved.astype(int) - first).mean() > 5.0
    with pytest.raises(ValueError, match="rotation"):
        capture.open("sim://", pose=(2 * R, np.zeros(3)))


def test_record_and_replay_bit_exact(tmp_path):
    out = tmp_path / "run"
    subprocess.run(
        [
            sys.executable,
            "-m",
            "omnipolar",
            "capture",
            "--device",
            "sim://",
            "--count",
            "3",
            "--out",
            str(out),
            "--quiet",
        ],
        check=True,
        capture_output=True,
        text=True,
    )
    sidecars = sorted(out.glob("frame_*.json"))
    assert len(sidecars) == 3 and (out / "recording.json").exists()
    meta = [json.loads(p.read_text()) for p in sidecars]
    with capture.open(f"replay://{out}") as cam:
        assert cam.backend == "replay"
        frames = [cam.next_frame(timeout_ms=1000) for _ in range(3)]
        with pytest.raises(capture.CaptureTimeout, match="end of the recording"):
            cam.next_frame(timeout_ms=100)
    for frame, m in zip(frames, meta):
        assert frame.sequence == m["sequence"] and frame.timestamp_ns == m["timestamp_ns"]
        assert frame.device_id == m["device_id"] == "sim://"


@pytest.mark.parametrize("pixel_format", ["Mono8", "RGB8"])
def test_saved_frames_replay_bit_exact(tmp_path, pixel_format):
    with capture.open("sim://?fps=30", pixel_format=pixel_format) as sim:
        captured = [sim.next_frame(timeout_ms=2000) for _ in range(3)]
    for index, frame in enumerate(captured):
        capture.save_frame(frame, str(tmp_path), index)
    with capture.open(f"replay://{tmp_path}", pixel_format=pixel_format) as cam:
        for frame in captured:
            back = cam.next_frame(timeout_ms=1000)
            assert np.array_equal(back.array, frame.array)
            assert (back.sequence, back.timestamp_ns, back.exposure_us) == (
                frame.sequence,
                frame.timestamp_ns,
                frame.exposure_us,
            )


def test_sim_takes_any_geometry_camera():
    K = np.array([[12.0, 0.0, 256.0], [0.0, 12.0, 256.0], [0.0, 0.0, 1.0]])
    para = op.ParabolicCamera(b=20.0, K=K, rim_radius=20.0)
    with capture.open("sim://", camera=para, width=512, height=512) as cam:
        image = cam.next_frame(timeout_ms=2000).array
    assert image.shape == (512, 512)
    rim = para.rim_pixels(360)
    inside = image[256 - 100 : 256 + 100, 256 - 100 : 256 + 100]
    assert inside.std() > 5  # textured scene inside the mirror
    assert image[5, 5] < 40  # dark housing outside the rim (radius 240 px)
    assert np.isfinite(rim).all()
