"""Interop: OpenCV ``omnidir`` YAML, Kalibr camchain YAML (``omni`` + ``radtan``) and the exact
conversion between a mirror camera with an aligned lens and the unified model.

OpenCV files use the names of opencv_contrib's ``omni_calibration`` sample (``camera_matrix``,
``distortion_coefficients`` = (k1, k2, p1, p2), ``xi``, ``image_width``, ``image_height``); the
reader also takes ``K`` / ``D``. cv::FileStorage writes a ``%YAML:1.0`` header that PyYAML
refuses and tags matrices ``!!opencv-matrix`` (rows, cols, dt, data); both are handled here.
Kalibr's omni model is the same Mei model without skew: ``intrinsics: [xi, fu, fv, pu, pv]``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np
import yaml

from omnipolar._core import UnifiedCamera
from omnipolar._core.calib import mirror_from_unified, unified_from_mirror

__all__ = [
    "OmniCalibration",
    "mirror_from_unified",
    "read_kalibr_camchain",
    "read_opencv_omnidir",
    "unified_from_mirror",
    "write_kalibr_camchain",
    "write_opencv_omnidir",
]


@dataclass
class OmniCalibration:
    """A unified (Mei / omnidir) camera, its lens distortion (k1, k2, p1, p2) and image size."""

    camera: UnifiedCamera
    distortion: np.ndarray = field(default_factory=lambda: np.zeros(4))
    image_size: tuple[int, int] | None = None  # (width, height) px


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


def read_opencv_omnidir(path: str | os.PathLike) -> OmniCalibration:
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
    return OmniCalibration(UnifiedCamera(xi, K), _distortion4(dist, f"{path}: distortion"), size)


def _matrix_yaml(name: str, M: np.ndarray) -> str:
    M = np.atleast_2d(np.asarray(M, dtype=np.float64))
    data = ", ".join(repr(float(v)) for v in M.ravel())
    return (
        f"{name}: !!opencv-matrix\n   rows: {M.shape[0]}\n   cols: {M.shape[1]}\n"
        f"   dt: d\n   data: [ {data} ]\n"
    )


def _check_unified(camera) -> None:
    if getattr(camera, "model", None) != "unified":
        raise ValueError(
            "camera must be a UnifiedCamera (convert a mirror camera with "
            f"unified_from_mirror), got {camera!r}"
        )


def write_opencv_omnidir(
    path: str | os.PathLike,
    camera: UnifiedCamera,
    distortion=None,
    image_size: tuple[int, int] | None = None,
) -> None:
    """Writes the file cv2.FileStorage reads (the names of OpenCV's omni_calibration sample)."""
    _check_unified(camera)
    d = np.zeros(4) if distortion is None else _distortion4(distortion, "distortion")
    text = "%YAML:1.0\n---\n"
    if image_size is not None:
        text += f"image_width: {int(image_size[0])}\nimage_height: {int(image_size[1])}\n"
    text += _matrix_yaml("camera_matrix", camera.K)
    text += _matrix_yaml("distortion_coefficients", d.reshape(1, 4))
    text += _matrix_yaml("xi", np.array([[camera.xi]]))
    with open(path, "w", encoding="utf-8") as f:
        f.write(text)


def read_kalibr_camchain(path: str | os.PathLike, camera: str = "cam0") -> OmniCalibration:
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
        dist = _distortion4(cam["distortion_coeffs"], f"{path}: distortion_coeffs")
    elif model == "none":
        dist = np.zeros(4)
    else:
        raise ValueError(f"{path}: distortion_model must be 'radtan' or 'none', got {model!r}")
    K = np.array([[fu, 0.0, pu], [0.0, fv, pv], [0.0, 0.0, 1.0]])
    size = tuple(int(v) for v in cam["resolution"]) if "resolution" in cam else None
    return OmniCalibration(UnifiedCamera(xi, K), dist, size)


def write_kalibr_camchain(
    path: str | os.PathLike,
    camera: UnifiedCamera,
    distortion=None,
    image_size: tuple[int, int] | None = None,
    name: str = "cam0",
) -> None:
    """Writes a one-camera camchain. Kalibr's model has no skew: a K with skew is refused."""
    _check_unified(camera)
    K = camera.K
    if abs(K[0, 1]) > 1e-12 * abs(K[0, 0]):
        raise ValueError(f"Kalibr's omni model has no skew, got K[0, 1] = {K[0, 1]}")
    d = np.zeros(4) if distortion is None else _distortion4(distortion, "distortion")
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
            "distortion_coeffs": [float(v) for v in d],
            "resolution": [int(image_size[0]), int(image_size[1])],
        }
    }
    with open(path, "w", encoding="utf-8") as f:
        yaml.safe_dump(doc, f, default_flow_style=None, sort_keys=False)
