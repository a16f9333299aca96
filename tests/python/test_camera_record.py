"""The camera record (omnipolar.camera_record): round trips of every model with its lens, every
bad field refused by name, a file from a future version, and the OpenCV omnidir / Kalibr
conversions (read back by cv2.FileStorage itself)."""

from __future__ import annotations

import copy
import json

import cv2
import numpy as np
import pytest

import omnipolar as op
from omnipolar import calib
from omnipolar.camera_record import (
    CameraRecord,
    RimCircle,
    camera_record_from_dict,
    camera_record_to_dict,
)
from omnipolar.cameras import CAMERA_PARAMETERS

K = np.array([[1300.0, 0.8, 512.3], [0.0, 1290.0, 509.6], [0.0, 0.0, 1.0]])
RC = cv2.Rodrigues(np.array([0.01, -0.004, 0.2]))[0]
CAMERAS = {
    "hyperbolic": lambda: op.HyperbolicCamera(
        28.1, 23.4, K, Rc=RC, rim_radius=30.0, distortion=(-0.25, 0.08, 1e-3, -2e-3)
    ),
    "elliptic": lambda: op.EllipticCamera(30.0, 20.0, K, Rc=RC, distortion=(-0.1, 0.0, 0.0, 0.0)),
    "parabolic": lambda: op.ParabolicCamera(
        20.0,
        np.array([[12.0, 0.01, 512.0], [0.0, 12.1, 510.0], [0.0, 0.0, 1.0]]),
        Rc=cv2.Rodrigues(np.array([0.0, 0.0, 0.17]))[0],
        rim_radius=40.0,
        distortion=(-0.03, 0.002, 3e-4, -2e-4),
    ),
    "unified": lambda: op.UnifiedCamera(1.1, K, distortion=(-0.28, 0.07, 1.2e-3, -8e-4)),
}


def same_camera(a, b) -> None:
    assert type(a) is type(b)
    assert a.mirror_params == b.mirror_params
    np.testing.assert_array_equal(a.K, b.K)
    np.testing.assert_array_equal(a.Rc, b.Rc)
    assert a.distortion == b.distortion and a.rim_radius == b.rim_radius


@pytest.mark.parametrize("model", list(CAMERAS))
def test_round_trip_of_every_model_is_exact(model, tmp_path):
    cam = CAMERAS[model]()
    path = tmp_path / "camera.json"
    op.save_camera(cam, path, image_size=(1024, 1024), rim=RimCircle((511.2, 510.9), 470.3))
    doc = json.loads(path.read_text())
    assert doc["format"] == "omnipolar-camera" and doc["version"] == 1 and doc["model"] == model
    assert tuple(doc["parameters"]) == CAMERA_PARAMETERS[model]
    back = op.load_camera(path)
    same_camera(back, cam)
    record = op.load_camera_record(path)
    assert record.image_size == (1024, 1024)
    assert record.rim == RimCircle((511.2, 510.9), 470.3)
    # Same pixels, to the bit: the record holds every number exactly.
    X = np.random.default_rng(1).normal(size=(500, 3)) * 1000.0
    np.testing.assert_array_equal(back.project(X), cam.project(X))
    # A record saves back to the same text.
    again = tmp_path / "again.json"
    op.save_camera(record, again)
    assert again.read_text() == path.read_text()


def test_defaults_and_a_fitted_rim(tmp_path):
    cam = op.UnifiedCamera(1.0, K)
    path = tmp_path / "c.json"
    op.save_camera(cam, path)
    record = op.load_camera_record(path)
    assert record.image_size is None and record.rim is None
    assert record.camera.distortion == (0.0, 0.0, 0.0, 0.0)

    class Fitted:  # what calib.fit_rim returns has .center and .radius
        center = np.array([500.5, 499.25])
        radius = 480.0

    op.save_camera(cam, path, rim=Fitted())
    assert op.load_camera_record(path).rim == RimCircle((500.5, 499.25), 480.0)


def good() -> dict:
    return camera_record_to_dict(CAMERAS["hyperbolic"](), image_size=(1024, 1024))


