"""Lens distortion in the Python cameras: the unified model against cv2.omnidir.projectPoints
(OpenCV's own implementation, the peer), bearing() inverting it, the constructors' checks, and
the undistorted pixels in which epipolar_conic's conics are exact."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

import omnipolar as op
from omnipolar import calib

# cv2.omnidir and our kernel evaluate the same formula in a different order: ~1e-12 px apart.
OMNIDIR_AGREEMENT_PX = 1e-6
# Project then bearing through the Newton undistortion: exact to rounding.
ROUND_TRIP_RAD = 1e-10
ON_CONIC_PX = 1e-6

K_UNIFIED = np.array([[300.0, 0.2, 512.0], [0.0, 301.0, 510.0], [0.0, 0.0, 1.0]])
# The strongest lens of the real sets (Mei's, k1 ~ -0.3) with tangential terms of its order.
D_UNIFIED = (-0.28, 0.07, 1.2e-3, -8e-4)


def sphere(n: int, seed: int) -> np.ndarray:
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


@pytest.mark.parametrize("xi", [0.8, 1.0, 1.6])
def test_unified_with_distortion_is_cv2_omnidir_and_bearing_inverts_it(xi):
    cam = op.UnifiedCamera(xi, K_UNIFIED, distortion=D_UNIFIED)
    X = 1500.0 * sphere(20000, seed=int(10 * xi))
    u = cam.project(X)
    # Where a sensor could be (4096 px about the centre): far out the sphere model's pixels grow
    # without bound, and so would the rounding of any two implementations.
    imaged = np.all(np.isfinite(u), axis=1) & np.all(np.abs(u - 512.0) < 2048.0, axis=1)
    assert imaged.sum() > 5000, imaged.sum()
    peer, _ = cv2.omnidir.projectPoints(
        X[imaged].reshape(-1, 1, 3),
        np.zeros((3, 1)),
        np.zeros((3, 1)),
        K_UNIFIED,
        xi,
        np.array(D_UNIFIED).reshape(1, 4),
    )
    error = np.linalg.norm(u[imaged] - peer.reshape(-1, 2), axis=1)
    print(f"xi {xi}: {imaged.sum()} points, max |ours - cv2.omnidir| = {error.max():.2e} px")
    assert error.max() < OMNIDIR_AGREEMENT_PX
    # The distortion is not negligible here: it moves pixels by up to tens of pixels.
    plain = op.UnifiedCamera(xi, K_UNIFIED).project(X[imaged])
    assert np.nanmax(np.linalg.norm(plain - u[imaged], axis=1)) > 20.0
    d = X[imaged] / np.linalg.norm(X[imaged], axis=1, keepdims=True)
    bearing = cam.bearing(u[imaged])
    assert np.all(np.isfinite(bearing))
    assert np.max(np.linalg.norm(bearing - d, axis=1)) < ROUND_TRIP_RAD


def test_points_beyond_the_fold_are_not_imaged_and_cv2_would_fold_them():
    """k1 = -0.3 alone folds at r = 1.054: beyond it cv2.omnidir still returns a pixel, one that
    a nearer point also has; we return NaN there, so every pixel we give has one ray."""
    cam = op.UnifiedCamera(0.9, K_UNIFIED, distortion=(-0.3, 0.0, 0.0, 0.0))
    r_fold = math.sqrt(1.0 / 0.9)
    t = np.linspace(0.05, 2.5, 400)  # angle from the axis: radius sin t / (cos t + xi)
    X = np.column_stack([np.sin(t), np.zeros_like(t), np.cos(t)])
    radius = np.sin(t) / (np.cos(t) + 0.9)
    u = cam.project(X)
    assert np.all(np.isfinite(u[radius < 0.99 * r_fold]))
    assert np.all(np.isnan(u[radius > 1.01 * r_fold]))


@pytest.mark.parametrize(
    "bad, words",
    [
        ((0.1, 0.0, 0.0), "4 numbers"),
        ((0.1, 0.0, 0.0, 0.0, 0.0), "4 numbers"),
        ((0.1, float("nan"), 0.0, 0.0), "finite"),
        ((float("inf"), 0.0, 0.0, 0.0), "finite"),
    ],
)
def test_bad_distortion_is_a_value_error(bad, words):
    with pytest.raises(ValueError, match=words):
        op.UnifiedCamera(1.0, K_UNIFIED, distortion=bad)
    with pytest.raises(ValueError, match=words):
        op.HyperbolicCamera(28.1, 23.4, K_UNIFIED, distortion=bad)


def test_distortion_property_and_default():
    plain = op.ParabolicCamera(
        20.0, np.diag([12.0, 12.0, 1.0]) + [[0, 0, 512], [0, 0, 510], [0, 0, 0]]
    )
    assert plain.distortion == (0.0, 0.0, 0.0, 0.0)
    assert plain.lens_scale == 20.0  # the orthographic lens sees mm: its distortion is on / b
    cam = op.EllipticCamera(30.0, 20.0, K_UNIFIED, distortion=np.array([-0.1, 0.01, 1e-4, 2e-4]))
    assert cam.distortion == (-0.1, 0.01, 1e-4, 2e-4)
    assert "distortion=(-0.1" in repr(cam)
    u = np.array([[600.0, 480.0], [400.0, 700.0]])
    np.testing.assert_array_equal(plain.undistort_pixels(u), u)  # identity without distortion
    back = cam.distort_pixels(cam.undistort_pixels(u))
    np.testing.assert_allclose(back, u, atol=1e-9)


MIRRORS = {
    "hyperbolic": lambda d: op.HyperbolicCamera(
        28.1,
        23.4,
        np.array([[1300.0, 0.8, 512.3], [0, 1290.0, 509.6], [0, 0, 1]]),
        rim_radius=30.0,
        distortion=d,
    ),
    "elliptic": lambda d: op.EllipticCamera(
        30.0, 20.0, np.array([[540.0, 0.3, 511.2], [0, 536.0, 513.9], [0, 0, 1]]), distortion=d
    ),
    "parabolic": lambda d: op.ParabolicCamera(
        20.0,
        np.array([[12.0, 0.01, 512.0], [0, 12.1, 510.0], [0, 0, 1]]),
        rim_radius=40.0,
        distortion=d,
    ),
}
D_MIRROR = {
    "hyperbolic": (-0.25, 0.08, 1e-3, -2e-3),
    "elliptic": (-0.12, 0.02, 5e-4, 1e-3),
    "parabolic": (-0.03, 0.002, 3e-4, -2e-4),
}


@pytest.mark.parametrize("model", list(MIRRORS))
def test_unified_equivalent_carries_the_distortion_exactly(model):
    mirror = MIRRORS[model](D_MIRROR[model])
    unified, D = calib.unified_from_mirror(mirror)
    assert unified.distortion != (0.0, 0.0, 0.0, 0.0)
    X = 1500.0 * sphere(20000, seed=3)
    u_mirror = mirror.project(X)
    u_unified = unified.project(X @ D.T)
    imaged = np.all(np.isfinite(u_mirror), axis=1) & np.all(np.isfinite(u_unified), axis=1)
    assert imaged.sum() > 2000
    assert np.max(np.linalg.norm(u_mirror[imaged] - u_unified[imaged], axis=1)) < 1e-8
    back, _ = calib.mirror_from_unified(unified, model, mirror.mirror_params[0])
    np.testing.assert_allclose(back.distortion, mirror.distortion, rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("model", list(MIRRORS))
def test_conics_are_in_undistorted_pixels_and_arcs_in_real_ones(model):
    cam = MIRRORS[model](D_MIRROR[model])
    R = cv2.Rodrigues(np.array([0.05, -0.1, 0.3]))[0]
    t = np.array([300.0, -100.0, 40.0])
    scene = op.synthetic_scene(cam, cam, R, t, num_points=20, seed=2)
    E = op.essential_from_motion(R, t)
    conics = op.epipolar_conic(E, scene["u1_true"], cam, cam)
    u2 = scene["u2_true"]
    undistorted = cam.undistort_pixels(u2)
    on = [op.conic_distance(A, p) for A, p in zip(conics, undistorted)]
    off = [op.conic_distance(A, p) for A, p in zip(conics, u2)]
    assert max(on) < ON_CONIC_PX
    assert max(off) > 0.5  # real pixels are off the conic matrix: undistort before measuring
    arc = op.epipolar_arc(E, scene["u1_true"][0], cam, cam, R=R, t=t, samples=64)
    arc = arc[np.all(np.isfinite(arc), axis=1)]
    assert len(arc) > 20
    assert max(op.conic_distance(conics[0], cam.undistort_pixels(arc))) < ON_CONIC_PX
