"""Interop: OpenCV ``omnidir`` YAML, Kalibr camchain YAML (``omni`` + ``radtan``) and the exact
conversion between a mirror camera with an aligned lens and the unified model.

Both formats convert to and from the camera record (omnipolar.camera_record): the readers
return a CameraRecord (a UnifiedCamera with its distortion, and the image size), the writers take
a camera or a CameraRecord of any model, a mirror camera going through its exact unified
equivalent (unified_from_mirror, distortion included; a tilted lens has none and is refused).

OpenCV files use the names of opencv_contrib's ``omni_calibration`` sample (``camera_matrix``,
``distortion_coefficients`` = (k1, k2, p1, p2), ``xi``, ``image_width``, ``image_height``); the
reader also takes ``K`` / ``D``. cv::FileStorage writes a ``%YAML:1.0`` header that PyYAML
refuses and tags matrices ``!!opencv-matrix`` (rows, cols, dt, data); both are handled here.
Kalibr's omni model is the same Mei model without skew: ``intrinsics: [xi, fu, fv, pu, pv]``.
"""

from __future__ import annotations

import json
import os

import numpy as np
import yaml

from omnipolar._core import UnifiedCamera
from omnipolar._core.calib import mirror_from_unified, unified_from_mirror
from omnipolar.camera_record import CameraRecord, camera_record_from_dict

__all__ = [
    "mirror_from_unified",
    "read_camera_file",
    "read_kalibr_camchain",
    "read_opencv_omnidir",
    "unified_from_mirror",
    "write_kalibr_camchain",
    "write_opencv_omnidir",
]


class _OpenCVLoader(yaml.SafeLoader):
    pass


def _opencv_matrix(loader: yaml.SafeLoader, node: yaml.Node) -> np.ndarray:
    m = loader.construct_mapping(node, deep=True)
    data = np.asarray(m["data"], dtype=np.float64)
    return data.reshape(int(m["rows"]), int(m["cols"]))


_OpenCVLoader.add_constructor("tag:yaml.org,2002:opencv-matrix", _opencv_matrix)


def _load_opencv_yaml(path: str | os.PathLike) -> dict:
    with open(path, encoding="utf-8") as f:
        text = f.read()
    if text.startswith("%YAML:"):  # cv::FileStorage's header; PyYAML wants "%YAML 1.x"
        text = text.split("\n", 1)[1]
    doc = yaml.load(text, Loader=_OpenCVLoader)
    if not isinstance(doc, dict):
        raise ValueError(f"{path}: expected a YAML mapping, got {type(doc).__name__}")
    return doc


def _first(doc: dict, names: tuple[str, ...], path) -> object:
    for name in names:
        if name in doc:
            return doc[name]
    raise ValueError(f"{path}: none of the keys {list(names)} found; keys are {sorted(doc)}")


def _distortion4(values, what: str) -> np.ndarray:
    d = np.asarray(values, dtype=np.float64).ravel()
    if d.size != 4 or not np.all(np.isfinite(d)):
        raise ValueError(f"{what} must be 4 finite numbers (k1, k2, p1, p2), got {d.tolist()}")
    return d


def _unified_camera(distortion, what: str, path, xi, K) -> UnifiedCamera:
    d = _distortion4(distortion, what)
    try:
        return UnifiedCamera(xi, K, distortion=d)
    except ValueError as error:
        raise ValueError(f"{path}: {error}") from None


def read_opencv_omnidir(path: str | os.PathLike) -> CameraRecord:
    """Reads a cv::FileStorage YAML written by cv2.omnidir users (or write_opencv_omnidir)."""
    doc = _load_opencv_yaml(path)
    K = np.asarray(_first(doc, ("camera_matrix", "K"), path), dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"{path}: camera_matrix must be 3x3, got shape {K.shape}")
    xi = float(np.asarray(_first(doc, ("xi",), path), dtype=np.float64).ravel()[0])
    dist = _first(doc, ("distortion_coefficients", "D"), path)
    size = None
    if "image_width" in doc and "image_height" in doc:
        size = (int(doc["image_width"]), int(doc["image_height"]))
    return CameraRecord(_unified_camera(dist, f"{path}: distortion", path, xi, K), size)


def _matrix_yaml(name: str, M: np.ndarray) -> str:
    M = np.atleast_2d(np.asarray(M, dtype=np.float64))
    data = ", ".join(repr(float(v)) for v in M.ravel())
    return (
        f"{name}: !!opencv-matrix\n   rows: {M.shape[0]}\n   cols: {M.shape[1]}\n"
        f"   dt: d\n   data: [ {data} ]\n"
    )


def _as_unified(camera, image_size) -> tuple[UnifiedCamera, tuple[int, int] | None]:
    """The unified camera (a mirror camera's exact equivalent) and the image size of a camera
    or a CameraRecord."""
    if isinstance(camera, CameraRecord):
        image_size = camera.image_size if image_size is None else image_size
        camera = camera.camera
    model = getattr(camera, "model", None)
    if model is None:
        raise ValueError(f"camera must be an omnipolar Camera or CameraRecord, got {camera!r}")
    if model != "unified":
        camera = unified_from_mirror(camera)[0]  # ValueError for a tilted lens
    if image_size is not None:
        image_size = (int(image_size[0]), int(image_size[1]))
    return camera, image_size


