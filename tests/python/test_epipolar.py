"""E, epipolar conics, epipoles, arcs and conic kinds through the Python API, on synthetic
scenes with known ground truth."""

import itertools

import numpy as np
import pytest

import omnipolar as op
from conftest import CAMERAS, intrinsics, rotation

ON_CONIC_PX = 1e-6


def sign_free(A, B):
    A, B = A / np.linalg.norm(A), B / np.linalg.norm(B)
    return min(np.linalg.norm(A - B), np.linalg.norm(A + B))


@pytest.mark.parametrize("name1, name2", list(itertools.product(sorted(CAMERAS), repeat=2)))
def test_correspondences_and_epipoles_on_their_conics(name1, name2, motion):
    cam1, cam2 = CAMERAS[name1](), CAMERAS[name2]()
    R, t = motion
    scene = op.synthetic_scene(cam1, cam2, R, t, num_points=50, seed=3)
    E = op.essential_from_motion(R, t)
    conics = op.epipolar_conic(E, scene["u1_true"], cam1, cam2)
    assert conics.shape == (50, 3, 3)
    np.testing.assert_allclose(conics, conics.transpose(0, 2, 1), atol=1e-15)
    np.testing.assert_allclose(np.linalg.norm(conics, axis=(1, 2)), 1.0, atol=1e-12)
    e1, e2 = op.epipoles(E, cam1, cam2)
    assert e1.shape == e2.shape == (2, 2)
    checked = 0
    for A, u2 in zip(conics, scene["u2_true"]):
        assert op.conic_distance(A, u2) < ON_CONIC_PX
        for e in e2[np.isfinite(e2).all(axis=1)]:
            assert op.conic_distance(A, e) < ON_CONIC_PX
            checked += 1
    assert checked > 0
    # E estimated from the noise-free pairs is the true one.
    E_est = op.estimate_essential(cam1.bearing(scene["u1"]), cam2.bearing(scene["u2"]))
    assert sign_free(E_est, E) < 1e-9


def test_single_point_conic_matches_batch(motion):
    cam = CAMERAS["hyperbolic"]()
    R, t = motion
    scene = op.synthetic_scene(cam, cam, R, t, num_points=5, seed=1)
    E = op.essential_from_motion(R, t)
    single = op.epipolar_conic(E, scene["u1"][2], cam, cam)
    assert single.shape == (3, 3)
    np.testing.assert_allclose(single, op.epipolar_conic(E, scene["u1"], cam, cam)[2], atol=0)


def test_estimate_with_noise_and_motion_selection(motion):
    cam = CAMERAS["hyperbolic"]()
    R, t = motion
    scene = op.synthetic_scene(cam, cam, R, t, num_points=300, noise_px=0.5, seed=7)
    x1, x2 = cam.bearing(scene["u1"]), cam.bearing(scene["u2"])
    E = op.estimate_essential(x1, x2)
    assert sign_free(E, op.essential_from_motion(R, t)) < 5e-3
    s = np.linalg.svd(E, compute_uv=False)
    np.testing.assert_allclose(s, [2**-0.5, 2**-0.5, 0.0], atol=1e-12)
    R_est, t_est, votes = op.select_motion(E, x1, x2)
    assert votes >= 290
    angle = np.degrees(np.arccos(np.clip((np.trace(R_est.T @ R) - 1) / 2, -1, 1)))
    assert angle < 0.2
    assert np.degrees(np.arccos(t_est @ t / np.linalg.norm(t))) < 1.0


