"""Interop: OpenCV omnidir YAML (against cv2.FileStorage itself), Kalibr camchain YAML, and the
exact mirror <-> unified conversion checked by projecting the same scene through both."""

import math

import cv2
import numpy as np
import pytest
from shared_data import DATA

import omnipolar as op
from omnipolar import calib

# Closed forms of a few operations: they agree to rounding (~1e-13); 1e-9 relative is the bound.
RELATIVE_PIXEL_TOLERANCE = 1e-9

K_TEST = np.array([[300.0, 0.2, 512.0], [0.0, 301.0, 510.0], [0.0, 0.0, 1.0]])
D_TEST = np.array([0.05, -0.01, 0.001, -0.002])


def test_reads_a_file_written_by_cv2_filestorage(tmp_path):
    path = tmp_path / "cv.yml"
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_WRITE)
    fs.write("image_width", 1280)
    fs.write("image_height", 960)
    fs.write("camera_matrix", K_TEST)
    fs.write("distortion_coefficients", D_TEST.reshape(1, 4))
    fs.write("xi", np.array([[0.93]]))  # the sample stores xi as a 1x1 Mat
    fs.release()
    assert path.read_text().startswith("%YAML:1.0")
    got = calib.read_opencv_omnidir(path)  # a CameraRecord: the camera carries its lens
    np.testing.assert_array_equal(got.camera.K, K_TEST)
    np.testing.assert_array_equal(got.camera.distortion, D_TEST)
    assert got.camera.xi == 0.93
    assert got.image_size == (1280, 960)


def test_cv2_filestorage_reads_what_we_write(tmp_path):
    path = tmp_path / "ours.yml"
    calib.write_opencv_omnidir(path, op.UnifiedCamera(0.93, K_TEST, distortion=D_TEST), (1280, 960))
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), K_TEST)
    np.testing.assert_array_equal(fs.getNode("distortion_coefficients").mat().ravel(), D_TEST)
    assert fs.getNode("xi").mat()[0, 0] == 0.93
    assert fs.getNode("image_width").real() == 1280
    fs.release()
    back = calib.read_opencv_omnidir(path)
    np.testing.assert_array_equal(back.camera.K, K_TEST)


def test_reads_the_stored_cross_check_file_with_k_d_names():
    got = calib.read_opencv_omnidir(DATA / "ocamcalib_vmr/derived_opencv_omnidir.yml")
    assert got.image_size == (1024, 768)
    # SOURCE.md's numbers for that file: fx 282.39, xi 1.142.
    assert got.camera.K[0, 0] == pytest.approx(282.39, abs=0.01)
    assert got.camera.xi == pytest.approx(1.142, abs=0.001)
    assert len(got.camera.distortion) == 4


def test_opencv_reader_names_the_missing_key(tmp_path):
    path = tmp_path / "bad.yml"
    path.write_text("%YAML:1.0\n---\nxi: 1.0\n")
    with pytest.raises(ValueError, match="camera_matrix"):
        calib.read_opencv_omnidir(path)


def test_kalibr_round_trip_and_hand_written_file(tmp_path):
    K = K_TEST.copy()
    K[0, 1] = 0.0
    path = tmp_path / "camchain.yaml"
    calib.write_kalibr_camchain(path, op.UnifiedCamera(0.8, K, distortion=D_TEST), (1024, 1024))
    back = calib.read_kalibr_camchain(path)
    np.testing.assert_array_equal(back.camera.K, K)
    np.testing.assert_array_equal(back.camera.distortion, D_TEST)
    assert back.camera.xi == 0.8 and back.image_size == (1024, 1024)
    hand = tmp_path / "kalibr.yaml"
    hand.write_text(
        "cam0:\n  camera_model: omni\n  intrinsics: [1.1, 410.5, 409.0, 640.2, 480.1]\n"
        "  distortion_model: radtan\n  distortion_coeffs: [0.01, 0.002, 0.0001, -0.0002]\n"
        "  resolution: [1280, 960]\n  rostopic: /cam0/image_raw\n"
    )
    got = calib.read_kalibr_camchain(hand)
    assert got.camera.xi == 1.1
    np.testing.assert_array_equal(got.camera.K, [[410.5, 0, 640.2], [0, 409.0, 480.1], [0, 0, 1]])
    assert got.image_size == (1280, 960)