def write_opencv_omnidir(path: str | os.PathLike, camera, image_size=None) -> None:
    """Writes the file cv2.FileStorage reads (the names of OpenCV's omni_calibration sample):
    the camera's (or its exact unified equivalent's) K, xi and distortion; image_size (width,
    height) px, or the record's."""
    camera, image_size = _as_unified(camera, image_size)
    text = "%YAML:1.0\n---\n"
    if image_size is not None:
        text += f"image_width: {image_size[0]}\nimage_height: {image_size[1]}\n"
    text += _matrix_yaml("camera_matrix", camera.K)
    text += _matrix_yaml("distortion_coefficients", np.reshape(camera.distortion, (1, 4)))
    text += _matrix_yaml("xi", np.array([[camera.xi]]))
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


def read_kalibr_camchain(path: str | os.PathLike, camera: str = "cam0") -> CameraRecord:
    """Reads one camera (``camera_model: omni``, ``distortion_model: radtan`` or ``none``)."""
    with open(path, encoding="utf-8") as f:
        doc = yaml.safe_load(f)
    if not isinstance(doc, dict) or camera not in doc:
        keys = sorted(doc) if isinstance(doc, dict) else []
        raise ValueError(f"{path}: no camera {camera!r}; cameras are {keys}")
    cam = doc[camera]
    if cam.get("camera_model") != "omni":
        raise ValueError(
            f"{path}: {camera} camera_model must be 'omni', got {cam.get('camera_model')!r}"
        )
    xi, fu, fv, pu, pv = (float(v) for v in cam["intrinsics"])
    model = cam.get("distortion_model", "none")
    if model == "radtan":
        dist = cam["distortion_coeffs"]
    elif model == "none":
        dist = np.zeros(4)
    else:
        raise ValueError(f"{path}: distortion_model must be 'radtan' or 'none', got {model!r}")
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    size = tuple(int(v) for v in cam["resolution"]) if "resolution" in cam else None
    return CameraRecord(_unified_camera(dist, f"{path}: distortion_coeffs", path, xi, K), size)


def write_kalibr_camchain(
    path: str | os.PathLike, camera, image_size=None, name: str = "cam0"
) -> None:
    """Writes a one-camera camchain of the camera (or its exact unified equivalent). Kalibr's
    model has no skew: a K with skew is refused. image_size (width, height) px, or the
    record's, is required (Kalibr stores the resolution)."""
    camera, image_size = _as_unified(camera, image_size)
    K = camera.K
    if abs(K[0, 1]) > 1e-12 * abs(K[0, 0]):
        raise ValueError(f"Kalibr's omni model has no skew, got K[0, 1] = {K[0, 1]}")
    if image_size is None:
        raise ValueError("image_size (width, height) is required: Kalibr stores the resolution")
    doc = {
        name: {
            "camera_model": "omni",
            "intrinsics": [
                float(camera.xi),
                float(K[0, 0]),
                float(K[1, 1]),
                float(K[0, 2]),
                float(K[1, 2]),
            ],
            "distortion_model": "radtan",
            "distortion_coeffs": [float(v) for v in camera.distortion],
            "resolution": [int(image_size[0]), int(image_size[1])],
        }
    }
    with open(path, "w", encoding="utf-8") as f:
        yaml.safe_dump(doc, f, default_flow_style=None, sort_keys=False)


def read_camera_file(path: str | os.PathLike) -> CameraRecord:
    """The CameraRecord of a camera file of any kind it knows: the camera record (JSON), an
    OpenCV omnidir YAML (cv::FileStorage) or a Kalibr camchain (its first camera, ``cam0``).
    ValueError names the file when it is none of them or is bad."""
    with open(path, encoding="utf-8") as f:
        text = f.read()
    stripped = text.lstrip()
    if stripped.startswith("{"):
        try:
            doc = json.loads(text)
        except json.JSONDecodeError as error:
            raise ValueError(f"{path}: not JSON ({error})") from None
        return camera_record_from_dict(doc, source=str(path))
    if stripped.startswith("%YAML:"):
        return read_opencv_omnidir(path)
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as error:
        raise ValueError(f"{path}: neither a camera record (JSON) nor YAML ({error})") from None
    if isinstance(doc, dict) and any(k in doc for k in ("camera_matrix", "K")):
        return read_opencv_omnidir(path)
    if isinstance(doc, dict) and doc and all(isinstance(v, dict) for v in doc.values()):
        return read_kalibr_camchain(path, camera=next(iter(doc)))
    raise ValueError(
        f"{path}: not a camera file: expected a camera record (JSON, omnipolar calibrate's "
        "camera.json), an OpenCV omnidir YAML or a Kalibr camchain"
    )
