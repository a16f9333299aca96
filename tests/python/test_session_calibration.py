"""`omnipolar session --calibration FILE`: the camera record is the lab's camera, so the sim
renders through it (here a lens with strong distortion) and the pipeline computes E with it; the
motion must agree with the rig's as well as with the default camera."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

import omnipolar as op

# The default session's bounds (tests/python/test_session.py): hundreds of sub-pixel matches.
ROTATION_TOLERANCE_DEG = 0.3
TRANSLATION_TOLERANCE_DEG = 1.0


K = np.array([[1300.0, 0.0, 511.5], [0.0, 1300.0, 511.5], [0.0, 0.0, 1.0]])
LENS = (-0.25, 0.08, 1e-3, -2e-3)


def unified_with_a_lens():
    """The paper's camera as calibrate's default model writes it: unified, with no rim."""
    from omnipolar import calib

    unified = calib.unified_from_mirror(op.HyperbolicCamera(28.1, 23.4, K))[0]
    return op.UnifiedCamera(unified.xi, unified.K, distortion=(-0.01, 0.0, 1e-4, -2e-4))


@pytest.mark.parametrize(
    "make_camera",
    [
        lambda: op.HyperbolicCamera(28.1, 23.4, K, rim_radius=30.0, distortion=LENS),
        unified_with_a_lens,  # no rim: the session once picked its conics' pixels as NaN
    ],
    ids=["hyperbolic-with-rim", "unified-without-rim"],
)
def test_the_session_uses_the_calibration_it_is_given(tmp_path, make_camera):
    cam = make_camera()
    path = tmp_path / "camera.json"
    op.save_camera(cam, path, image_size=(1024, 1024))
    out = tmp_path / "session"
    run = subprocess.run(
        [
            sys.executable,
            "-m",
            "omnipolar",
            "session",
            "--calibration",
            str(path),
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert run.returncode == 0, run.stderr
    report = json.loads((out / "report.json").read_text())
    assert report["camera"] == json.loads(path.read_text())  # E was computed with this camera
    assert report["rotation_error_deg"] < ROTATION_TOLERANCE_DEG
    assert report["translation_error_deg"] < TRANSLATION_TOLERANCE_DEG
    assert report["inliers"] >= 100


def test_a_bad_calibration_file_is_a_usage_error(tmp_path):
    path = tmp_path / "camera.json"
    path.write_text(json.dumps({"format": "omnipolar-camera", "version": 1, "model": "hyperbolic"}))
    run = subprocess.run(
        [sys.executable, "-m", "omnipolar", "session", "--calibration", str(path)],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert run.returncode == 2
    assert "omnipolar session: error:" in run.stderr and "missing" in run.stderr
