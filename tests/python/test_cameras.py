"""Camera models through the Python API: shapes, round trips over the whole mirror, errors."""

import numpy as np
import pytest

import omnipolar as op
from conftest import CAMERAS, intrinsics

# Pixels are ~1e3: a round trip through bearings keeps ~1e-9 px (C++ tests hold the same).
PIXEL_TOL = 1e-8


def random_directions(n, seed):
    d = np.random.default_rng(seed).normal(size=(n, 3))
    return d / np.linalg.norm(d, axis=1, keepdims=True)


def test_public_names_are_exported():
    namespace = {}
    exec("from omnipolar import *", namespace)
    for name in [
        "HyperbolicCamera",
        "EllipticCamera",
        "ParabolicCamera",
        "UnifiedCamera",
        "essential_from_motion",
        "estimate_essential",
        "epipolar_conic",
        "epipoles",
        "conic_kind",
        "conic_distance",
        "epipolar_arc",
        "synthetic_scene",
    ]:
        assert name in namespace, name


def test_round_trip_over_the_whole_sphere(camera):
    d = random_directions(20000, seed=1)
    u = camera.project(2000.0 * d)
    imaged = np.isfinite(u).all(axis=1)
    assert imaged.sum() > 2000
    # Rays past 90 degrees from the axis the camera faces are part of the test.
    facing = 1.0 if camera.model == "unified" else -1.0
    assert (facing * d[imaged, 2] < 0).sum() > 100
    bearing = camera.bearing(u[imaged])
    np.testing.assert_allclose(bearing, d[imaged], atol=1e-11)
    back = camera.project(bearing)
    scale = np.maximum(1.0, np.linalg.norm(u[imaged], axis=1) / 1e3)
    assert (np.linalg.norm(back - u[imaged], axis=1) / scale).max() < PIXEL_TOL
    # Not imaged is NaN, never garbage.
    assert np.isnan(u[~imaged]).all()


def test_shapes_of_one_point_and_a_batch(camera):
    X = np.array([300.0, 100.0, -200.0])
    if camera.model == "unified":
        X[2] = 200.0
    assert camera.project(X).shape == (2,)
    assert camera.project(X[None]).shape == (1, 2)
    assert camera.project(np.zeros((0, 3))).shape == (0, 2)
    u = camera.project(X)
    assert camera.backproject(u).shape == (3,)
    assert camera.bearing(u[None]).shape == (1, 3)
    m = camera.mirror_point(X)
    np.testing.assert_allclose(camera.backproject(u), m, rtol=1e-11, atol=1e-11)
    # Lists and integer arrays are converted.
    assert camera.project(X.tolist()).shape == (2,)


def test_mirror_points_lie_on_the_paper_quadrics():
    h = CAMERAS["hyperbolic"]()
    m = h.mirror_point(np.array([[500.0, -300.0, -100.0], [0.0, 1e-9, -1.0]]))
    e = np.hypot(28.1, 23.4)
    np.testing.assert_allclose(
        (m[:, 2] + e) ** 2 / 28.1**2 - (m[:, :2] ** 2).sum(1) / 23.4**2, 1.0, atol=1e-12
    )
    assert (m[:, 2] + e > 0).all()  # the sheet around F
    p = CAMERAS["parabolic"]()
    m = p.mirror_point(np.array([[500.0, -300.0, 100.0]]))
    np.testing.assert_allclose(m[:, 2], (m[:, :2] ** 2).sum(1) / 40.0 - 10.0, atol=1e-12)
    el = CAMERAS["elliptic"]()
    X = np.array([300.0, 100.0, -200.0])
    assert np.dot(el.mirror_point(X), X) < 0  # behind F: lambda < 0
    np.testing.assert_allclose(el.bearing(el.project(X)), X / np.linalg.norm(X), atol=1e-12)


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: op.EllipticCamera(a=20.0, b=30.0, K=intrinsics(500)), "b < a"),
        (lambda: op.HyperbolicCamera(a=-1.0, b=23.4, K=intrinsics(500)), "> 0"),
        (
            lambda: op.HyperbolicCamera(a=28.1, b=23.4, K=np.eye(3), Rc=np.diag([1.0, 1.0, 1.1])),
            "rotation",
        ),
        (
            lambda: op.HyperbolicCamera(a=28.1, b=23.4, K=np.eye(3), Rc=np.diag([1.0, -1.0, 1.0])),
            "det",
        ),
        (
            lambda: op.ParabolicCamera(
                b=20.0, K=intrinsics(10), Rc=np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]])
            ),
            "about",
        ),
        (lambda: op.HyperbolicCamera(a=28.1, b=23.4, K=np.eye(2)), r"shape \(3, 3\), got \(2, 2\)"),
        (lambda: op.HyperbolicCamera(a=28.1, b=23.4, K=np.full((3, 3), np.nan)), "finite"),
        (lambda: op.HyperbolicCamera(a=28.1, b=23.4, K=intrinsics(500), rim_radius=0.0), "rim"),
        (lambda: op.UnifiedCamera(xi=-0.5, K=intrinsics(300)), "xi"),
    ],
)
def test_bad_parameters_raise_value_error_naming_expected_and_actual(make, message):
    with pytest.raises(ValueError, match=message):
        make()


def test_bad_points_raise_value_error(camera):
    with pytest.raises(ValueError, match=r"shape \(N, 3\) or \(3,\), got \(4, 2\)"):
        camera.project(np.zeros((4, 2)))
    with pytest.raises(ValueError, match=r"shape \(N, 2\) or \(2,\), got \(3,\)"):
        camera.bearing(np.zeros(3))
    with pytest.raises(ValueError, match="finite.*row 1"):
        camera.bearing(np.array([[500.0, 500.0], [np.nan, 1.0]]))
    with pytest.raises(ValueError, match="array of numbers"):
        camera.project("not points")


def test_rim_pixels_are_a_circle_for_the_aligned_hyperbolic_camera():
    cam = op.HyperbolicCamera(a=28.1, b=23.4, K=intrinsics(1300, c=(511.5, 511.5)), rim_radius=30.0)
    rim = cam.rim_pixels(90)
    radius = np.linalg.norm(rim - [511.5, 511.5], axis=1)
    # The rim at r = 30 mm lies at z = a sqrt(1 + r^2/b^2) - e, seen from F' at depth z + 2e.
    e = np.hypot(28.1, 23.4)
    z = 28.1 * np.sqrt(1 + 30.0**2 / 23.4**2) - e
    np.testing.assert_allclose(radius, 1300 * 30.0 / (z + 2 * e), rtol=1e-12)
    assert op.UnifiedCamera(xi=1.0, K=intrinsics(300)).rim_pixels().shape == (0, 2)
