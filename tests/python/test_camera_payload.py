"""The form in which a camera travels to batch workers: the camera record, lens included, and
the plain form of sweeps recorded before the record, still read."""

from __future__ import annotations

import json

import numpy as np
import pytest

import omnipolar as op
from omnipolar.app.camera_payload import camera_from_payload, camera_payload, scaled_camera
from omnipolar.cameras import paper_camera

POINTS = np.array([[1000.0, 200.0, -300.0], [-400.0, 900.0, 100.0], [300.0, -800.0, -900.0]])


def test_a_distorted_camera_travels_as_its_record():
    cam = op.HyperbolicCamera(
        28.1, 23.4, paper_camera().K, rim_radius=30.0, distortion=(-0.05, 0.01, 1e-3, -1e-3)
    )
    payload = json.loads(json.dumps(camera_payload(cam, image_size=(1024, 1024))))
    assert payload["format"] == "omnipolar-camera" and payload["image_size_px"] == [1024, 1024]
    back = camera_from_payload(payload)
    assert back.distortion == pytest.approx(cam.distortion, abs=0)
    np.testing.assert_array_equal(back.project(POINTS), cam.project(POINTS))


def test_an_older_sweeps_plain_payload_still_reads():
    cam = paper_camera()
    plain = {
        "model": "hyperbolic",
        "mirror_params": list(cam.mirror_params),
        "K": np.asarray(cam.K).tolist(),
        "Rc": np.eye(3).tolist(),
        "rim_radius": cam.rim_radius,
    }
    np.testing.assert_array_equal(camera_from_payload(plain).project(POINTS), cam.project(POINTS))
    with pytest.raises(ValueError, match="model must be one of"):
        camera_from_payload({"model": "fisheye"})


def test_a_scaled_camera_keeps_its_lens():
    cam = op.HyperbolicCamera(
        28.1, 23.4, paper_camera().K, rim_radius=30.0, distortion=(-0.05, 0.01, 1e-3, -1e-3)
    )
    half = scaled_camera(cam, 0.5)
    # Pixel centres at integers: u' = (u + 0.5) / 2 - 0.5.
    np.testing.assert_allclose(
        half.project(POINTS), (cam.project(POINTS) + 0.5) / 2 - 0.5, atol=1e-9
    )
