"""The two-view pipeline on frames the simulator renders from known rig poses (the truth), and
on manual correspondences from synthetic scenes."""

from __future__ import annotations

import json

import numpy as np
import pytest

import omnipolar as op
from omnipolar import pipeline
from omnipolar.app.lab import open_lab
from omnipolar.cameras import paper_camera
from omnipolar.metrics import angle_deg, rotation_error_deg


@pytest.fixture(scope="module")
def bench_pair():
    """Frames A and B of the sim room from the emulated rig, and the rig's motion."""
    with open_lab() as lab:
        lab.home()
        lab.move(rail_mm=100.0, turntable_deg=10.0)
        a = lab.capture()
        lab.move(rail_mm=250.0, turntable_deg=25.0)
        b = lab.capture()
        R, t = lab.rig_motion(a.position, b.position)
        return a.image, b.image, lab.camera, R, t


def test_a_rendered_pair_gives_the_rigs_motion(bench_pair):
    image_a, image_b, cam, R_rig, t_rig = bench_pair
    points = np.array([[300.0, 420.0], [700.0, 300.0]])
    result = pipeline.estimate_pair(image_a, image_b, cam, cam, points=points)
    # The sim renders with 1 grey level of noise and bilinear texture sampling; features are
    # localised to a fraction of a pixel, so with hundreds of inliers the motion is good to
    # a few hundredths of a degree; 0.3 deg leaves room for texture-dependent bias.
    assert result.num_inliers >= 100, result.num_inliers
    assert rotation_error_deg(result.R, R_rig) < 0.3
    assert angle_deg(result.t, t_rig) < 1.0
    assert result.median_residual_px < 0.7
    # The covariance is a real 5x5 SPD matrix, and the stated sigmas follow from it.
    assert result.covariance.shape == (5, 5)
    assert np.all(np.linalg.eigvalsh(result.covariance) > 0)
    assert 0 < result.sigma_rotation_deg < 0.3
    assert set(result.timings_ms) == {"features", "robust", "refine", "conics", "total"}
    # The conics are those of the refined E, and the arcs lie on them (in undistorted pixels,
    # the same as the real ones for this camera without distortion).
    assert result.conics.shape == (2, 3, 3)
    for A, arc in zip(result.conics, result.arcs):
        finite = arc[np.isfinite(arc).all(axis=1)]
        assert len(finite) > 10
        assert np.max(op.conic_distance(A, cam.undistort_pixels(finite))) < 1e-6
    json.dumps(result.to_dict())  # JSON-able: NaN turned into null


def test_manual_correspondences_go_through_the_same_estimator():
    cam = paper_camera()
    angle = np.radians(12.0)
    R = np.array([[np.cos(angle), np.sin(angle), 0], [-np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    t = np.array([200.0, 50.0, 10.0])
    scene = op.synthetic_scene(
        cam,
        cam,
        R,
        t,
        num_points=40,
        noise_px=0.3,
        outlier_fraction=0.2,
        seed=3,
        image_size=(1024, 1024),
    )
    result = pipeline.estimate_pair(None, None, cam, cam, matches=(scene["u1"], scene["u2"]))
    assert result.manual and result.timings_ms["features"] == 0.0
    assert rotation_error_deg(result.R, R) < 0.5
    assert angle_deg(result.t, t) < 3.0
    # Every true outlier is rejected by the 2 px threshold (outliers are placed far off).
    assert not np.any(result.inliers & ~scene["inlier"])


@pytest.mark.parametrize(
    "matches, message",
    [
        ((np.zeros((5, 2)), np.zeros((5, 2))), "at least 8"),
        ((np.zeros((10, 2)), np.zeros((9, 2))), "as many rows"),
        ((np.zeros((10, 3)), np.zeros((10, 3))), r"\(N, 2\)"),
        ((np.full((10, 2), np.nan), np.zeros((10, 2))), "non-finite"),
        ("not a pair", "pair"),
    ],
)
def test_bad_manual_matches_are_clear_errors(matches, message):
    cam = paper_camera()
    with pytest.raises(ValueError, match=message):
        pipeline.estimate_pair(None, None, cam, cam, matches=matches)


def test_two_identical_frames_are_a_pair_error(bench_pair):
    image_a, _, cam, _, _ = bench_pair
    with pytest.raises(pipeline.PairError):
        pipeline.estimate_pair(image_a, image_a, cam, cam)


def test_a_pure_rotation_is_a_pair_error_naming_the_baseline():
    cam = paper_camera()
    angle = np.radians(20.0)
    R = np.array([[np.cos(angle), np.sin(angle), 0], [-np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    scene = op.synthetic_scene(
        cam, cam, R, np.zeros(3), num_points=60, noise_px=0.3, seed=5, image_size=(1024, 1024)
    )
    with pytest.raises(pipeline.PairError, match="no baseline"):
        pipeline.estimate_pair(None, None, cam, cam, matches=(scene["u1"], scene["u2"]))
