"""The camera record: one versioned JSON file for a calibrated camera, with its lens.

    import omnipolar as op
    op.save_camera(cam, "camera.json", image_size=(1024, 1024), rim=calib.fit_rim(image))
    cam = op.load_camera("camera.json")            # the Camera
    record = op.load_camera_record("camera.json")  # .camera, .image_size, .rim

It is what ``omnipolar calibrate --out DIR`` writes (DIR/camera.json), what ``session``,
``serve`` (and ``align``) take with ``--calibration FILE``, what ``PUT /api/calibration``
accepts and the service's store keeps. OpenCV omnidir and Kalibr files convert to and from it
(omnipolar.calib: read_opencv_omnidir, write_opencv_omnidir, read_kalibr_camchain,
write_kalibr_camchain).

Version 1, every field required (null where it says so), no other field::

    {
      "format": "omnipolar-camera",
      "version": 1,
      "model": "hyperbolic",                  # one of omnipolar.cameras.CAMERA_MODELS
      "parameters": {"a_mm": 28.1, "b_mm": 23.4},   # the model's, CAMERA_PARAMETERS
      "K": [[fu, s, u0], [0, fv, v0], [0, 0, 1]],   # pixels
      "Rc": [[...], [...], [...]],            # rotation, lens frame from mirror frame (I: unified)
      "distortion": {"model": "radtan", "k1": 0, "k2": 0, "p1": 0, "p2": 0},
      "rim_radius_mm": 30.0,                  # the mirror's rim (mm), null: unbounded / unified
      "image_size_px": [1024, 1024],          # (width, height), null: not known
      "rim_circle_px": {"center": [u, v], "radius": r}   # the rim fitted in the image, or null
    }

The distortion is OpenCV's radial-tangential (k1, k2, p1, p2) on the lens's normalised
coordinates: for the unified model exactly cv2.omnidir's, for the perspective mirrors on the
lens point (the camera ray in the lens frame over its z), for the parabolic camera on the
orthographic coordinates over b (docs/design.md §2; geometry/mirror_models.h). The camera
carries the distortion; the image size and the fitted rim circle are facts about the images
the calibration came from and travel on the record beside it (CameraRecord). Loading checks
every field (types, shapes, finite numbers, a rotation, a known model) and raises ValueError
naming the file and the field; a record of another version is refused by name.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from omnipolar.cameras import CAMERA_MODELS, CAMERA_PARAMETERS, make_camera

FORMAT = "omnipolar-camera"
VERSION = 1
_FIELDS = (
    "format",
    "version",
    "model",
    "parameters",
    "K",
    "Rc",
    "distortion",
    "rim_radius_mm",
    "image_size_px",
    "rim_circle_px",
)
_DISTORTION_TERMS = ("k1", "k2", "p1", "p2")

__all__ = [
    "FORMAT",
    "VERSION",
    "CameraRecord",
    "RimCircle",
    "as_rim_circle",
    "camera_record_from_dict",
    "camera_record_to_dict",
    "load_camera",
    "load_camera_record",
    "save_camera",
]


@dataclass(frozen=True)
class RimCircle:
    """The mirror rim as fitted in an image: centre (u, v) and radius, pixels."""

    center: tuple[float, float]
    radius: float


@dataclass(frozen=True)
class CameraRecord:
    """A camera (with its distortion), the image size it was calibrated on and the rim circle
    fitted in its images; either may be None (not known)."""

    camera: object  # HyperbolicCamera | EllipticCamera | ParabolicCamera | UnifiedCamera
    image_size: tuple[int, int] | None = None  # (width, height) px
    rim: RimCircle | None = None

    def to_dict(self) -> dict:
        return camera_record_to_dict(self.camera, image_size=self.image_size, rim=self.rim)


def as_rim_circle(rim) -> RimCircle | None:
    """A RimCircle from a RimCircle, a calib Rim (.center, .radius) or None."""
    if rim is None or isinstance(rim, RimCircle):
        return rim
    try:
        center, radius = rim.center, rim.radius
    except AttributeError:
        raise ValueError(
            f"rim must be a RimCircle or a fitted rim (.center, .radius), got {rim!r}"
        ) from None
    circle = RimCircle((float(center[0]), float(center[1])), float(radius))
    _check_rim_circle(circle, "rim")
    return circle


def _check_rim_circle(rim: RimCircle, where: str) -> None:
    values = [*rim.center, rim.radius]
    if len(rim.center) != 2 or not all(math.isfinite(v) for v in values) or not rim.radius > 0:
        raise ValueError(
            f"{where}: the rim circle needs a finite centre (u, v) and a radius > 0 px, got {rim}"
        )


def _image_size(size, where: str) -> tuple[int, int] | None:
    if size is None:
        return None
    try:
        values = list(size)
    except TypeError:
        values = None
    if (
        values is None
        or len(values) != 2
        or not all(isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in values)
        or not all(v > 0 for v in values)
    ):
        raise ValueError(
            f"{where}: image size must be (width, height), two integers > 0 px, got {size!r}"
        )
    return int(values[0]), int(values[1])


def camera_record_to_dict(camera, *, image_size=None, rim=None) -> dict:
    """The record (a JSON-ready dict) of `camera`; image_size (width, height) px and rim (a
    RimCircle or a calib Rim) when known."""
    model = getattr(camera, "model", None)
    if model not in CAMERA_MODELS:
        raise ValueError(f"camera must be an omnipolar Camera, got {camera!r}")
    names = CAMERA_PARAMETERS[model]
    circle = as_rim_circle(rim)
    size = _image_size(image_size, "image_size")
    rim_radius = getattr(camera, "rim_radius", None)
    return {
        "format": FORMAT,
        "version": VERSION,
        "model": model,
        "parameters": {n: float(v) for n, v in zip(names, camera.mirror_params)},
        "K": np.asarray(camera.K, dtype=float).tolist(),
        "Rc": np.asarray(camera.Rc, dtype=float).tolist(),
        "distortion": {
            "model": "radtan",
            **{n: float(v) for n, v in zip(_DISTORTION_TERMS, camera.distortion)},
        },
        "rim_radius_mm": None if rim_radius is None else float(rim_radius),
        "image_size_px": None if size is None else list(size),
        "rim_circle_px": None
        if circle is None
        else {"center": [float(v) for v in circle.center], "radius": float(circle.radius)},
    }


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"{where} must be a number, got {value!r}")
    if not math.isfinite(value):
        raise ValueError(f"{where} must be finite, got {value!r}")
    return float(value)


def _matrix3(value, where: str) -> np.ndarray:
    if not (
        isinstance(value, list)
        and len(value) == 3
        and all(isinstance(row, list) and len(row) == 3 for row in value)
    ):
        raise ValueError(f"{where} must be a 3x3 list of rows of numbers, got {value!r}")
    return np.array([[_number(v, where) for v in row] for row in value])


def _mapping(value, keys: tuple[str, ...], where: str) -> dict:
    if not isinstance(value, dict):
        raise ValueError(f"{where} must be an object with {list(keys)}, got {value!r}")
    missing = [k for k in keys if k not in value]
    unknown = sorted(set(value) - set(keys))
    if missing or unknown:
        raise ValueError(
            f"{where} must have exactly the fields {list(keys)}"
            + (f"; missing {missing}" if missing else "")
            + (f"; unknown {unknown}" if unknown else "")
        )
    return value


def camera_record_from_dict(doc, *, source: str = "camera record") -> CameraRecord:
    """The CameraRecord of a record dict; ValueError naming `source` and the bad field."""
    if not isinstance(doc, dict):
        raise ValueError(f"{source}: a camera record is a JSON object, got {type(doc).__name__}")
    if doc.get("format") != FORMAT:
        raise ValueError(
            f'{source}: not an omnipolar camera record ("format" must be {FORMAT!r}, got '
            f"{doc.get('format')!r})"
        )
    version = doc.get("version")
    if version != VERSION or isinstance(version, bool):
        raise ValueError(
            f"{source}: camera record version {version!r} is not supported; this omnipolar "
            f"reads version {VERSION}"
        )
    _mapping(doc, _FIELDS, source)
    model = doc["model"]
    if model not in CAMERA_MODELS:
        raise ValueError(f"{source}: model must be one of {list(CAMERA_MODELS)}, got {model!r}")
    names = CAMERA_PARAMETERS[model]
    parameters = _mapping(doc["parameters"], names, f"{source}: parameters of a {model} camera")
    params = [_number(parameters[n], f"{source}: parameters.{n}") for n in names]
    K = _matrix3(doc["K"], f"{source}: K")
    Rc = _matrix3(doc["Rc"], f"{source}: Rc")
    distortion = _mapping(doc["distortion"], ("model", *_DISTORTION_TERMS), f"{source}: distortion")
    if distortion["model"] != "radtan":
        raise ValueError(
            f"{source}: distortion.model must be 'radtan', got {distortion['model']!r}"
        )
    coefficients = [_number(distortion[n], f"{source}: distortion.{n}") for n in _DISTORTION_TERMS]
    rim_radius = doc["rim_radius_mm"]
    if rim_radius is not None:
        rim_radius = _number(rim_radius, f"{source}: rim_radius_mm")
    if model == "unified":
        if not np.allclose(Rc, np.eye(3), rtol=0.0, atol=1e-12):
            raise ValueError(
                f"{source}: a unified camera has no Rc: it must be the identity, got {Rc.tolist()}"
            )
        Rc = None
    size = _image_size(doc["image_size_px"], f"{source}: image_size_px")
    circle = doc["rim_circle_px"]
    if circle is not None:
        fields = _mapping(circle, ("center", "radius"), f"{source}: rim_circle_px")
        center = fields["center"]
        if not isinstance(center, list) or len(center) != 2:
            raise ValueError(f"{source}: rim_circle_px.center must be [u, v] px, got {center!r}")
        circle = RimCircle(
            tuple(_number(v, f"{source}: rim_circle_px.center") for v in center),
            _number(fields["radius"], f"{source}: rim_circle_px.radius"),
        )
        _check_rim_circle(circle, f"{source}: rim_circle_px")
    try:
        camera = make_camera(
            model, params, K, Rc=Rc, rim_radius_mm=rim_radius, distortion=coefficients
        )
    except ValueError as error:  # the constructor's checks: a rotation, K's last row, b < a...
        raise ValueError(f"{source}: {error}") from None
    return CameraRecord(camera, size, circle)


def save_camera(camera, path, *, image_size=None, rim=None) -> None:
    """Writes the record of `camera` (or of a CameraRecord, whose size and rim are used unless
    given) to `path`, atomically (a temporary file renamed over it)."""
    if isinstance(camera, CameraRecord):
        image_size = camera.image_size if image_size is None else image_size
        rim = camera.rim if rim is None else rim
        camera = camera.camera
    text = json.dumps(camera_record_to_dict(camera, image_size=image_size, rim=rim), indent=1)
    path = Path(path)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=path.parent or ".")
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as f:
            f.write(text + "\n")
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise


def load_camera_record(path) -> CameraRecord:
    """The CameraRecord stored at `path`; ValueError (bad content) or OSError (the file)."""
    text = Path(path).read_text(encoding="utf-8")
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as error:
        raise ValueError(f"{path}: not JSON ({error})") from None
    return camera_record_from_dict(doc, source=str(path))


def load_camera(path):
    """The camera stored at `path` (load_camera_record for its image size and rim too)."""
    return load_camera_record(path).camera
