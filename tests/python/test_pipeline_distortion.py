"""The pipeline with a distorted camera: correspondences of a synthetic scene imaged through a
lens with radial-tangential distortion. With the true (distorted) camera the residuals are at
the noise level and R, t come back; with the distortion ignored (the same camera without it)
they are measurably worse. The conics the pipeline returns are in undistorted pixels, the arcs
and epipoles in real ones."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

import omnipolar as op
from omnipolar import pipeline
from omnipolar.metrics import angle_deg, rotation_error_deg

K = np.array([[1300.0, 0.0, 511.5], [0.0, 1300.0, 511.5], [0.0, 0.0, 1.0]])
# A barrel lens of the strength the real sets fit: ~17 px at the paper mirror's rim.
DISTORTION = (-0.25, 0.08, 1e-3, -2e-3)
NOISE_PX = 0.3
# The Sampson error of a pair with N(0, s^2) pixel noise on all four coordinates is N(0, s^2)
# to first order: its median |r| is 0.674 s = 0.20 px. 0.3 px allows for the finite sample and
# the fitted motion; a model error of the distortion's size (pixels) fails it.
NOISE_LEVEL_MEDIAN_PX = 0.3
# 400 pairs at 0.3 px through a 1300 px lens: the motion to ~0.02 deg (the refinement's sigmas);
# 10x that still catches a wrong model of the lens.
ROTATION_TOLERANCE_DEG = 0.2
TRANSLATION_TOLERANCE_DEG = 1.0


def cameras():
    true = op.HyperbolicCamera(28.1, 23.4, K, rim_radius=30.0, distortion=DISTORTION)
    ignored = op.HyperbolicCamera(28.1, 23.4, K, rim_radius=30.0)  # the lens taken as perfect
    return true, ignored


@pytest.fixture(scope="module")
def scene():
    """A motion that tilts the mirror axis (20 deg about a mostly horizontal axis). A rotation
    about the axis alone would hide most of a symmetric radial distortion: it keeps every
    elevation, so both images' elevation errors agree and the epipolar geometry absorbs them
    (measured: 0.189 px against 0.205 px of median residual for 15 deg about z)."""
    true, _ = cameras()
    axis = np.array([1.0, 0.3, 0.2]) / np.linalg.norm([1.0, 0.3, 0.2])
    R = cv2.Rodrigues(axis * np.radians(20.0))[0]
    t = np.array([150.0, 40.0, 60.0])
    return op.synthetic_scene(
        true,
        true,
        R,
        t,
        num_points=400,
        noise_px=NOISE_PX,
        outlier_fraction=0.1,
        seed=7,
        image_size=(1024, 1024),
    )


def test_the_true_distorted_camera_gives_noise_level_residuals_and_the_motion(scene):
    true, ignored = cameras()
    matches = (scene["u1"], scene["u2"])
    good = pipeline.estimate_pair(None, None, true, true, matches=matches, points=scene["u1"][:3])
    bad = pipeline.estimate_pair(None, None, ignored, ignored, matches=matches)
    numbers = {
        name: (
            r.median_residual_px,
            rotation_error_deg(r.R, scene["R"]),
            angle_deg(r.t, scene["t"]),
            r.num_inliers,
        )
        for name, r in (("true camera", good), ("distortion ignored", bad))
    }
    for name, (median, rot, trans, inliers) in numbers.items():
        print(
            f"{name}: median residual {median:.3f} px, rotation error {rot:.4f} deg, "
            f"translation error {trans:.3f} deg, {inliers} inliers of {len(scene['u1'])}"
        )
    median, rot, trans, inliers = numbers["true camera"]
    assert median < NOISE_LEVEL_MEDIAN_PX
    assert rot < ROTATION_TOLERANCE_DEG and trans < TRANSLATION_TOLERANCE_DEG
    # Every true outlier rejected, nearly every inlier kept.
    assert not np.any(good.inliers & ~scene["inlier"])
    assert inliers >= 0.95 * scene["inlier"].sum()
    # Ignoring the lens is measurably worse (measured: median 0.335 against 0.188 px, rotation
    # 0.42 against 0.007 deg, translation 1.5 against 0.11 deg, 345 against 373 inliers): the
    # residuals are no longer the noise and the motion is off by many of its sigmas.
    median_bad, rot_bad, trans_bad, inliers_bad = numbers["distortion ignored"]
    assert median_bad > 1.4 * median
    assert rot_bad > ROTATION_TOLERANCE_DEG and rot_bad > 10.0 * rot
    assert trans_bad > TRANSLATION_TOLERANCE_DEG
    assert inliers_bad < inliers


def test_conics_in_undistorted_pixels_arcs_and_epipoles_in_real_ones(scene):
    true, _ = cameras()
    inlier = scene["inlier"]
    u1, u2 = scene["u1_true"][inlier], scene["u2_true"][inlier]
    result = pipeline.estimate_pair(
        None, None, true, true, matches=(scene["u1"], scene["u2"]), points=u1[:5]
    )
    real_offsets = []
    for A, arc, target in zip(result.conics, result.arcs, u2[:5]):
        # The match lies on its conic once undistorted, to the motion's error (~0.1 px).
        assert op.conic_distance(A, true.undistort_pixels(target)) < 0.5
        finite = arc[np.isfinite(arc).all(axis=1)]
        assert len(finite) > 10
        # The arc is drawn in real pixels: undistorted, it lies on the conic matrix.
        assert np.max(op.conic_distance(A, true.undistort_pixels(finite))) < 1e-6
        real_offsets.append(np.max(op.conic_distance(A, finite)))
    # ...and the real pixels themselves do not (the distortion moves them off it, except where
    # a conic runs radially, along the distortion's own direction).
    assert max(real_offsets) > 1.0, real_offsets
    # The epipoles are images of the baseline through the real (distorted) lens.
    direction = -(result.R @ result.t)
    expected = true.project(np.vstack([direction, -direction]))
    got = result.epipoles_b
    checked = 0
    for row in range(2):
        if np.all(np.isfinite(expected[row])):
            checked += 1
            assert np.nanmin(np.linalg.norm(got - expected[row], axis=1)) < 1e-6
    assert checked >= 1  # the baseline is imaged: the camera sees below its horizon