def test_estimate_errors():
    x = np.random.default_rng(0).normal(size=(7, 3))
    with pytest.raises(ValueError, match=">= 8 point pairs, got 7"):
        op.estimate_essential(x, x)
    y = np.random.default_rng(0).normal(size=(9, 3))
    with pytest.raises(ValueError, match="same number of points, got 9 and 8"):
        op.estimate_essential(y, y[:8])
    y[4, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        op.estimate_essential(y, y)
    with pytest.raises(ValueError, match=r"shape \(N, 3\)"):
        op.estimate_essential(y[:, :2], y[:, :2])
    with pytest.raises(ValueError, match="no epipolar geometry"):
        op.essential_from_motion(np.eye(3), np.zeros(3))
    with pytest.raises(ValueError, match="rotation"):
        op.essential_from_motion(np.eye(3) * 2, np.ones(3))


def test_pure_rotation_data_is_a_clear_error():
    cam = CAMERAS["hyperbolic"]()
    scene = op.synthetic_scene(cam, cam, rotation([0, 0, 1], 0.3), np.zeros(3), num_points=20)
    with pytest.raises(ValueError, match="baseline is zero"):
        op.estimate_essential(cam.bearing(scene["u1"]), cam.bearing(scene["u2"]))


def test_plane_through_the_axis_gives_a_line(camera, motion):
    R, t = motion
    down = 1.0 if camera.model == "unified" else -1.0
    w2 = 0.8 * (R @ t) / np.linalg.norm(R @ t) + 0.5 * down * np.array([0, 0, 1.0])
    X2 = 3000.0 * w2 / np.linalg.norm(w2)
    X1 = R.T @ X2 + t
    E = op.essential_from_motion(R, t)
    A = op.epipolar_conic(E, camera.project(X1), camera, camera)
    assert op.conic_kind(A) == "line"
    assert op.conic_distance(A, camera.project(X2)) < ON_CONIC_PX
    assert op.conic_distance(A, camera.project(np.array([0, 0, down]))) < ON_CONIC_PX


def test_axial_translation_gives_lines_through_one_epipole(camera):
    R, t = rotation([0, 0, 1], 0.5), np.array([0.0, 0.0, 200.0])
    scene = op.synthetic_scene(camera, camera, R, t, num_points=20, seed=5)
    E = op.essential_from_motion(R, t)
    _, e2 = op.epipoles(E, camera, camera)
    imaged = e2[np.isfinite(e2).all(axis=1)]
    assert len(imaged) == 1
    for A in op.epipolar_conic(E, scene["u1"], camera, camera):
        assert op.conic_kind(A) == "line"
        assert op.conic_distance(A, imaged[0]) < 1e-6


def test_not_imaged_pixels_give_nan_conics(motion):
    cam = CAMERAS["hyperbolic"]()
    E = op.essential_from_motion(*motion)
    assert np.isnan(op.epipolar_conic(E, np.array([1e6, 1e6]), cam, cam)).all()
    assert op.epipolar_arc(E, np.array([1e6, 1e6]), cam, cam).shape == (0, 2)
    with pytest.raises(ValueError, match="finite"):
        op.epipolar_conic(E, np.array([np.nan, 1.0]), cam, cam)


def test_physical_arc(motion):
    cam = CAMERAS["hyperbolic"]()
    R, t = motion
    scene = op.synthetic_scene(cam, cam, R, t, num_points=5, seed=2)
    E = op.essential_from_motion(R, t)
    for u1, u2 in zip(scene["u1_true"], scene["u2_true"]):
        arc = op.epipolar_arc(E, u1, cam, cam, R=R, t=t, samples=512)
        A = op.epipolar_conic(E, u1, cam, cam)
        finite = arc[np.isfinite(arc).all(axis=1)]
        assert (op.conic_distance(A, finite) < ON_CONIC_PX).all()
        assert np.linalg.norm(finite - u2, axis=1).min() < 10.0
    with pytest.raises(ValueError, match="both R and t"):
        op.epipolar_arc(E, scene["u1"][0], cam, cam, R=R)
    with pytest.raises(ValueError, match="does not give E"):
        op.epipolar_arc(E, scene["u1"][0], cam, cam, R=R, t=np.array([0.0, 1.0, 0.0]))


def test_conic_kinds_and_distances():
    circle = np.diag([1.0, 1.0, -1e4])  # radius 100 at the origin
    assert op.conic_kind(circle) == "ellipse"
    assert op.conic_kind(np.diag([1.0, -1.0, -1.0])) == "hyperbola"
    assert op.conic_kind(np.array([[1.0, 0, 0], [0, 0, -0.5], [0, -0.5, 0]])) == "parabola"
    assert op.conic_kind(np.diag([1.0, 0.0, 0.0])) == "line"
    assert op.conic_kind(np.diag([1.0, 1.0, 1.0])) == "empty"
    d = op.conic_distance(circle, np.array([[100.5, 0.0], [0.0, -99.5]]))
    assert d.shape == (2,)
    np.testing.assert_allclose(d, 0.5, atol=2e-3)
    with pytest.raises(ValueError, match="non-zero"):
        op.conic_kind(np.zeros((3, 3)))


def test_paper_mirror_conic_with_s2_0137_is_an_ellipse_in_the_image():
    cam = op.HyperbolicCamera(a=28.1, b=23.4, K=intrinsics(1300, c=(512, 512)))
    s = np.sqrt(0.137)
    assert op.conic_kind(cam.plane_conic(np.array([np.sqrt(1 - s * s), 0.0, s]))) == "ellipse"
    assert op.conic_kind(cam.plane_conic(np.array([np.sqrt(1 - 0.01), 0.0, 0.1]))) == "hyperbola"


def test_scene_outliers_and_noise():
    cam = CAMERAS["hyperbolic"]()
    R, t = rotation([0, 0, 1], 0.2), np.array([300.0, 0, 0])
    scene = op.synthetic_scene(
        cam, cam, R, t, num_points=400, noise_px=1.0, outlier_fraction=0.25, seed=4
    )
    inlier = scene["inlier"]
    assert inlier.dtype == bool and 0.65 < inlier.mean() < 0.85
    noise = scene["u1"] - scene["u1_true"]
    assert 0.85 < noise.std() < 1.15
    with pytest.raises(ValueError, match="outlier_fraction"):
        op.synthetic_scene(cam, cam, R, t, outlier_fraction=1.5)


def test_robust_estimate_among_outliers(motion):
    cam = CAMERAS["hyperbolic"]()
    R, t = motion
    scene = op.synthetic_scene(
        cam,
        cam,
        R,
        t,
        num_points=200,
        noise_px=0.5,
        outlier_fraction=0.4,
        seed=11,
        image_size=(1024, 1024),
    )
    result = op.estimate_essential_robust(
        scene["u1"], scene["u2"], cam, cam, threshold_px=2.0, seed=1
    )
    truth = scene["inlier"]
    found = result["inliers"]
    assert found.dtype == bool and found.shape == truth.shape
    assert (found & truth).sum() >= 0.95 * truth.sum()
    assert (found & ~truth).sum() <= 0.05 * truth.sum()
    assert sign_free(result["E"], op.essential_from_motion(R, t)) < 2e-2
    angle = np.degrees(np.arccos(np.clip((np.trace(result["R"].T @ R) - 1) / 2, -1, 1)))
    assert angle < 0.5
    assert (result["residuals_px"][found] < 2.0).all()
    with pytest.raises(ValueError, match=">= 8 point pairs"):
        op.estimate_essential_robust(scene["u1"][:7], scene["u2"][:7], cam, cam)
    with pytest.raises(ValueError, match="threshold_px"):
        op.estimate_essential_robust(scene["u1"], scene["u2"], cam, cam, threshold_px=0.0)