def test_kalibr_refuses_skew_and_other_models(tmp_path):
    with pytest.raises(ValueError, match="skew"):
        calib.write_kalibr_camchain(
            tmp_path / "x.yaml", op.UnifiedCamera(0.8, K_TEST), (1024, 1024)
        )
    bad = tmp_path / "pinhole.yaml"
    bad.write_text("cam0:\n  camera_model: pinhole\n  intrinsics: [1, 1, 1, 1]\n")
    with pytest.raises(ValueError, match="omni"):
        calib.read_kalibr_camchain(bad)


def sphere_points(n=20000, seed=5):
    rng = np.random.default_rng(seed)
    d = rng.normal(size=(n, 3))
    return 1000.0 * d / np.linalg.norm(d, axis=1, keepdims=True)


MIRRORS = {
    "hyperbolic": lambda: op.HyperbolicCamera(28.1, 23.4, K_TEST),
    "elliptic": lambda: op.EllipticCamera(30.0, 20.0, K_TEST),
    "parabolic": lambda: op.ParabolicCamera(
        20.0, np.diag([12.0, 12.1, 1.0]) + np.array([[0, 0.01, 512.0], [0, 0, 510.0], [0, 0, 0]])
    ),
}


@pytest.mark.parametrize("model", list(MIRRORS))
def test_conversion_projects_the_same_pixels(model):
    mirror = MIRRORS[model]()
    unified, D = calib.unified_from_mirror(mirror)
    assert isinstance(unified, op.UnifiedCamera)
    assert math.isclose(np.linalg.det(D), -1.0)  # a mirror reverses handedness
    if model == "parabolic":
        assert unified.xi == 1.0
    else:
        assert 0.0 < unified.xi < 1.0
    X = sphere_points()
    u_mirror = mirror.project(X)
    u_unified = unified.project(X @ D.T)
    imaged = np.all(np.isfinite(u_mirror), axis=1)
    assert imaged.sum() > 2000
    assert np.all(np.isfinite(u_unified[imaged]))
    err = np.linalg.norm(u_mirror[imaged] - u_unified[imaged], axis=1)
    scale = np.maximum(1.0, np.linalg.norm(u_mirror[imaged], axis=1))
    assert np.max(err / scale) < RELATIVE_PIXEL_TOLERANCE
    # And back: the mirror with the gauge a (or b) given.
    back, D_back = calib.mirror_from_unified(unified, model, mirror.mirror_params[0])
    assert type(back) is type(mirror)
    np.testing.assert_allclose(back.mirror_params, mirror.mirror_params, rtol=1e-12)
    np.testing.assert_allclose(back.K, mirror.K, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(D_back @ D, np.eye(3))


def test_conversion_refuses_with_the_reason():
    with pytest.raises(ValueError, match="aligned"):
        calib.unified_from_mirror(
            op.HyperbolicCamera(28.1, 23.4, K_TEST, Rc=cv2.Rodrigues(np.array([0.01, 0.0, 0.0]))[0])
        )
    with pytest.raises(ValueError, match="xi = 1"):
        calib.mirror_from_unified(op.UnifiedCamera(0.9, K_TEST), "parabolic", 20.0)
    with pytest.raises(ValueError, match="0 < xi < 1"):
        calib.mirror_from_unified(op.UnifiedCamera(1.2, K_TEST), "elliptic", 20.0)


def test_hyperbolic_and_elliptic_of_one_xi_share_the_lens():
    """s = sqrt(1 - xi^2) for both mirrors: the same K, and pixels equal up to a half-turn."""
    unified = op.UnifiedCamera(0.93, K_TEST)
    hyp, D_h = calib.mirror_from_unified(unified, "hyperbolic", 20.0)
    ell, D_e = calib.mirror_from_unified(unified, "elliptic", 20.0)
    np.testing.assert_allclose(hyp.K, ell.K, rtol=1e-12)
    np.testing.assert_allclose(hyp.K[0, 0], K_TEST[0, 0] / math.sqrt(1 - 0.93**2), rtol=1e-12)
    X = sphere_points(2000)
    u_h = hyp.project(X)
    u_e = ell.project(X @ np.diag([-1.0, -1.0, 1.0]).T)  # the scene turned half about z
    both = np.all(np.isfinite(u_h), axis=1) & np.all(np.isfinite(u_e), axis=1)
    assert both.sum() > 200
    scale = np.maximum(1.0, np.linalg.norm(u_h[both], axis=1))
    assert np.max(np.linalg.norm(u_h[both] - u_e[both], axis=1) / scale) < RELATIVE_PIXEL_TOLERANCE