def spoil(path: str, value):
    doc = good()
    *parents, last = path.split(".")
    node = doc
    for key in parents:
        node = node[key]
    if value is KeyError:
        del node[last]
    else:
        node[last] = value
    return doc


@pytest.mark.parametrize(
    "field, value, words",
    [
        ("format", "something-else", "not an omnipolar camera record"),
        ("version", 2, "version 2 is not supported"),
        ("version", "1", "version '1' is not supported"),
        ("version", True, "version True is not supported"),
        ("model", "fisheye", "model must be one of"),
        ("parameters", {"a_mm": 28.1}, "missing ['b_mm']"),
        ("parameters", {"a_mm": 28.1, "b_mm": 23.4, "c": 1.0}, "unknown ['c']"),
        ("parameters", [28.1, 23.4], "parameters of a hyperbolic camera must be an object"),
        ("parameters.a_mm", "28.1", "parameters.a_mm must be a number"),
        ("parameters.b_mm", float("nan"), "parameters.b_mm must be finite"),
        ("parameters.b_mm", -1.0, "finite number > 0"),
        ("K", [[1, 0], [0, 1]], "K must be a 3x3"),
        ("K", [[1300.0, 0, 512], [0, 1290, 509], [0.1, 0, 1]], "last row (0, 0, 1)"),
        ("K", [[1300.0, 0, 512], [0, 1290, 509], [0, 0, True]], "K must be a number"),
        ("Rc", [[1, 0.1, 0], [0, 1, 0], [0, 0, 1]], "Rc must be a rotation"),
        ("Rc", [[-1, 0, 0], [0, 1, 0], [0, 0, 1]], "Rc must be a rotation"),
        ("distortion", [0, 0, 0, 0], "distortion must be an object"),
        ("distortion.model", "kannala-brandt", "distortion.model must be 'radtan'"),
        ("distortion.k2", KeyError, "missing ['k2']"),
        ("distortion.p1", float("inf"), "distortion.p1 must be finite"),
        ("rim_radius_mm", -3.0, "rim_radius must be > 0"),
        ("rim_radius_mm", KeyError, "missing ['rim_radius_mm']"),
        ("image_size_px", [1024], "image size must be (width, height)"),
        ("image_size_px", [1024.5, 768], "image size must be (width, height)"),
        ("image_size_px", [0, 768], "image size must be (width, height)"),
        ("rim_circle_px", {"center": [1, 2]}, "missing ['radius']"),
        ("rim_circle_px", {"center": [1, 2], "radius": -5.0}, "radius > 0"),
        ("rim_circle_px", {"center": [1], "radius": 5.0}, "center must be [u, v]"),
        ("extra", 1, "unknown ['extra']"),
    ],
)
def test_every_bad_field_is_refused_by_name(field, value, words, tmp_path):
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(spoil(field, value)))
    with pytest.raises(ValueError) as error:
        op.load_camera(path)
    assert str(path) in str(error.value) and words in str(error.value), error.value


def test_unified_rules_and_a_file_that_is_not_json(tmp_path):
    doc = camera_record_to_dict(CAMERAS["unified"]())
    assert doc["Rc"] == np.eye(3).tolist() and doc["rim_radius_mm"] is None
    tilted = copy.deepcopy(doc)
    tilted["Rc"] = RC.tolist()
    with pytest.raises(ValueError, match="unified camera has no Rc"):
        camera_record_from_dict(tilted)
    with pytest.raises(ValueError, match="no rim"):
        camera_record_from_dict(dict(doc, rim_radius_mm=30.0))
    path = tmp_path / "x.json"
    path.write_text("{not json")
    with pytest.raises(ValueError, match="not JSON"):
        op.load_camera(path)
    with pytest.raises(OSError):
        op.load_camera(tmp_path / "missing.json")


def test_a_file_from_a_future_version_names_the_version(tmp_path):
    future = {
        "format": "omnipolar-camera",
        "version": 2,
        "model": "hyperbolic",
        "lens": {"model": "kannala-brandt", "k": [0.1, 0.01, 0.0, 0.0]},
    }
    path = tmp_path / "future.json"
    path.write_text(json.dumps(future))
    with pytest.raises(
        ValueError, match="version 2 is not supported; this omnipolar reads version 1"
    ):
        op.load_camera_record(path)


