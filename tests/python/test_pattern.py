"""The Fig. 7 pattern (calib.render_pattern / draw_pattern) and the camera-to-mirror
alignment (calib.align) on synthetic data whose misplacement is known."""

from __future__ import annotations

import numpy as np
import pytest

import omnipolar as op
from omnipolar import calib

K = np.array([[1235.0, 0.0, 511.5], [0.0, 1235.0, 511.5], [0.0, 0.0, 1.0]])


def paper_camera():
    return op.HyperbolicCamera(a=28.1, b=23.4, K=K, Rc=np.eye(3), rim_radius=30.0)


def test_pattern_curves_have_their_elevation_and_azimuth():
    cam = paper_camera()
    pattern = calib.render_pattern(cam, elevations_deg=[-40, -10, 20], azimuths_deg=[0, 90])
    assert len(pattern.rim) == 1 and pattern.rim[0].shape[1] == 2
    for line, e in zip(pattern.elevation_circles, pattern.elevation_of_circle_deg):
        d = cam.bearing(line)
        # Round trip of the projection: ~1e-9 rad.
        np.testing.assert_allclose(np.degrees(np.arcsin(d[:, 2])), e, atol=1e-7)
    for line, a in zip(pattern.azimuth_lines, pattern.azimuth_of_line_deg):
        d = cam.bearing(line)
        az = np.degrees(np.arctan2(d[:, 1], d[:, 0]))
        np.testing.assert_allclose(np.remainder(az - a + 180, 360) - 180, 0, atol=1e-7)
    assert "Pattern(" in repr(pattern)


def test_misplaced_pattern_moves_and_draws():
    cam = paper_camera()
    centred = calib.render_pattern(cam)
    moved = calib.render_pattern(cam, offset_mm=[0.5, 0, 0], tilt_rad=[0, 0])
    shift = moved.rim[0].mean(0) - centred.rim[0].mean(0)
    # 0.5 mm sideways at ~82 mm from the rim plane, f = 1235 px: ~7.5 px the other way.
    assert shift[0] == pytest.approx(-1235 * 0.5 / 82.3, rel=0.05)
    image = np.zeros((1024, 1024), np.uint8)
    drawn = calib.draw_pattern(image, cam, thickness=2)
    assert drawn.shape == (1024, 1024, 3) and drawn.dtype == np.uint8
    u, v = np.round(centred.rim[0][0]).astype(int)
    assert drawn[v, u, 0] > 100 and drawn[v, u, 2] < 60  # red rim (RGB)
    with pytest.raises(ValueError, match="offset_mm"):
        calib.render_pattern(cam, offset_mm=[1, 2])
    para = op.ParabolicCamera(
        b=20.0, K=np.array([[300.0, 0, 512], [0, 300, 512], [0, 0, 1]]), rim_radius=40.0
    )
    with pytest.raises(ValueError, match="hyperbolic or elliptic"):
        calib.render_pattern(para, offset_mm=[0, 0, 0.1])


def targets():
    e, a = np.meshgrid(np.radians(np.arange(-50, 11, 15)), np.radians(np.arange(0, 360, 30)))
    e, a = e.ravel(), a.ravel()
    return np.c_[np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)]


TRUE_OFFSET_MM = np.array([0.3, -0.2, -0.4])
TRUE_TILT_DEG = np.array([0.2, -0.1])


def test_align_recovers_a_known_misplacement_from_a_rendered_frame():
    cam = paper_camera()
    rng = np.random.default_rng(12)
    tilt = np.radians(TRUE_TILT_DEG)
    # The frame: the misplaced camera's rim, rendered as an image (its exact ellipse is the
    # one through the misplaced rim pixels), fitted as a live frame would be.
    rim_px = calib.render_pattern(cam, offset_mm=TRUE_OFFSET_MM, tilt_rad=tilt, samples=720).rim[0]
    import cv2

    (u, v), (w, h), angle = cv2.fitEllipse(rim_px.astype(np.float32))
    a, b = max(w, h) / 2, min(w, h) / 2
    angle = np.radians(angle if w >= h else angle + 90)
    angle = (angle + np.pi / 2) % np.pi - np.pi / 2
    frame = calib.render_rim_image(1024, 1024, (u, v), a, semi_minor=b, angle_rad=angle, seed=3)
    rim = calib.fit_rim(frame, ellipse=True)
    # Targets at known directions, detected with 0.2 px noise.
    dirs = targets()
    px = calib.project_misplaced(cam, dirs, TRUE_OFFSET_MM, tilt)
    keep = np.all(np.isfinite(px), axis=1)
    px = px[keep] + rng.normal(0, 0.2, (keep.sum(), 2))
    result = calib.align(
        cam, rim, feature_pixels=px, feature_directions=dirs[keep], feature_sigma_px=0.2
    )
    assert result.usable, result.message
    # 0.05 mm and 0.03 deg: well below what an assembler can set by hand, and 4-10 sigma of
    # the covariance here.
    np.testing.assert_allclose(result.offset_mm, TRUE_OFFSET_MM, atol=0.05)
    np.testing.assert_allclose(result.tilt_deg, TRUE_TILT_DEG, atol=0.03)
    assert np.all(result.offset_sigma_mm < 0.05)
    assert any("towards the mirror" in line for line in result.advice), result.advice
    assert "Alignment(" in repr(result)


def test_rim_alone_reports_what_it_cannot_tell():
    cam = paper_camera()
    rim_px = calib.render_pattern(
        cam, offset_mm=TRUE_OFFSET_MM, tilt_rad=np.radians(TRUE_TILT_DEG), samples=720
    ).rim[0]
    frame = calib.render_rim_image(
        1024, 1024, rim_px.mean(0), float(np.hypot(*(rim_px - rim_px.mean(0)).T).mean()), seed=5
    )
    result = calib.align(cam, frame)  # an image: fitted here
    # Axial offset from the rim's size: good to ~0.01 mm; lateral vs tilt: undetermined.
    assert result.offset_mm[2] == pytest.approx(TRUE_OFFSET_MM[2], abs=0.02)
    assert result.offset_sigma_mm[0] > 0.5


def test_align_argument_errors():
    cam = paper_camera()
    with pytest.raises(ValueError, match="needs the rim"):
        calib.align(cam)
    with pytest.raises(ValueError, match="go together"):
        calib.align(cam, feature_pixels=np.zeros((3, 2)))
    with pytest.raises(ValueError, match="rows"):
        calib.align(cam, feature_pixels=np.zeros((4, 2)), feature_directions=np.ones((3, 3)))
