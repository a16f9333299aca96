"""sim:// with a true camera that is not the believed one, from Python: its frames carry the
truth (frame_meta), bad values are ValueErrors naming the parameter, and the misplacement
shows in the image where the model puts it."""

from __future__ import annotations

import json

import numpy as np
import pytest

import omnipolar as op
from omnipolar import calib, capture
from omnipolar.cameras import paper_camera


def one_frame(uri: str, **settings):
    with capture.open(uri, camera=paper_camera(), trigger="software", **settings) as device:
        device.trigger()
        frame = device.next_frame(timeout_ms=30000)
        return frame.array.copy(), device.frame_meta(frame.sequence)


def test_frames_carry_the_true_misplacement_and_lens():
    image, meta = one_frame(
        "sim://?fps=0&offset_mm=0.8,-0.6,1.5&tilt_deg=0.5,-0.3&distortion=-0.05,0,0.001,0"
    )
    assert meta["exact"] is False
    assert meta["offset_mm"].tolist() == [0.8, -0.6, 1.5]
    assert np.allclose(meta["tilt_deg"], [0.5, -0.3], atol=1e-12)
    assert meta["distortion"].tolist() == [-0.05, 0.0, 0.001, 0.0]
    assert meta["camera"]["model"] == "hyperbolic" and meta["camera"]["params"] == [28.1, 23.4]
    assert meta["camera_radius_mm"] == pytest.approx(
        2 * np.hypot(28.1, 23.4) * np.tan(np.radians(12))
    )
    assert np.array_equal(meta["R"], np.eye(3)) and np.array_equal(meta["t"], np.zeros(3))
    _, exact = one_frame("sim://?fps=0")
    assert exact["exact"] is True and exact["offset_mm"].tolist() == [0.0, 0.0, 0.0]


def test_a_believed_lens_stays_the_true_lens_unless_the_uri_names_another():
    """An offset-only bench for a believed camera with a lens renders through that lens (the
    truth's offset on top of it), the same bench with the URI's distortion through the URI's."""
    lens = (-0.05, 0.01, 0.001, -0.001)
    cam = paper_camera()
    with_lens = op.HyperbolicCamera(*cam.mirror_params, K=cam.K, rim_radius=30.0, distortion=lens)

    def frame(uri, camera):
        with capture.open(uri, camera=camera, trigger="software") as device:
            device.trigger()
            f = device.next_frame(timeout_ms=30000)
            return f.array.copy(), device.frame_meta(f.sequence)

    uri = "sim://?fps=0&offset_mm=0.3,0,0"
    image, meta = frame(uri, with_lens)
    assert meta["distortion"].tolist() == list(lens)
    bare, bare_meta = frame(uri, cam)
    assert bare_meta["distortion"].tolist() == [0.0] * 4
    assert np.mean(np.abs(image.astype(float) - bare)) > 1.0  # the lens moved the picture
    _, named = frame(uri + "&distortion=-0.02,0,0,0", with_lens)
    assert named["distortion"].tolist() == [-0.02, 0.0, 0.0, 0.0]


def distances_to(curve: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Each point's distance to the closed polyline `curve` (dense: the chords' sag is tiny)."""
    a, b = curve, np.roll(curve, -1, axis=0)
    ab = b - a
    t = np.clip(np.einsum("pkj,kj->pk", points[:, None] - a, ab) / np.sum(ab**2, axis=1), 0, 1)
    foot = a + t[..., None] * ab
    return np.min(np.hypot(*(points[:, None] - foot).transpose(2, 0, 1)), axis=1)


def test_the_misplaced_rim_is_where_the_model_puts_it():
    from omnipolar import _core

    offset, tilt = np.array([1.5, -1.0, 2.0]), np.radians([0.6, -0.4])
    image, _ = one_frame("sim://?fps=0&noise=1&offset_mm=1.5,-1,2&tilt_deg=0.6,-0.4")
    rim = calib.fit_rim(image, ellipse=True)
    curves = _core.calib._misplaced_curves(paper_camera(), offset, tilt, None, 0.0, 3600)
    # The edge points found in the rendered frame lie on the alignment model's rim (the
    # one-ray-a-pixel staircase leaves ~0.2 px each), and far from the exact camera's.
    assert np.sqrt(np.mean(distances_to(curves["rim"], rim.points) ** 2)) < 0.3
    exact = _core.calib._misplaced_curves(paper_camera(), None, None, None, 0.0, 3600)
    assert np.median(distances_to(exact["rim"], rim.points)) > 5.0


@pytest.mark.parametrize(
    "uri, name",
    [
        ("sim://?offset_mm=nan,0,0", "offset_mm"),
        ("sim://?tilt_deg=10,0", "tilt_deg"),
        ("sim://?tilt_deg=0,-15", "tilt_deg"),
        ("sim://?offset_mm=0,45,0", "offset_mm"),  # the mirror's vertex leaves the frame
        ("sim://?distortion=-3,0,0,0", "distortion"),  # folds over inside the rim
        ("sim://?distortion=1,2", "distortion"),
        ("sim://?camera=/no/such/camera.json", "camera"),
    ],
)
def test_bad_truth_is_a_value_error_naming_the_parameter(uri, name):
    with pytest.raises(ValueError, match=name):
        capture.open(uri, camera=paper_camera())


def test_a_camera_record_is_the_true_camera(tmp_path):
    record = {
        "format": "omnipolar-camera",
        "version": 1,
        "model": "hyperbolic",
        "parameters": {"a_mm": 28.1, "b_mm": 23.4},
        "K": [[1320.0, 0.0, 515.0], [0.0, 1315.0, 508.0], [0.0, 0.0, 1.0]],
        "Rc": np.eye(3).tolist(),
        "distortion": {"model": "radtan", "k1": 0.0, "k2": 0.0, "p1": 0.0, "p2": 0.0},
        "rim_radius_mm": 30.0,
        "image_size_px": [1024, 1024],
        "rim_circle_px": None,
    }
    path = tmp_path / "camera.json"
    path.write_text(json.dumps(record))
    image, meta = one_frame(f"sim://?fps=0&camera={path}")
    assert meta["camera_file"] == str(path)
    assert meta["camera"]["K"][0, 0] == 1320.0
    # Rendered by that camera: its rim is centred on its own principal point.
    rim = calib.fit_rim(image)
    assert np.hypot(*(rim.center - [515.0, 508.0])) < 0.2, rim