@pytest.mark.parametrize("model", list(CAMERAS))
def test_opencv_filestorage_reads_what_we_write_for_every_model(model, tmp_path):
    cam = CAMERAS[model]()
    if model != "unified":  # the exact unified equivalent needs an aligned lens (Rc about z)
        cam = type(cam)(
            *cam.mirror_params, K=cam.K, rim_radius=cam.rim_radius, distortion=cam.distortion
        )
    record = CameraRecord(cam, (1280, 960))
    path = tmp_path / "omnidir.yml"
    calib.write_opencv_omnidir(path, record)
    unified = cam if model == "unified" else calib.unified_from_mirror(cam)[0]
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    np.testing.assert_array_equal(fs.getNode("camera_matrix").mat(), unified.K)
    np.testing.assert_array_equal(
        fs.getNode("distortion_coefficients").mat().ravel(), unified.distortion
    )
    assert fs.getNode("xi").mat()[0, 0] == unified.xi
    assert (fs.getNode("image_width").real(), fs.getNode("image_height").real()) == (1280, 960)
    fs.release()
    back = calib.read_opencv_omnidir(path)
    assert back.image_size == (1280, 960)
    same_camera(back.camera, unified)
    # And the file's camera images the scene as ours does, through cv2.omnidir itself.
    X = np.random.default_rng(4).normal(size=(2000, 3)) * 1000.0
    u = unified.project(X)
    ok = np.all(np.isfinite(u), axis=1) & np.all(np.abs(u - 640.0) < 2000.0, axis=1)
    fs = cv2.FileStorage(str(path), cv2.FILE_STORAGE_READ)
    peer, _ = cv2.omnidir.projectPoints(
        X[ok].reshape(-1, 1, 3),
        np.zeros((3, 1)),
        np.zeros((3, 1)),
        fs.getNode("camera_matrix").mat(),
        fs.getNode("xi").mat()[0, 0],
        fs.getNode("distortion_coefficients").mat(),
    )
    fs.release()
    assert ok.sum() > 500
    assert np.max(np.linalg.norm(peer.reshape(-1, 2) - u[ok], axis=1)) < 1e-6


def test_kalibr_round_trip_and_refusals(tmp_path):
    K0 = K.copy()
    K0[0, 1] = 0.0
    cam = op.UnifiedCamera(1.1, K0, distortion=(-0.2, 0.05, 1e-3, 2e-4))
    path = tmp_path / "camchain.yaml"
    calib.write_kalibr_camchain(path, CameraRecord(cam, (1024, 768)))
    back = calib.read_kalibr_camchain(path)
    same_camera(back.camera, cam)
    assert back.image_size == (1024, 768)
    with pytest.raises(ValueError, match="image_size"):
        calib.write_kalibr_camchain(path, cam)
    with pytest.raises(ValueError, match="aligned"):
        calib.write_kalibr_camchain(path, CAMERAS["hyperbolic"](), (1024, 1024))


def test_read_camera_file_knows_all_three_formats(tmp_path):
    K0 = K.copy()
    K0[0, 1] = 0.0
    cam = op.UnifiedCamera(1.1, K0, distortion=(-0.2, 0.05, 1e-3, 2e-4))
    files = {
        "camera.json": lambda p: op.save_camera(cam, p, image_size=(1024, 768)),
        "omnidir.yml": lambda p: calib.write_opencv_omnidir(p, cam, (1024, 768)),
        "camchain.yaml": lambda p: calib.write_kalibr_camchain(p, cam, (1024, 768)),
    }
    for name, write in files.items():
        write(tmp_path / name)
        record = calib.read_camera_file(tmp_path / name)
        same_camera(record.camera, cam)
        assert record.image_size == (1024, 768), name
    other = tmp_path / "other.yaml"
    other.write_text("- 1\n- 2\n")
    with pytest.raises(ValueError, match="not a camera file"):
        calib.read_camera_file(other)
