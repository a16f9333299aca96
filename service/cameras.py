"""The calibrations the service keeps are camera records (omnipolar.camera_record): what
``omnipolar calibrate`` writes, ``PUT /api/calibration`` accepts as it is and the store keeps
(its ``model`` column holds the record). Data folders from before the record hold the older
calibration JSON (model, mirror_params, K, Rc, rim_radius_mm); it is read as a record without
distortion."""

from __future__ import annotations

from omnipolar.camera_record import CameraRecord, camera_record_from_dict, camera_record_to_dict
from omnipolar.cameras import CAMERA_PARAMETERS, make_camera


def camera_to_model(camera, *, image_size=None, rim=None) -> dict:
    """An omnipolar Camera (or a CameraRecord) -> the record the store keeps."""
    if isinstance(camera, CameraRecord):
        camera, image_size, rim = camera.camera, camera.image_size, camera.rim
    return camera_record_to_dict(camera, image_size=image_size, rim=rim)


def record_of(stored: dict) -> dict:
    """The camera record of a stored calibration (a record, or the older JSON converted);
    ValueError names what is wrong."""
    if isinstance(stored, dict) and "format" not in stored and "mirror_params" in stored:
        return _legacy_record(stored)
    return camera_record_from_dict(stored, source="calibration").to_dict()


def camera_from_model(stored: dict):
    """The Camera of a stored calibration (or of a record a client sent)."""
    if isinstance(stored, dict) and "format" not in stored and "mirror_params" in stored:
        stored = _legacy_record(stored)
    return camera_record_from_dict(stored, source="calibration").camera


def calibration_json(calibration: dict | None) -> dict | None:
    """A stored calibration as the API answers it: id, camera_id, camera (the record), source,
    created_ns."""
    if calibration is None:
        return None
    return {
        "id": calibration["id"],
        "camera_id": calibration["camera_id"],
        "camera": record_of(calibration["model"]),
        "source": calibration["source"],
        "created_ns": calibration["created_ns"],
    }


def _legacy_record(old: dict) -> dict:
    model = old.get("model")
    if model not in CAMERA_PARAMETERS:
        raise ValueError(f"stored calibration: unknown camera model {model!r}")
    camera = make_camera(
        model,
        old["mirror_params"],
        old["K"],
        Rc=None if model == "unified" else old.get("Rc"),
        rim_radius_mm=old.get("rim_radius_mm"),
    )
    return camera_record_to_dict(camera)
